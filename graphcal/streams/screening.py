"""Camera samples whose pose jumps away from its neighbours': gross poses (a wrong PnP solution, a mis-detected
plate, a frame with another frame's stamp) screened out before the time alignment.

The coarse offset correlates the streams' rotation speeds, which difference neighbouring poses: one pose tens of
degrees off makes a spike of speed that can outweigh a short stream's whole curve (a 22-image stream with one
such frame found its offset 100-240 ms off). The robot and the plate move smoothly, so a sample must lie near the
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
    out = np.zeros((len(keep), 2))
    g = [gtsam.Pose3(poses[k]) for k in keep]
    for j in range(len(keep)):
        a, b = (j - 1, j + 1) if 0 < j < len(keep) - 1 else ((1, 2) if j == 0 else (j - 2, j - 1))
        ta, tb, t = times[keep[a]], times[keep[b]], times[keep[j]]
        pred = g[a].compose(gtsam.Pose3.Expmap((t - ta) / (tb - ta) * gtsam.Pose3.Logmap(g[a].between(g[b]))))
        d = gtsam.Pose3.Logmap(pred.between(g[j]))
        out[j] = np.linalg.norm(d[:3]), np.linalg.norm(d[3:])
    return out


def jump_samples(stream: PoseStream) -> np.ndarray:
    """Indices (increasing) of the samples of ``stream`` whose pose jumps away from its neighbours' (module
    docstring); empty for a smooth stream."""
    keep = np.arange(len(stream))
    out: list[int] = []
    limit = int(_MAX_SHARE * len(stream))
    while len(out) < limit and len(keep) > 4:
        dev = deviations(stream.times, stream.poses, keep)
        scale = np.maximum(JUMP_FACTOR * np.median(dev, axis=0), _FLOORS)
        score = np.max(dev / scale, axis=1)
        worst = int(np.argmax(score))
        if score[worst] <= 1.0:
            break
        out.append(int(keep[worst]))
        keep = np.delete(keep, worst)
    return np.array(sorted(out), dtype=int)
