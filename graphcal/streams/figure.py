"""The report's figure of the two streams' rotation speeds, on their own stamps and after the time alignment.

Drawn only when a report is written (matplotlib is imported by :func:`speeds_figure`, not by this module), and
embedded in ``report.html`` like the report's other figures (:func:`graphcal.report.figures.figure_png`).
"""

from __future__ import annotations

import numpy as np

from graphcal.streams.coarse import smoothed_speeds

__all__ = ["speeds_figure"]


def speeds_figure(alignment):
    """The rotation speeds (deg/s) of both streams against robot time: above with the camera's own stamps (offset
    0), below with the camera samples moved by the estimated offset.

    Parameters
    ----------
    alignment : graphcal.streams.TimeAlignment
        Its robot and target streams (seconds, each on its own clock) and the offset (camera clock minus robot
        clock, s) with its sigma.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    robot, target = alignment.robot, alignment.target
    window = 3.0 / min(robot.rate, target.rate)
    tr, wr = smoothed_speeds(robot, window)
    tc, wc = smoothed_speeds(target, window)
    t0 = robot.times[0]
    fig = Figure(figsize=(9, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, shift, title in (
        (axes[0], 0.0, "before: each stream on its own clock"),
        (
            axes[1],
            alignment.seconds,
            f"after: camera stamps minus the offset {1e3 * alignment.seconds:+.2f} ms "
            f"(+- {1e3 * alignment.sigma_seconds:.2f} ms)",
        ),
    ):
        ax.plot(tr - t0, np.degrees(wr), lw=0.8, label=f"robot stream ({robot.rate:.0f} Hz)")
        ax.plot(tc - shift - t0, np.degrees(wc), lw=0.8, label=f"target stream ({target.rate:.0f} Hz)", alpha=0.8)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("rotation speed [deg/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel(f"robot time [s] from {t0:.3f} s")
    # Fixed margins, not tight_layout: that would draw the figure once more.
    fig.subplots_adjust(left=0.08, right=0.98, top=0.94, bottom=0.1, hspace=0.25)
    return fig
