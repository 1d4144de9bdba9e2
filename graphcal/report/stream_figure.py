"""The report's figure of the two streams' rotation speeds, on their own stamps and after the time alignment.

Drawn only when a report is written, as SVG by :mod:`graphcal.report.svg` (no matplotlib), and embedded in
``report.html`` like the report's other figures. A curve stops at a gap in its stream's samples (more than four
typical sample intervals without a sample) instead of bridging it: the speeds whose baseline or smoothing window
reaches into the gap are left out, so the curve shows no made-up speed across it.
"""

from __future__ import annotations

import numpy as np

from graphcal.report.svg import Figure, break_at_gaps
from graphcal.streams.coarse import SPEED_SPAN, smoothed_speeds

__all__ = ["speeds_figure"]

_BLUE, _ORANGE = "#1f77b4", "#ff7f0e"


def speeds_figure(alignment) -> Figure:
    """The time alignment in three panels: the rotation speeds (deg/s) of both streams over the whole recording
    with the camera samples moved by the estimated offset; a zoom of about one second where the robot's speed
    changes fastest while the camera stream (moved) has samples, the camera's samples on their own stamps and moved
    (an offset of a few ms is invisible on the whole recording's scale); and the coarse step's correlation of the
    two speed curves against the offset tried, with the fine offset and its sigma.

    Parameters
    ----------
    alignment : graphcal.streams.TimeAlignment (or an image stream's ImageAlignment)
        Its robot and target streams (seconds, each on its own clock), the offset (camera clock minus robot clock,
        s) with its sigma, and the coarse step (``coarse``: lags and scores).

    Returns
    -------
    graphcal.report.svg.Figure
        900 x 800 px.
    """
    robot, target, offset = alignment.robot, alignment.target, alignment.seconds
    window = 3.0 / min(robot.rate, target.rate)
    tr, wr = _speeds(robot, window)
    tc, wc = _speeds(target, window)
    t0 = robot.times[0]
    robot_label, target_label = f"robot stream ({robot.rate:.0f} Hz)", f"target stream ({target.rate:.0f} Hz)"
    fig = Figure(900, 800)
    left, width = 72.0, 810.0
    unit = 0.89 * 800 / (2.8 + 2 * 0.55 * 2.8 / 3)  # px per height ratio: panels 1 : 1 : 0.8, gaps 0.55 of the mean
    gap = 0.55 * unit * 2.8 / 3
    tops = [32.0, 32.0 + unit + gap, 32.0 + 2 * (unit + gap)]
    overview = fig.axes(left, tops[0], width, unit)
    zoom = fig.axes(left, tops[1], width, unit)
    scores = fig.axes(left, tops[2], width, 0.8 * unit)
    overview.line(*break_at_gaps(tr - t0, np.degrees(wr)), _BLUE, width=0.8, label=robot_label)
    overview.line(*break_at_gaps(tc - offset - t0, np.degrees(wc)), _ORANGE, width=0.8, alpha=0.8,
                  label=target_label)  # fmt: skip
    overview.title = (
        f"camera stamps minus the offset {1e3 * offset:+.2f} ms (+- {1e3 * alignment.sigma_seconds:.2f} ms)"
    )
    overview.xlabel = f"robot time [s] from {t0:.3f} s"
    # The zoom: one second around the robot's fastest change of speed (where a shift shows most), among the robot's
    # finite speeds where the camera's speeds, moved by the offset, cover the whole second.
    moved = (tc - offset)[np.isfinite(wc)]
    covered = (tr >= moved.min() + 0.5) & (tr <= moved.max() - 0.5) if len(moved) else np.zeros(len(tr), bool)
    centre = _fastest_change(tr[covered], wr[covered]) if covered.sum() > 2 else _fastest_change(tr, wr)
    span = (centre - 0.5, centre + 0.5)
    near_r = (tr >= span[0]) & (tr <= span[1])
    zoom.line(*break_at_gaps(tr[near_r] - t0, np.degrees(wr[near_r])), _BLUE, width=1.2, label=robot_label)
    for shift, style, colour, words in ((0.0, ":", "#737373", "on its own clock"), (offset, "-", _ORANGE,
                                          "moved by the offset")):  # fmt: skip
        near_c = (tc - shift >= span[0]) & (tc - shift <= span[1])
        zoom.line(*break_at_gaps(tc[near_c] - shift - t0, np.degrees(wc[near_c])), colour, width=1.2, style=style,
                  label=f"target stream, {words}")  # fmt: skip
    zoom.title = "one second where the speed changes fastest"
    zoom.xlabel = f"robot time [s] from {t0:.3f} s"
    for ax in (overview, zoom):
        ax.ylabel = "rotation speed [deg/s]"
        ax.grid_axis = "both"
        ax.legend(loc="upper right", size=8)
    coarse = alignment.coarse
    scores.line(1e3 * np.asarray(coarse.lags), coarse.scores, "#4d4d4d", width=1.0)
    sigma = alignment.sigma_seconds
    scores.vspan(1e3 * (offset - sigma), 1e3 * (offset + sigma), _ORANGE, 0.3)
    scores.vline(1e3 * offset, _ORANGE, 1.0, label=f"fine offset {1e3 * offset:+.2f} ms +- 1 sigma")
    scores.vline(1e3 * coarse.seconds, "#4d4d4d", 0.8, "--", label=f"coarse {1e3 * coarse.seconds:+.1f} ms")
    scores.xlabel = "offset tried [ms] (camera clock minus robot clock)"
    scores.ylabel = "correlation"
    scores.title = "the coarse step: the two speed curves' correlation against the offset"
    scores.grid_axis = "both"
    scores.legend(loc="lower right", size=8)
    return fig


def _fastest_change(t: np.ndarray, speed: np.ndarray) -> float:
    """The time (s) where the speed (rad/s, shape (N,) as ``t``) changes fastest, among the finite changes: the
    speeds next to a gap are NaN (np.argmax would return the first NaN); the first sample if no change is finite."""
    if len(t) < 3:
        return float(t[0])
    change = np.abs(np.gradient(speed, t))
    finite = np.isfinite(change)
    if not finite.any():
        return float(t[0])
    return float(t[int(np.nanargmax(np.where(finite, change, np.nan)))])


def _speeds(stream, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The smoothed speeds (times s, rad/s) with NaN wherever their baseline or window reaches into a gap of the
    stream (more than four typical sample intervals between two samples)."""
    mid, speed = smoothed_speeds(stream, window)
    t = stream.times
    step = np.diff(t)
    gaps = np.flatnonzero(step > 4.0 * np.median(step))
    if not len(gaps):
        return mid, speed
    reach = 0.5 * (SPEED_SPAN + window) + float(np.median(step))
    bad = np.zeros(len(mid), dtype=bool)
    for k in gaps:  # the gap runs from t[k] to t[k + 1]
        bad |= (mid + reach > t[k]) & (mid - reach < t[k + 1])
    return mid, np.where(bad, np.nan, speed)
