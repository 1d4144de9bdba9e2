"""The coarse time offset: where the two streams' rotation speeds agree best (normalised cross-correlation).

The robot's tool and the camera (moving camera) or the plate (stationary camera) are one rigid body, so the angle
per second the robot stream turns through equals the one the target stream sees, whatever the unknown hand-eye
poses: the speeds ``|omega(t)|`` of both streams are the same curve, shifted by the clocks' offset. The offset
``d`` is the camera clock minus the robot clock: an instant the robot stamps ``t`` is stamped ``t + d`` by the
camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graphcal.errors import InputError
from graphcal.streams.screening import jump_samples
from graphcal.streams.stream import PoseStream

__all__ = ["CoarseOffset", "coarse_offset", "smoothed_speeds", "usable_offsets", "range_words"]

# The correlation grid's step: half the faster stream's period, at most 5 ms (the parabola refines below it).
_MAX_GRID_STEP = 5e-3
# Seconds of overlap the correlation needs at an offset to count it.
_MIN_OVERLAP = 2.0
# The rotation speeds are angles over this baseline, s: over neighbouring samples, the target stream's pose noise
# (0.36 deg per sample on the ETH set, at 30 Hz) swamps the speed (ETH: correlation 0.08 over neighbours, 0.94 over
# 0.2 s); both streams are low-passed alike, so the lag is kept.
SPEED_SPAN = 0.2


@dataclass(frozen=True)
class CoarseOffset:
    """The cross-correlation's answer.

    Attributes
    ----------
    seconds : float
        The offset (camera clock minus robot clock), s.
    correlation : float
        The normalised correlation of the two speed curves at that offset (1 = identical shapes).
    lags : (L,) float
        The offsets tried, s.
    scores : (L,) float
        The correlation at each (NaN where the streams overlap less than 2 s).
    search_range : (float, float)
        The offsets asked for, s.
    searched : (float, float)
        The offsets searched, s: the search range less the offsets at which the streams share less than half the
        shorter one (:func:`usable_offsets`).
    jumps : (J,) int
        The target-stream samples left out of the correlation: their poses jump away from their neighbours'
        (:func:`graphcal.streams.screening.jump_samples`).
    """

    seconds: float
    correlation: float
    lags: np.ndarray
    scores: np.ndarray
    searched: tuple = (-np.inf, np.inf)
    search_range: tuple = (-np.inf, np.inf)
    jumps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


def range_words(coarse: CoarseOffset, key: str) -> str:
    """What a refusal at the coarse offset adds about the search range, after its "Check that ..." (``key``: the
    range's name for the reader, e.g. ``time_alignment.search_range``): a clock offset outside it pairs the wrong
    samples, which no other mistake explains; said louder when the best offset lies in the outer tenth of the
    offsets searched (a trial: the camera clock 1.5 s late, the search to 0.5 s, the best at -463.8 ms)."""
    lo, hi = coarse.searched
    a, b = coarse.search_range
    words = f", and that the clocks' offset lies within {key} [{a:g}, {b:g}] s"
    if min(coarse.seconds - lo, hi - coarse.seconds) < 0.1 * (hi - lo):
        words += f" (the coarse search's best, {1e3 * coarse.seconds:+.1f} ms, is near its end: widen it)"
    return words


def smoothed_speeds(stream: PoseStream, window: float, span: float = SPEED_SPAN) -> tuple[np.ndarray, np.ndarray]:
    """(K,) times (s) and rotation speeds (rad/s) of ``stream`` over a ``span`` seconds baseline, averaged over
    ``window`` seconds (a moving mean over the speeds whose mid times lie within it; it damps the noise that
    differencing noisy poses amplifies)."""
    mid, speed = stream.rotation_speeds(span)
    if window <= 0:
        return mid, speed
    csum = np.concatenate([[0.0], np.cumsum(speed)])
    lo = np.searchsorted(mid, mid - window / 2, side="left")
    hi = np.searchsorted(mid, mid + window / 2, side="right")
    return mid, (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)


def usable_offsets(robot: PoseStream, target: PoseStream) -> tuple[float, float]:
    """(lowest, highest) offset, s, at which the streams overlap by at least half the shorter one's span.

    At offset ``d`` the camera samples lie at robot times ``[c0 - d, c1 - d]``; their overlap with ``[r0, r1]`` is
    concave in ``d``, so it is at least ``S / 2`` (``S`` the shorter span) exactly between these two offsets.
    """
    r0, r1, c0, c1 = robot.times[0], robot.times[-1], target.times[0], target.times[-1]
    half = 0.5 * min(r1 - r0, c1 - c0)
    return float(c0 - r1 + half), float(c1 - r0 - half)


def _searched(robot: PoseStream, target: PoseStream, lo: float, hi: float) -> tuple[float, float]:
    """The offsets of ``[lo, hi]`` to search: those at which the streams share at least half the shorter one
    (:func:`usable_offsets`; at the others the speeds' correlation rests on a small part of the recording and can
    peak by chance). A range that reaches offsets at which the recordings do not overlap at all is refused: it is
    far beyond the recording (and a range of minutes on a recording of seconds costs minutes of correlations).
    Ranges that miss every 2 s of overlap get the clocks-on-other-epochs error of :func:`coarse_offset` instead."""
    a, b = usable_offsets(robot, target)
    r0, r1, c0, c1 = robot.times[0], robot.times[-1], target.times[0], target.times[-1]
    if hi < c0 - r1 + _MIN_OVERLAP or lo > c1 - r0 - _MIN_OVERLAP:  # nowhere 2 s of overlap: another epoch
        return lo, hi
    if lo < c0 - r1 or hi > c1 - r0:
        inside = (max(lo, a), min(hi, b)) if max(lo, a) < min(hi, b) else (a, b)
        raise InputError(
            "search_range",
            f"[{lo:g}, {hi:g}] s reaches offsets at which the robot stream ({r0:.3f} ... {r1:.3f} s, "
            f"{r1 - r0:.3g} s) and the target stream ({c0:.3f} ... {c1:.3f} s, {c1 - c0:.3g} s) do not overlap at "
            f"all: it is far beyond the recording. Search within [{np.ceil(inside[0] * 1e3) / 1e3:g}, "
            f"{np.floor(inside[1] * 1e3) / 1e3:g}] s (the streams share at least half the shorter one from "
            f"{a:+.3f} to {b:+.3f} s; beyond, the rotation speeds' correlation rests on a small part of the "
            "recording), or narrower",
        )
    if max(lo, a) >= min(hi, b):
        raise InputError(
            "search_range",
            f"[{lo:g}, {hi:g}] s holds no offset at which the robot stream ({r0:.3f} ... {r1:.3f} s) and the "
            f"target stream ({c0:.3f} ... {c1:.3f} s) share half the shorter one (from {a:+.3f} to {b:+.3f} s): "
            "move the search range there",
        )
    return max(lo, a), min(hi, b)


def coarse_offset(
    robot: PoseStream, target: PoseStream, search_range: tuple[float, float], smoothing: float | None = None
) -> CoarseOffset:
    """The offset in ``search_range`` at which the rotation speeds of ``robot`` and ``target`` correlate best.

    Parameters
    ----------
    robot, target : PoseStream
        The robot stream (robot clock) and the target stream (camera clock); their poses' frames do not matter.
    search_range : (float, float)
        Lowest and highest offset to try, s (camera clock minus robot clock).
    smoothing : float, optional
        Width of the moving mean applied to both speed curves, s; default three periods of the slower stream.

    Raises
    ------
    InputError
        ``search_range`` empty; the streams overlapping by less than 2 s at every offset in it; reaching offsets at
        which they do not overlap at all (offsets at which they share less than half the shorter one are left out
        of the search: ``searched``); a stream that
        does not rotate (nothing to correlate); the best correlation at an end of the range (widen it).

    The target stream's samples whose poses jump away from their neighbours' are left out of the correlation
    (``jumps``; :mod:`graphcal.streams.screening`).
    """
    lo, hi = (float(v) for v in search_range)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise InputError(
            "search_range", f"must be (lowest, highest) offset in seconds, lowest < highest, got {search_range}"
        )
    lo_s, hi_s = _searched(robot, target, lo, hi)
    # A few gross poses (a wrong PnP solution) would make spikes of speed that outweigh a short stream's curve.
    jumps = jump_samples(target)
    if len(jumps):
        keep = np.setdiff1d(np.arange(len(target)), jumps)
        target = PoseStream(target.times[keep], target.poses[keep], target.name)
    slow = min(robot.rate, target.rate)
    window = 3.0 / slow if smoothing is None else float(smoothing)
    tr, wr = smoothed_speeds(robot, window)
    tc, wc = smoothed_speeds(target, window)
    for name, w in (("robot stream", wr), ("target stream", wc)):
        if np.ptp(w) < 1e-6:
            raise InputError(
                name,
                "does not rotate: the time offset is found from rotation speeds, and a stream that never turns has "
                "none to compare",
            )
    step = min(_MAX_GRID_STEP, 0.5 / max(robot.rate, target.rate))
    lags = np.arange(lo_s, hi_s + 0.5 * step, step)
    scores = np.full(len(lags), np.nan)
    for i, d in enumerate(lags):
        start, end = max(tr[0], tc[0] - d), min(tr[-1], tc[-1] - d)
        if end - start < _MIN_OVERLAP:
            continue
        grid = np.arange(start, end, step)
        a = np.interp(grid, tr, wr)
        b = np.interp(grid + d, tc, wc)
        a, b = a - a.mean(), b - b.mean()
        # (einsum, not np.dot: BLAS's threads for these 10^4-long dot products cost 100x more than the products
        # on a loaded machine, 5 s against 0.03 s of CPU on the ETH set)
        denom = np.sqrt(np.einsum("i,i->", a, a) * np.einsum("i,i->", b, b))
        if denom > 0:
            scores[i] = float(np.einsum("i,i->", a, b) / denom)
    if not np.any(np.isfinite(scores)):
        raise InputError(
            "search_range",
            f"the robot stream ({robot.times[0]:.3f} ... {robot.times[-1]:.3f} s) and the target stream "
            f"({target.times[0]:.3f} ... {target.times[-1]:.3f} s) overlap by less than {_MIN_OVERLAP:g} s at every "
            f"offset from {lo:g} to {hi:g} s: are the clocks on different epochs? Widen or move the search range",
        )
    best = int(np.nanargmax(scores))
    if best in (0, len(lags) - 1) or not (np.isfinite(scores[best - 1]) and np.isfinite(scores[best + 1])):
        raise InputError(
            "search_range",
            f"the rotation speeds agree best at {lags[best]:+.3f} s, the end of the search range {lo:g} ... {hi:g} s"
            + (
                f" as searched ({lo_s:+.3f} ... {hi_s:+.3f} s: beyond, the streams share less than half the shorter "
                "one, and their correlation means little): the streams may not show their offset"
                if (lo_s, hi_s) != (lo, hi)
                else ": the true offset may lie outside it; widen the range"
            ),
        )
    # A parabola through the peak and its neighbours places it between grid steps.
    y0, y1, y2 = scores[best - 1], scores[best], scores[best + 1]
    curvature = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / curvature if curvature < 0 else 0.0
    return CoarseOffset(
        float(lags[best] + np.clip(shift, -1, 1) * step), float(y1), lags, scores, (lo_s, hi_s), (lo, hi), jumps
    )
