"""The report's figures of numbers: the error per iteration and the residuals per image.

Drawn with matplotlib's object API (no pyplot, no global backend change), so the report can be made from any
program, headless or not. The 3D view of the frames is in :mod:`graphcal.report.frames`, the correlation matrix
is a table of the page (:mod:`graphcal.report.correlations`).
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["figure_png", "history_figure", "residual_figure"]

BAD = "#d62728"  # images and marks that do not fit the others
OK = "#1f77b4"
_DPI = 100
#: Beyond this many pose pairs (a stream has thousands) their residuals are drawn as lines over the pair index,
#: without a label per pair: bars and labels would be thinner than a pixel and take most of the report's time.
MANY_POSE_PAIRS = 100


def figure_png(fig: Figure) -> bytes:
    """The figure as PNG bytes (100 dpi), drawn once with the Agg canvas (no pyplot, no global backend).

    Stored with a palette of 256 colours (PIL's fast octree): line art keeps its look at a third of the bytes of
    a true-colour PNG.
    """
    from PIL import Image

    fig.set_dpi(_DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgb = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1).convert("RGB")
    buf = io.BytesIO()
    rgb.quantize(256, method=Image.Quantize.FASTOCTREE).save(buf, format="PNG")
    return buf.getvalue()


def history_figure(result) -> Figure:
    """The error per iteration (0 = start values): RMS reprojection error [px] and RMS 3D error [mm].

    Parameters
    ----------
    result : graphcal.Result
        Its ``history_pixels`` and ``history_metres`` (None entries are not drawn; a pose-pair result has no
        reprojection error, and the figure says so).

    Returns
    -------
    matplotlib.figure.Figure
    """
    px = np.array([np.nan if v is None else v for v in result.history_pixels], dtype=float)
    mm = 1000.0 * np.array([np.nan if v is None else v for v in result.history_metres], dtype=float)
    it = np.arange(len(px))
    verdict = "converged" if result.converged else "NOT converged"
    fig = Figure(figsize=(7.5, 5.0))
    if not np.any(np.isfinite(px)):
        ax = fig.add_subplot(1, 1, 1)
        ax.text(
            0.5,
            0.5,
            f"{result.iterations} iterations, {verdict}.\nNo marks (pose pairs only): there is no "
            "reprojection error per iteration.\nThe pose residuals are in the residuals figure.",
            ha="center",
            va="center",
            fontsize=10,
        )
        ax.set_axis_off()
        return fig
    axes = fig.subplots(2, 1, sharex=True)
    for ax, values, colour, marker, label in (
        (axes[0], px, OK, "o", "RMS reprojection error [px]"),
        (axes[1], mm, "#ff7f0e", "s", "RMS 3D error [mm]\n(distance to lines of sight)"),
    ):
        ax.plot(it, values, marker + "-", color=colour)
        ax.set_ylabel(label, fontsize=9)
        good = values[np.isfinite(values) & (values > 0)]
        if len(good) and good.max() > 20 * good.min():
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if len(good):
            ax.annotate(
                f"final {values[-1]:.3g}",
                (it[-1], values[-1]),
                textcoords="offset points",
                xytext=(-4, 6),
                ha="right",
                fontsize=8,
                color=colour,
            )
    axes[1].set_xlabel("iteration (0 = start values)")
    axes[1].set_xticks(it if len(it) <= 25 else np.linspace(0, it[-1], 11).round())
    # Titles at a fixed height (y=1): matplotlib then skips placing them clear of the axes' decorations, a layout
    # pass per axes that these figures do not need (no tick labels on top).
    axes[0].set_title(f"Error per iteration: {result.iterations} iterations, {verdict}", fontsize=10, y=1.0)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.1, top=0.93, hspace=0.12)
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
    matplotlib.figure.Figure
        One panel for the images observed through marks (images that do not fit the others in red, outlier
        counts printed), one for the pose observations.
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
    fig = Figure(figsize=(width, height))
    outlier_images = {f.image for f in result.outlier_images}
    sub = 1
    if mark_rows:
        ax = fig.add_subplot(panels, 1, sub)
        sub += 1
        rms = [math.sqrt(np.mean(np.sum(result.residuals[k] ** 2, axis=1))) for k, _ in mark_rows]
        big = [float(np.sqrt(np.sum(result.residuals[k] ** 2, axis=1)).max()) for k, _ in mark_rows]
        nout = [len(result.outlier_points[k]) for k, _ in mark_rows]
        x = np.arange(len(mark_rows))
        colours = [BAD if idx in outlier_images else OK for _, idx in mark_rows]
        ax.bar(x, rms, color=colours, label="RMS of the image's marks")
        ax.plot(x, big, "v", color="k", markersize=5, label="largest residual of the image")
        ax.axhline(
            result.rms_pixels, color="0.4", linestyle="--", linewidth=1, label=f"overall RMS {result.rms_pixels:.3g} px"
        )
        for xi, count, top in zip(x, nout, big):
            if count:
                ax.annotate(
                    f"{count} outlier{'s' if count > 1 else ''}",
                    (xi, top),
                    textcoords="offset points",
                    xytext=(0, 6),
                    ha="center",
                    fontsize=7,
                    color=BAD,
                )
        ax.set_ylabel("reprojection error [px]")
        ax.set_xticks(x)
        ax.set_xticklabels(
            [label(idx) for _, idx in mark_rows],
            rotation=60 if len(x) > 6 else 0,
            ha="right" if len(x) > 6 else "center",
            fontsize=8,
        )
        ax.set_xlim(-0.6, len(x) - 0.4)
        ax.set_ylim(0, max(big) * 1.4 if big else 1)  # room for the one-row legend
        title = "Residuals per image"
        if outlier_images:
            title += " (red: images that do not fit the others)"
        ax.set_title(title, y=1.0)
        ax.legend(fontsize=8, loc="upper left", ncol=3, framealpha=0.9)
        ax.grid(axis="y", alpha=0.3)
    if pose_rows:
        ax = fig.add_subplot(panels, 1, sub)
        res = np.array([result.pose_residuals[idx] for _, idx in pose_rows])
        rot = np.degrees(np.linalg.norm(res[:, :3], axis=1))
        trans = 1000.0 * np.linalg.norm(res[:, 3:], axis=1)
        x = np.arange(len(pose_rows))
        ax2 = ax.twinx()
        if many:  # lines over the pair index (for a stream: time order)
            ax.plot([idx for _, idx in pose_rows], rot, lw=0.6, color=OK, label="rotation [deg]")
            ax2.plot([idx for _, idx in pose_rows], trans, lw=0.6, color="#ff7f0e", alpha=0.8)
            ax.set_xlabel(f"pose pair ({len(pose_rows)}; the largest residuals are listed in the table below)")
        else:
            ax.bar(x - 0.2, rot, width=0.4, color=OK, label="rotation [deg]")
            ax2.bar(x + 0.2, trans, width=0.4, color="#ff7f0e", label="translation [mm]")
            ax.set_xticks(x)
            ax.set_xticklabels(
                [label(idx) for _, idx in pose_rows],
                rotation=60 if len(x) > 6 else 0,
                ha="right" if len(x) > 6 else "center",
                fontsize=8,
            )
        ax.set_ylabel("rotation residual [deg]", color=OK)
        ax2.set_ylabel("translation residual [mm]", color="#ff7f0e")
        ax.set_title("Residual per pose pair: measured plate pose against the calibrated chain", fontsize=10, y=1.0)
        ax.grid(axis="y", alpha=0.3)
    if not panels:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "no residuals", ha="center", va="center")
        ax.set_axis_off()
    # Margins from the labels' sizes (in inches), not tight_layout: that would draw the figure once more.
    fig.subplots_adjust(
        left=0.75 / width,
        right=1 - (0.75 if pose_rows else 0.2) / width,
        top=1 - title_h / height,
        bottom=(below + 0.05) / height,
        hspace=(title_h + below) / axes_h,
    )
    return fig


def _tick_label_depth(labels, rotated: bool) -> float:
    """How far [in] the x tick labels (8 pt) reach below their axes: DejaVu Sans averages about 0.6 em a
    character, and rotated labels (60 degrees) reach down by sin 60 of their length."""
    if not labels:
        return 0.3
    if not rotated:
        return 0.3
    longest = max(len(t) for t in labels)
    return 0.15 + longest * 0.6 * 8 / 72 * math.sin(math.radians(60))
