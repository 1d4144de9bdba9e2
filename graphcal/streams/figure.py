"""The report's figure of the two streams' rotation speeds, on their own stamps and after the time alignment.

Drawn only when a report is written (matplotlib is imported by :func:`speeds_figure`, not by this module), and
embedded in ``report.html`` like the report's other figures (:func:`graphcal.report.figures.figure_png`).
"""

from __future__ import annotations

import numpy as np

from graphcal.streams.coarse import smoothed_speeds

__all__ = ["speeds_figure"]


def speeds_figure(alignment):
    """The time alignment in three panels: the rotation speeds (deg/s) of both streams over the whole recording
    with the camera samples moved by the estimated offset; a zoom of about one second where the speed changes
    fastest, the camera's samples on their own stamps and moved (an offset of a few ms is invisible on the whole
    recording's scale); and the coarse step's correlation of the two speed curves against the offset tried, with
    the fine offset and its sigma.

    Parameters
    ----------
    alignment : graphcal.streams.TimeAlignment (or an image stream's ImageAlignment)
        Its robot and target streams (seconds, each on its own clock), the offset (camera clock minus robot clock,
        s) with its sigma, and the coarse step (``coarse``: lags and scores).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    robot, target, offset = alignment.robot, alignment.target, alignment.seconds
    window = 3.0 / min(robot.rate, target.rate)
    tr, wr = smoothed_speeds(robot, window)
    tc, wc = smoothed_speeds(target, window)
    t0 = robot.times[0]
    robot_label, target_label = f"robot stream ({robot.rate:.0f} Hz)", f"target stream ({target.rate:.0f} Hz)"
    fig = Figure(figsize=(9, 8))
    overview, zoom, scores = fig.subplots(3, 1, gridspec_kw={"height_ratios": [1.0, 1.0, 0.8]})
    overview.plot(tr - t0, np.degrees(wr), lw=0.8, label=robot_label)
    overview.plot(tc - offset - t0, np.degrees(wc), lw=0.8, alpha=0.8, label=target_label)
    overview.set_title(
        f"camera stamps minus the offset {1e3 * offset:+.2f} ms (+- {1e3 * alignment.sigma_seconds:.2f} ms)",
        fontsize=10,
    )
    overview.set_xlabel(f"robot time [s] from {t0:.3f} s")
    # The zoom: one second around the robot's fastest change of speed (where a shift shows most).
    centre = tr[int(np.argmax(np.abs(np.gradient(wr, tr))))] if len(tr) > 2 else tr[0]
    span = (centre - 0.5, centre + 0.5)
    near_r = (tr >= span[0]) & (tr <= span[1])
    zoom.plot(tr[near_r] - t0, np.degrees(wr[near_r]), lw=1.2, color="tab:blue", label=robot_label)
    for shift, style, colour, words in ((0.0, ":", "0.45", "on its own clock"), (offset, "-", "tab:orange",
                                          "moved by the offset")):  # fmt: skip
        near_c = (tc - shift >= span[0]) & (tc - shift <= span[1])
        zoom.plot(tc[near_c] - shift - t0, np.degrees(wc[near_c]), style, color=colour, lw=1.2,
                  label=f"target stream, {words}")  # fmt: skip
    zoom.set_title("one second where the speed changes fastest", fontsize=10)
    zoom.set_xlabel(f"robot time [s] from {t0:.3f} s")
    for ax in (overview, zoom):
        ax.set_ylabel("rotation speed [deg/s]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    coarse = alignment.coarse
    scores.plot(1e3 * np.asarray(coarse.lags), coarse.scores, lw=1.0, color="0.3")
    sigma = alignment.sigma_seconds
    scores.axvspan(1e3 * (offset - sigma), 1e3 * (offset + sigma), color="tab:orange", alpha=0.3, lw=0)
    scores.axvline(1e3 * offset, color="tab:orange", lw=1.0, label=f"fine offset {1e3 * offset:+.2f} ms +- 1 sigma")
    scores.axvline(1e3 * coarse.seconds, color="0.3", ls="--", lw=0.8, label=f"coarse {1e3 * coarse.seconds:+.1f} ms")
    scores.set_xlabel("offset tried [ms] (camera clock minus robot clock)")
    scores.set_ylabel("correlation")
    scores.set_title("the coarse step: the two speed curves' correlation against the offset", fontsize=10)
    scores.grid(alpha=0.3)
    scores.legend(loc="lower right", fontsize=8)
    # Fixed margins, not tight_layout: that would draw the figure once more.
    fig.subplots_adjust(left=0.08, right=0.98, top=0.96, bottom=0.07, hspace=0.55)
    return fig
