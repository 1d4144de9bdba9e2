"""The report's figures of numbers: the error per iteration and the residuals per image.

Drawn as SVG by :mod:`graphcal.report.svg` (no matplotlib): each figure is an inline ``<svg>`` of the page. The 3D
view of the frames is in :mod:`graphcal.report.frames`, the correlation matrix is a table of the page
(:mod:`graphcal.report.correlations`).
"""

from __future__ import annotations

import math

import numpy as np

from graphcal.report.svg import Figure, text_width

__all__ = ["history_figure", "residual_figure", "MANY_POSE_PAIRS"]

BAD = "#d62728"  # images and marks that do not fit the others
OK = "#1f77b4"
SECOND = "#ff7f0e"
#: Beyond this many pose pairs (a stream has thousands) their residuals are drawn as lines over the pair index,
#: without a label per pair: bars and labels would be thinner than a pixel.
MANY_POSE_PAIRS = 100
_DPI = 100  # pixels per inch of the figures' layout (sizes below in inches, as a 100-dpi matplotlib figure's)


def history_figure(result) -> Figure:
    """The error per iteration (0 = start values): RMS reprojection error [px] and RMS 3D error [mm].

    Parameters
    ----------
    result : graphcal.Result
        Its ``history_pixels`` and ``history_metres`` (None entries are not drawn; a pose-pair result has no
        reprojection error, and the figure says so).

    Returns
    -------
    graphcal.report.svg.Figure
        750 x 500 px: two panels over the iteration, each on a log axis when its values span more than 20x.
    """
    px = np.array([np.nan if v is None else v for v in result.history_pixels], dtype=float)
    mm = 1000.0 * np.array([np.nan if v is None else v for v in result.history_metres], dtype=float)
    it = np.arange(len(px))
    verdict = "converged" if result.converged else "NOT converged"
    fig = Figure(750, 500)
    if not np.any(np.isfinite(px)):
        for k, words in enumerate((
            f"{result.iterations} iteration{'s' * (result.iterations != 1)}, {verdict}.",
            "No marks (pose pairs only): there is no reprojection error per iteration.",
            "The pose residuals are in the residuals figure.",
        )):  # fmt: skip
            fig.text(375, 225 + 18 * k, words, size=10, anchor="middle")
        return fig
    left, right, top, bottom, gap = 0.13 * 750, 0.97 * 750, 0.07 * 500, 0.9 * 500, 0.12
    h = (bottom - top) / (2 + gap)
    panels = (
        (px, OK, "o", "RMS reprojection error [px]"),
        (mm, SECOND, "s", "RMS 3D error [mm]\n(distance to lines of sight)"),
    )
    for k, (values, colour, marker, label) in enumerate(panels):
        good = values[np.isfinite(values) & (values > 0)]
        log = bool(len(good) and good.max() > 20 * good.min())
        ax = fig.axes(left, top + k * h * (1 + gap), right - left, h, yscale="log" if log else "linear")
        ax.line(it, values, colour, width=1.5, marker=marker, marker_size=6)
        ax.ylabel, ax.label_size = label, 9
        ax.grid_axis = "both"
        if len(good):
            ax.annotate(it[-1], values[-1], f"final {values[-1]:.3g}", dx=-4, dy=6, anchor="end", colour=colour)
        ax.set_xticks(it if len(it) <= 25 else np.linspace(0, it[-1], 11).round())
        if k == 0:
            ax.title = f"Error per iteration: {result.iterations} iteration{'s' * (result.iterations != 1)}, {verdict}"
            ax.x_ticks_shown = False  # the panels share the iteration axis: labels under the lower one
        else:
            ax.xlabel = "iteration (0 = start values)"
    return fig


def residual_figure(result, image_names) -> Figure:
    """The residuals per image used: RMS and largest mark residual [px], pose residuals in deg and mm.

    Parameters
    ----------
    result : graphcal.Result
    image_names : sequence of str or None
        Per problem image, its name (the axis labels).

    Returns
    -------
    graphcal.report.svg.Figure
        One panel for the images observed through marks (a bar per image, its height the RMS of the image's mark
        residuals; images that do not fit the others in red, outlier counts printed), one for the pose
        observations (beyond :data:`MANY_POSE_PAIRS` pairs, lines over the pair index).
    """
    mark_rows = [(k, idx) for k, idx in enumerate(result.images) if len(result.residuals[k])]
    pose_rows = [(k, idx) for k, idx in enumerate(result.images) if idx in result.pose_residuals]
    panels = (1 if mark_rows else 0) + (1 if pose_rows else 0)
    n = max(len(result.images), 1)
    width = min(max(7.5, 0.32 * n + 2.5), 20.0)
    label = (lambda i: f"{i}: {image_names[i]}") if image_names is not None else (lambda i: str(i))
    many = len(pose_rows) > MANY_POSE_PAIRS
    labelled = mark_rows + ([] if many else pose_rows)
    below = _tick_label_depth([label(idx) for _, idx in labelled], rotated=n > 6)
    if many:
        n = len(mark_rows)
        width = 10.0 if not mark_rows else min(max(7.5, 0.32 * n + 2.5), 20.0)
        below = max(below, 0.55)  # the x axis' own label
    axes_h, title_h = 2.8, 0.45  # inches: each panel's axes, and its title above it
    height = max(panels, 1) * (axes_h + title_h + below) + 0.1
    fig = Figure(_DPI * width, _DPI * height)
    if not panels:
        fig.text(fig.width / 2, fig.height / 2, "no residuals", size=10, anchor="middle", valign="middle")
        return fig
    left, right = 0.75 * _DPI, _DPI * (width - (0.75 if pose_rows else 0.2))
    top = title_h * _DPI
    if mark_rows:
        _mark_panel(fig.axes(left, top, right - left, axes_h * _DPI), result, mark_rows, label)
        top += (axes_h + below + title_h) * _DPI
    if pose_rows:
        _pose_panel(fig.axes(left, top, right - left, axes_h * _DPI), result, pose_rows, label, many)
    return fig


def _mark_panel(ax, result, mark_rows, label) -> None:
    """A bar per image of the RMS of its mark residuals [px], a triangle at its largest, the overall RMS."""
    outlier_images = {f.image for f in result.outlier_images}
    rms = [math.sqrt(np.mean(np.sum(result.residuals[k] ** 2, axis=1))) for k, _ in mark_rows]
    big = [float(np.sqrt(np.sum(result.residuals[k] ** 2, axis=1)).max()) for k, _ in mark_rows]
    nout = [len(result.outlier_points[k]) for k, _ in mark_rows]
    x = np.arange(len(mark_rows))
    colours = [BAD if idx in outlier_images else OK for _, idx in mark_rows]
    ax.bars(x, rms, 0.8, colours, label="RMS of the image's marks")
    ax.scatter(x, big, "v", "#000", size=5, label="largest residual of the image")
    ax.hline(result.rms_pixels, "#666666", 1.0, "--", label=f"overall RMS {result.rms_pixels:.3g} px")
    for xi, count, top in zip(x, nout, big):
        if count:
            ax.annotate(xi, top, f"{count} outlier{'s' if count > 1 else ''}", dx=0, dy=6, anchor="middle", size=7,
                        colour=BAD)  # fmt: skip
    ax.ylabel = "reprojection error [px]"
    rotated = len(x) > 6
    ax.set_xticks(x, [label(idx) for _, idx in mark_rows], rotation=60 if rotated else 0, size=8)
    ax.set_xlim(-0.6, len(x) - 0.4)
    ax.set_ylim(0, max(big) * 1.4 if big else 1)  # room for the one-row legend
    ax.title = "Residuals per image" + (" (red: images that do not fit the others)" if outlier_images else "")
    ax.title_size = 12
    ax.legend(loc="upper left", ncol=3, size=8)
    ax.grid_axis = "y"


def _pose_panel(ax, result, pose_rows, label, many: bool) -> None:
    """Each pose pair's rotation residual [deg] (left axis) and translation residual [mm] (right axis)."""
    res = np.array([result.pose_residuals[idx] for _, idx in pose_rows])
    rot = np.degrees(np.linalg.norm(res[:, :3], axis=1))
    trans = 1000.0 * np.linalg.norm(res[:, 3:], axis=1)
    x = np.arange(len(pose_rows))
    ax2 = ax.twinx()
    if many:  # lines over the pair index (for a stream: time order)
        ax.line([idx for _, idx in pose_rows], rot, OK, width=0.6, label="rotation [deg]")
        ax2.line([idx for _, idx in pose_rows], trans, SECOND, width=0.6, alpha=0.8, label="translation [mm]")
        ax.xlabel = f"pose pair ({len(pose_rows)}; the largest residuals are listed in the table below)"
    else:
        ax.bars(x - 0.2, rot, 0.4, OK, label="rotation [deg]")
        ax2.bars(x + 0.2, trans, 0.4, SECOND, label="translation [mm]")
        ax.set_xticks(x, [label(idx) for _, idx in pose_rows], rotation=60 if len(x) > 6 else 0, size=8)
        ax.set_xlim(-0.6, len(x) - 0.4)
        ax.set_ylim(0, 1.15 * max(float(rot.max()), 1e-12))
        ax2.set_ylim(0, 1.15 * max(float(trans.max()), 1e-12))
    ax.ylabel, ax.ylabel_colour = "rotation residual [deg]", OK
    ax2.ylabel, ax2.ylabel_colour = "translation residual [mm]", SECOND
    ax.title = "Residual per pose pair: measured plate pose against the calibrated chain"
    ax.grid_axis = "y"
    ax.legend(loc="upper right", ncol=2, size=8, extra=[ax2])


def _tick_label_depth(labels, rotated: bool) -> float:
    """How far [in] the x tick labels (8 pt) reach below their axes: rotated labels (60 degrees) reach down by
    sin 60 of their length."""
    if not labels or not rotated:
        return 0.3
    longest = max(text_width(t, 8) for t in labels) / _DPI
    return 0.15 + longest * math.sin(math.radians(60))
