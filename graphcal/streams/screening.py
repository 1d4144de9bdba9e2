"""Camera samples whose pose jumps away from its neighbours': gross poses (a wrong PnP solution, a mis-detected
plate, a frame with another frame's stamp) screened out before the time alignment.

The coarse offset correlates the streams' rotation speeds, which difference neighbouring poses: one pose tens of
degrees off makes a spike of speed that can outweigh a short stream's whole curve (a 22-image stream with one
such frame found its offset 60-240 ms off). The robot and the plate move smoothly, so a sample must lie near the
geodesic through its neighbours: ``H_a Exp(s Log(inv(H_a) H_b))`` at its time, ``a`` and ``b`` the samples on both
sides (at an end, the next two, extrapolated). A sample that lies farther from that than ``JUMP_FACTOR`` times the
stream's median distance (rotation or translation, with floors for noise-free streams) is a jump. The worst is
taken out first and its neighbours judged again without it (the jump pulls their predictions off by half as
much), up to a fifth of the stream.
"""

from __future__ import annotations

import gtsam
import numpy as np

from graphcal.streams.stream import PoseStream

__all__ = ["JUMP_FACTOR", "jump_samples", "deviations"]

#: A sample farther from its neighbours' geodesic than this many times the stream's median distance is a jump.
JUMP_FACTOR = 10.0
# Floors of the thresholds (rad, m): a noise-free stream's median distance is its curvature alone.
_FLOORS = (np.radians(0.05), 2e-4)
# At most this share of the stream is screened out (beyond it, the stream is rough, not a few samples wrong).
_MAX_SHARE = 0.2


def _deviation(times: np.ndarray, g: list, keep: list, j: int) -> tuple[float, float]:
    """Rotation (rad) and translation (m) distance of kept sample ``j`` from the geodesic through its kept
    neighbours at its time (an end: extrapolated from the next two). ``g``: the stream's gtsam poses."""
    n = len(keep)
    a, b = (j - 1, j + 1) if 0 < j < n - 1 else ((1, 2) if j == 0 else (n - 3, n - 2))
    ta, tb, t = times[keep[a]], times[keep[b]], times[keep[j]]
    ga, gb = g[keep[a]], g[keep[b]]
    pred = ga.compose(gtsam.Pose3.Expmap((t - ta) / (tb - ta) * gtsam.Pose3.Logmap(ga.between(gb))))
    d = gtsam.Pose3.Logmap(pred.between(g[keep[j]]))
    return float(np.linalg.norm(d[:3])), float(np.linalg.norm(d[3:]))


def deviations(times: np.ndarray, poses: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """(K, 2) rotation (rad) and translation (m) distance of each kept sample from the geodesic through its kept
    neighbours at its time (the first and last extrapolated from the next two).

    Parameters
    ----------
    times : (N,) float
        s, increasing.
    poses : (N, 4, 4) float
        Metres.
    keep : (K,) int
        The samples judged (K >= 3), increasing.
    """
    g = {int(k): gtsam.Pose3(poses[k]) for k in keep}
    kept = [int(k) for k in keep]
    return np.array([_deviation(times, g, kept, j) for j in range(len(kept))]).reshape(-1, 2)


def jump_samples(stream: PoseStream) -> np.ndarray:
    """Indices (increasing) of the samples of ``stream`` whose pose jumps away from its neighbours' (module
    docstring); empty for a smooth stream."""
    g = [gtsam.Pose3(p) for p in stream.poses]
    keep = list(range(len(stream)))
    dev = [_deviation(stream.times, g, keep, j) for j in range(len(keep))]
    out: list[int] = []
    limit = int(_MAX_SHARE * len(stream))
    while len(out) < limit and len(keep) > 4:
        d = np.array(dev)
        scale = np.maximum(JUMP_FACTOR * np.median(d, axis=0), _FLOORS)
        score = np.max(d / scale, axis=1)
        worst = int(np.argmax(score))
        if score[worst] <= 1.0:
            break
        out.append(keep.pop(worst))
        dev.pop(worst)
        # Only the neighbours' predictions used the sample taken out (an end's, the next two).
        for j in range(max(worst - 2, 0), min(worst + 2, len(keep))):
            dev[j] = _deviation(stream.times, g, keep, j)
        for j in (0, len(keep) - 1):  # the ends extrapolate from two samples in
            dev[j] = _deviation(stream.times, g, keep, j)
    return np.array(sorted(out), dtype=int)
