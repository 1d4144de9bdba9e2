"""A calibration report: matplotlib figures saved as PNG files and one self-contained HTML page that embeds them.

What the report shows (docs/cli.md, "The report"):

- a verdict: converged or not, the reprojection RMS, the 3D errors, and every warning in plain words (degenerate
  motion, outliers, dropped images, images without a plate, the input-pose check);
- both calibrated poses with their standard deviations, the camera's pose inverted, and the strongest correlations;
- ``history.png``: the error per iteration;
- ``residuals.png``: the RMS and largest residual of each image;
- ``frames.png``: a 3D view of the base, tool, camera and plate frames for every robot pose;
- ``correlations.png``: the correlation matrix of the 12 pose parameters;
- ``images/image-NNN.png``: one per image observed through marks: the plate projected through the calibrated
  chain, the measured marks and their residual vectors (magnified; the factor is printed) drawn over the image, as
  HALCON's ``disp_caltab`` draws the plate; without the image file, over an empty frame of the image's size.

Figures are drawn with matplotlib's object API (no pyplot, no global backend change), so the report can be made
from any program, headless or not.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from graphcal.errors import InputError
from graphcal.io.atomic import write_atomic
from graphcal.pose import invert, matrix_to_halcon_pose

__all__ = ["ReportFiles", "write_report", "plain_warnings", "pose_table", "load_image"]

_SETUP_WORDS = {
    "moving": "moving camera (eye-in-hand): the camera rides on the robot tool, the plate stands still",
    "stationary": "stationary camera (eye-to-hand): the camera stands still, the robot carries the plate",
}
_COLOURS = {"x": "#d62728", "y": "#2ca02c", "z": "#1f77b4"}
_BAD = "#d62728"
_OK = "#1f77b4"
_DPI = 100


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    html : pathlib.Path
        The self-contained page (every PNG embedded).
    figures : dict of str to pathlib.Path
        ``'history'``, ``'residuals'``, ``'frames'``, ``'correlations'`` (when there is a covariance).
    images : tuple of pathlib.Path
        One overlay per image observed through marks, in image order.
    """

    html: Path
    figures: dict = field(default_factory=dict)
    images: tuple = ()

    @property
    def pngs(self) -> list[Path]:
        return list(self.figures.values()) + list(self.images)


# ------------------------------------------------------------------------------------------------ helpers
def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    return buf.getvalue()


def _write(path: Path, data: bytes) -> Path:
    return write_atomic(path, data, overwrite=True)  # report files belong to the results folder being written


def load_image(source: Any) -> np.ndarray | None:
    """An image as a numpy array: an array is returned as it is, a path is read with OpenCV (None if unreadable)."""
    if source is None:
        return None
    if isinstance(source, np.ndarray):
        return source
    path = Path(os.fspath(source))
    if not path.is_file():
        return None
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        return None
    if img.ndim == 3 and img.shape[2] >= 3:
        img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB)
    if img.dtype != np.uint8:  # 16-bit images: scale to 8 bit for display
        img = img.astype(float)
        top = np.percentile(img, 99.9) or 1.0
        img = np.clip(255.0 * img / top, 0, 255).astype(np.uint8)
    return img


def _mm(v: float) -> str:
    return f"{1000.0 * v:.3f}"


def _sig(v: float) -> str:
    return f"{v:.2g}" if v else "held"


def _names(result) -> tuple[str, str]:
    x_name = next(n for n in result.poses if n.startswith("cam_H_"))
    z_name = next(n for n in result.poses if n != x_name)
    return x_name, z_name


def pose_table(result) -> list[dict]:
    """Rows of the summary table: one per calibrated pose, values and standard deviations.

    Each row: ``name``, ``values`` (tx, ty, tz in metres, then the three angles of the pose type in degrees),
    ``sigmas`` (same units; 0 for held parameters), ``type`` (HALCON pose type code). The camera pose comes first.
    Standard deviations are those of the covariance's pose parameters (HALCON type 0 unless other types were
    asked for: ``R = Rx(rx) Ry(ry) Rz(rz)``, translation in the parent frame).
    """
    cov = result.covariance
    sd = cov.standard_deviations
    rows = []
    for name in _names(result):
        block = cov.names.index(name)
        ptype = int(cov.pose_types[block])
        values = matrix_to_halcon_pose(result.poses[name], ptype)[:6]
        rows.append(
            {
                "name": name,
                "values": [float(v) for v in values],
                "sigmas": [float(v) for v in sd[6 * block : 6 * block + 6]],
                "type": ptype,
            }
        )
    return rows


def plain_warnings(
    result,
    *,
    image_names: Sequence[str] | None = None,
    failures: Sequence = (),
    check_warnings: Sequence[str] = (),
) -> list[str]:
    """Every warning of a calibration in plain words, most serious first.

    Parameters
    ----------
    result : graphcal.calibration.Result
    image_names : sequence of str, optional
        Names of the problem's images (to name them in the sentences).
    failures : sequence of (index, name, reason)
        Images of the data set in which no plate was found.
    check_warnings : sequence of str
        Sentences of the input-pose check (:func:`graphcal.input_check.check_problem`).
    """

    def name(i: int) -> str:
        return f"image {i} ({image_names[i]})" if image_names is not None and i < len(image_names) else f"image {i}"

    out = []
    if not result.converged:
        out.append(
            f"The optimiser stopped after {result.iterations} iterations without converging ({result.stop_reason}): "
            "the poses may be inaccurate. Check the start values and the robot poses' convention."
        )
    out.extend(result.warnings)
    for index, fname, reason in failures:
        out.append(
            f"No plate was found in {fname} (data-set image {index}): {reason}. It was left out; the other "
            "images keep their own robot poses."
        )
    pairs = [re.match(r"Inconsistent pose pair \((\d+),(\d+)\)", w) for w in check_warnings]
    bad_pairs = [f"({m.group(1)},{m.group(2)})" for m in pairs if m]
    if len(bad_pairs) > 3:
        shown = ", ".join(bad_pairs[:12]) + (f" and {len(bad_pairs) - 12} more" if len(bad_pairs) > 12 else "")
        out.append(
            f"Input-pose check: {len(bad_pairs)} pairs of robot poses moved differently than the camera saw "
            f"(differences beyond the tolerances): {shown}. If the same image appears in many of them, its "
            "robot pose is wrong or paired with the wrong image; if most pairs do, check that the robot poses "
            "are base_H_tool, their rotation convention and their unit."
        )
        check_warnings = [w for w, m in zip(check_warnings, pairs) if not m]
    for sentence in check_warnings:
        out.append(f"Input-pose check: {sentence}")
    rms = result.rms_pixels
    if rms is not None and math.isfinite(rms) and rms > 1.0:
        out.append(
            f"The reprojection RMS is {rms:.3g} px, more than a good detection leaves (usually well below 0.5 px): "
            "check the camera parameters, the robot poses' units and rotation convention, and the image/pose pairing."
        )
    used = len(result.images)
    if used < 8:
        out.append(
            f"Only {used} images were used; 10 to 20 images with varied tool orientations give a steadier result."
        )
    return out


# ------------------------------------------------------------------------------------------------ figures
def _history_figure(result) -> Figure:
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
        (axes[0], px, _OK, "o", "RMS reprojection error [px]"),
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
    axes[0].set_title(f"Error per iteration: {result.iterations} iterations, {verdict}", fontsize=10)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.1, top=0.93, hspace=0.12)
    return fig


def _residual_figure(result, image_names) -> Figure:
    mark_rows = [(k, idx) for k, idx in enumerate(result.images) if len(result.residuals[k])]
    pose_rows = [(k, idx) for k, idx in enumerate(result.images) if idx in result.pose_residuals]
    panels = (1 if mark_rows else 0) + (1 if pose_rows else 0)
    n = max(len(result.images), 1)
    width = min(max(7.5, 0.32 * n + 2.5), 20.0)
    fig = Figure(figsize=(width, 3.4 * max(panels, 1) + 0.6))
    label = (lambda i: f"{i}: {image_names[i]}") if image_names is not None else (lambda i: str(i))
    outlier_images = {f.image for f in result.outlier_images}
    sub = 1
    if mark_rows:
        ax = fig.add_subplot(panels, 1, sub)
        sub += 1
        rms = [math.sqrt(np.mean(np.sum(result.residuals[k] ** 2, axis=1))) for k, _ in mark_rows]
        big = [float(np.sqrt(np.sum(result.residuals[k] ** 2, axis=1)).max()) for k, _ in mark_rows]
        nout = [len(result.outlier_points[k]) for k, _ in mark_rows]
        x = np.arange(len(mark_rows))
        colours = [_BAD if idx in outlier_images else _OK for _, idx in mark_rows]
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
                    color=_BAD,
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
        ax.set_title(title)
        ax.legend(fontsize=8, loc="upper left", ncol=3, framealpha=0.9)
        ax.grid(axis="y", alpha=0.3)
    if pose_rows:
        ax = fig.add_subplot(panels, 1, sub)
        res = np.array([result.pose_residuals[idx] for _, idx in pose_rows])
        rot = np.degrees(np.linalg.norm(res[:, :3], axis=1))
        trans = 1000.0 * np.linalg.norm(res[:, 3:], axis=1)
        x = np.arange(len(pose_rows))
        ax.bar(x - 0.2, rot, width=0.4, color=_OK, label="rotation [deg]")
        ax2 = ax.twinx()
        ax2.bar(x + 0.2, trans, width=0.4, color="#ff7f0e", label="translation [mm]")
        ax.set_ylabel("rotation residual [deg]", color=_OK)
        ax2.set_ylabel("translation residual [mm]", color="#ff7f0e")
        ax.set_xticks(x)
        ax.set_xticklabels(
            [label(idx) for _, idx in pose_rows],
            rotation=60 if len(x) > 6 else 0,
            ha="right" if len(x) > 6 else "center",
            fontsize=8,
        )
        ax.set_title("Residual per pose pair: measured plate pose against the calibrated chain", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    if not panels:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "no residuals", ha="center", va="center")
        ax.set_axis_off()
    fig.tight_layout()
    return fig


def _triad(ax, h: np.ndarray, length: float, linewidth: float = 1.5, alpha: float = 1.0) -> None:
    o = h[:3, 3]
    for k, axis in enumerate("xyz"):
        e = o + length * h[:3, k]
        ax.plot([o[0], e[0]], [o[1], e[1]], [o[2], e[2]], color=_COLOURS[axis], linewidth=linewidth, alpha=alpha)


def _plate_outline(target, points: np.ndarray | None) -> np.ndarray:
    """(K, 3) closed outline of the plate in its own frame.

    HALCON's plate: its printed outline (the black frame's edge). Other objects (chessboards, grids): the points'
    bounding box grown by one point spacing (a chessboard's outer squares), since their sheets' margins vary.
    """
    bbox, z = None, 0.0
    drawing = getattr(target, "drawing", None) if target is not None else None
    if drawing is not None and type(target).__name__ == "HalconCaltab":
        try:
            bbox = drawing.bbox
            z = float(getattr(drawing, "z", 0.0))
        except Exception:  # noqa: BLE001 - any drawing problem: fall back to the points
            bbox = None
    if bbox is None:
        pts = getattr(target, "points", None) if target is not None else None
        pts = np.asarray(pts if pts is not None else points if points is not None else np.zeros((0, 3)), dtype=float)
        if len(pts) >= 2:
            lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
            d = np.sqrt(np.sum((pts[:, None, :2] - pts[None, :, :2]) ** 2, axis=2)) if len(pts) <= 400 else None
            if d is not None:
                np.fill_diagonal(d, np.inf)
                pad = float(np.median(d.min(axis=1)))
            else:
                pad = 0.05 * float(max(hi - lo))
            bbox = (lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)
            z = float(np.median(pts[:, 2]))
    if bbox is None:
        bbox = (-0.05, -0.05, 0.05, 0.05)
    x0, y0, x1, y1 = bbox
    t = np.linspace(0.0, 1.0, 16)
    edges = [
        np.column_stack([x0 + (x1 - x0) * t, np.full_like(t, y0)]),
        np.column_stack([np.full_like(t, x1), y0 + (y1 - y0) * t]),
        np.column_stack([x1 - (x1 - x0) * t, np.full_like(t, y1)]),
        np.column_stack([np.full_like(t, x0), y1 - (y1 - y0) * t]),
    ]
    xy = np.vstack(edges)
    return np.column_stack([xy, np.full(len(xy), z)])


def _camera_glyph(ax, base_H_cam: np.ndarray, size: float, colour: str = "#ff7f0e", alpha: float = 1.0) -> None:
    """A small pyramid: apex at the camera centre, base toward +z (the viewing direction)."""
    corners = np.array([[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]]) * size * 0.5
    c = corners @ base_H_cam[:3, :3].T + base_H_cam[:3, 3]
    o = base_H_cam[:3, 3]
    for p in c:
        ax.plot([o[0], p[0]], [o[1], p[1]], [o[2], p[2]], color=colour, linewidth=0.8, alpha=alpha)
    loop = np.vstack([c, c[:1]])
    ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color=colour, linewidth=0.8, alpha=alpha)


def _frames_figure(result, base_H_tool: np.ndarray, target, points: np.ndarray | None) -> Figure:
    robot = np.asarray(base_H_tool, dtype=float)[sorted(list(result.images) + list(result.dropped_images))]
    outline = _plate_outline(target, points)
    if result.setup == "moving":
        cams = robot @ invert(result.poses["cam_H_tool"])
        plates = np.array([result.poses["base_H_cal"]])
    else:
        cams = np.array([invert(result.poses["cam_H_base"])])
        plates = robot @ result.poses["tool_H_cal"]
    pts = np.vstack([np.zeros((1, 3)), robot[:, :3, 3], cams[:, :3, 3], plates[:, :3, 3]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float(max(np.max(hi - lo), 0.05))
    length = 0.08 * extent
    centre = 0.5 * (lo + hi)
    half = 0.55 * extent
    fig = Figure(figsize=(12, 5.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)

    def draw(h, size, width, alpha=0.85):
        o = h[:3, 3]
        for k, axis in enumerate("xyz"):
            e = o + size * h[:3, k]
            ax.plot([o[0], e[0]], [o[1], e[1]], [o[2], e[2]], color=_COLOURS[axis], linewidth=width, alpha=alpha)
            top.plot([o[0], e[0]], [o[1], e[1]], color=_COLOURS[axis], linewidth=width, alpha=alpha)

    draw(np.eye(4), 1.6 * length, 2.5, 1.0)
    ax.text(0, 0, 0, "  base", fontsize=9, weight="bold")
    top.annotate("base", (0, 0), textcoords="offset points", xytext=(-6, -12), fontsize=9, weight="bold", ha="right")
    ax.plot(robot[:, 0, 3], robot[:, 1, 3], robot[:, 2, 3], "-", color="0.75", linewidth=0.8)
    top.plot(robot[:, 0, 3], robot[:, 1, 3], "-", color="0.75", linewidth=0.8)
    for h in robot:
        draw(h, 0.6 * length, 1.0)
    ax.scatter(robot[:, 0, 3], robot[:, 1, 3], robot[:, 2, 3], s=10, color="0.25")
    top.scatter(robot[:, 0, 3], robot[:, 1, 3], s=10, color="0.25", label="tool (flange), one per robot pose", zorder=3)
    for h in cams:
        _camera_glyph(ax, h, 0.7 * length, alpha=0.9 if len(cams) == 1 else 0.6)
        draw(h, 0.5 * length, 0.8)
    ax.scatter(cams[:, 0, 3], cams[:, 1, 3], cams[:, 2, 3], s=16, color="#ff7f0e", marker="^")
    top.scatter(
        cams[:, 0, 3],
        cams[:, 1, 3],
        s=22,
        color="#ff7f0e",
        marker="^",
        zorder=3,
        label="camera" + (", one per robot pose" if len(cams) > 1 else ""),
    )
    for h in plates:
        o = outline @ h[:3, :3].T + h[:3, 3]
        alpha = 0.9 if len(plates) == 1 else 0.5
        ax.plot(o[:, 0], o[:, 1], o[:, 2], color="#9467bd", linewidth=1.0, alpha=alpha)
        top.plot(o[:, 0], o[:, 1], color="#9467bd", linewidth=1.0, alpha=alpha)
        draw(h, 0.5 * length, 0.8)
    ax.scatter(plates[:, 0, 3], plates[:, 1, 3], plates[:, 2, 3], s=16, color="#9467bd", marker="s")
    top.scatter(
        plates[:, 0, 3],
        plates[:, 1, 3],
        s=22,
        color="#9467bd",
        marker="s",
        zorder=3,
        label="plate" + (", one per robot pose" if len(plates) > 1 else ""),
    )
    for glyphs, word, colour in ((cams, "camera", "#ff7f0e"), (plates, "plate", "#9467bd")):
        if len(glyphs) == 1:
            ax.text(*glyphs[0, :3, 3], f"  {word}", fontsize=9, color=colour)
            top.annotate(word, glyphs[0, :2, 3], textcoords="offset points", xytext=(6, 6), fontsize=9, color=colour)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-60)
    ax.set_xlabel("base x [m]", fontsize=8)
    ax.set_ylabel("base y [m]", fontsize=8)
    ax.set_zlabel("base z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("perspective view", fontsize=10)
    top.set_aspect("equal")
    top.set_xlim(centre[0] - half, centre[0] + half)
    top.set_ylim(centre[1] - half, centre[1] + half)
    top.set_xlabel("base x [m]", fontsize=8)
    top.set_ylabel("base y [m]", fontsize=8)
    top.tick_params(labelsize=7)
    top.grid(alpha=0.3)
    top.set_title("seen from above (looking down the base z axis)", fontsize=10)
    top.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, frameon=False)
    fig.suptitle(
        f"Frames in the robot base frame for all {len(robot)} robot poses: frame axes x red, y green, z blue; "
        f"{'the camera rides on the tool' if result.setup == 'moving' else 'the plate rides on the tool'}",
        fontsize=10,
    )
    fig.subplots_adjust(left=0.01, right=0.98, bottom=0.13, top=0.9, wspace=0.12)
    return fig


def _correlation_figure(result) -> Figure:
    cov = result.covariance
    corr = cov.correlations
    fig = Figure(figsize=(7.2, 5.8))
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(corr, cmap="RdBu_r", vmin=-1, vmax=1)
    labels = [n.replace("_H_", "_H_") for n in cov.parameter_names]
    ax.set_xticks(range(12))
    ax.set_yticks(range(12))
    ax.set_xticklabels(labels, rotation=90, fontsize=7)
    ax.set_yticklabels(labels, fontsize=7)
    for i in range(12):
        for j in range(12):
            if i != j and abs(corr[i, j]) >= 0.5:
                ax.text(
                    j,
                    i,
                    f"{corr[i, j]:.2f}",
                    ha="center",
                    va="center",
                    fontsize=5.5,
                    color="white" if abs(corr[i, j]) > 0.8 else "black",
                )
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="correlation")
    ax.set_title("Correlations of the pose parameters (|r| >= 0.5 printed)", fontsize=10)
    fig.subplots_adjust(left=0.19, right=0.9, bottom=0.2, top=0.94)
    return fig


# Overlay colours (BGR, for OpenCV) and sizes.
_CV = {
    "outline": (255, 229, 0),
    "predicted": (255, 229, 0),
    "measured": (0, 212, 255),
    "residual": (45, 45, 255),
    "outlier": (255, 0, 255),
    "x": (40, 39, 214),
    "y": (44, 160, 44),
    "text": (20, 20, 20),
    "bad": (40, 39, 214),
}
_OVERLAY_WIDTH = 1000  # pixels: larger images are shown reduced
_SHIFT = 4  # fractional bits of OpenCV's drawing coordinates
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


def _overlay_png(
    image, camera, obs, residual, predicted, outline_px, axes_px, title: str, scale: float, outliers, bad: bool
) -> bytes:
    """The plate drawn over one image (HALCON's disp_caltab), with marks and magnified residual vectors, as PNG.

    Drawn with OpenCV at the image's resolution (reduced to at most 1000 pixels wide): anti-aliased lines with
    sub-pixel coordinates; (0, 0) is the centre of the top-left pixel, as everywhere in graphcal.
    """
    import cv2

    w, h = int(camera.width), int(camera.height)
    f = min(1.0, _OVERLAY_WIDTH / w)
    W, H = int(round(w * f)), int(round(h * f))
    if image is not None:
        img = np.asarray(image)
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        else:
            img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_RGB2BGR)
        if img.shape[:2] != (H, W):
            img = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
        canvas = img.copy()
    else:
        canvas = np.full((H, W, 3), 238, np.uint8)
        cv2.putText(
            canvas,
            "no image file: marks and residual vectors only",
            (10, H - 12),
            _FONT,
            0.5,
            (110, 110, 110),
            1,
            cv2.LINE_AA,
        )
    one = float(1 << _SHIFT)

    def q(p):  # image pixel -> canvas fixed point
        p = np.asarray(p, dtype=float)
        return np.round(((p + 0.5) * f - 0.5) * one).astype(np.int32)

    aa = cv2.LINE_AA
    if outline_px is not None and len(outline_px) > 1:
        cv2.polylines(canvas, [q(outline_px).reshape(-1, 1, 2)], True, _CV["outline"], 2, aa, _SHIFT)
    pix = np.asarray(obs.pixels, dtype=float)
    if len(pix) > 1:  # mark glyphs scale with the marks' spacing in the shown image
        d = np.sqrt(np.sum((pix[:, None] - pix[None]) ** 2, axis=2)) if len(pix) <= 1500 else None
        if d is not None:
            np.fill_diagonal(d, np.inf)
            spacing = float(np.median(d.min(axis=1))) * f
        else:
            spacing = 20.0
        r = float(np.clip(0.16 * spacing, 3.0, 9.0))
    else:
        r = 4.0
    if predicted is not None:
        for p in q(predicted):
            cv2.circle(canvas, (int(p[0]), int(p[1])), int(r * one), _CV["predicted"], 1, aa, _SHIFT)
    arm = r * 0.9 * one
    measured = _CV["measured"] if image is not None else (0, 120, 230)  # yellow on images, orange on the grey canvas
    for p in q(pix):
        x, y = int(p[0]), int(p[1])
        cv2.line(canvas, (int(x - arm), y), (int(x + arm), y), measured, 1, aa, _SHIFT)
        cv2.line(canvas, (x, int(y - arm)), (x, int(y + arm)), measured, 1, aa, _SHIFT)
    tips = q(pix + scale * np.asarray(residual, dtype=float))
    for a, b in zip(q(pix), tips):
        cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), _CV["residual"], 2, aa, _SHIFT)
    for k in np.asarray(outliers, dtype=int):
        c = q(pix[k])
        half = int(1.8 * r * one)
        cv2.rectangle(
            canvas,
            (int(c[0]) - half, int(c[1]) - half),
            (int(c[0]) + half, int(c[1]) + half),
            _CV["outlier"],
            2,
            aa,
            _SHIFT,
        )
    if axes_px is not None:
        o = np.asarray(axes_px[0], dtype=float)
        for end, key in ((axes_px[1], "x"), (axes_px[2], "y")):
            a, b = q(o), q(end)
            cv2.arrowedLine(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), _CV[key], 2, aa, _SHIFT, 0.15)
            tip = (o + 1.2 * (np.asarray(end, dtype=float) - o) + 0.5) * f - 0.5
            cv2.putText(canvas, key, (int(tip[0]) - 5, int(tip[1]) + 5), _FONT, 0.6, _CV[key], 2, aa)
    # Title band above, legend band below.
    top = np.full((34, W, 3), 255, np.uint8)
    cv2.putText(
        top,
        _ascii(title)[: max(20, W // 8)],
        (8, 23),
        _FONT,
        0.55,
        _CV["bad"] if bad else _CV["text"],
        2 if bad else 1,
        aa,
    )
    legend = [
        ("outline", "plate outline (calibrated chain)"),
        ("predicted", "marks predicted by the chain"),
        ("measured", "measured marks"),
        ("residual", f"residual (predicted - measured) x {scale:.3g}"),
    ]
    if len(outliers):
        legend.append(("outlier", "outlier marks (> 3.7 sigma)"))
    rows = [legend[:3], legend[3:]]
    foot = np.full((26 * len(rows) + 6, W, 3), 255, np.uint8)
    for j, row in enumerate(rows):
        x = 10
        y = 20 + 26 * j
        for key, text in row:
            if key == "predicted":
                cv2.circle(foot, (x + 9, y - 5), 5, _CV[key], 1, aa)
            elif key == "measured":
                cv2.line(foot, (x + 3, y - 5), (x + 15, y - 5), _CV[key], 2, aa)
                cv2.line(foot, (x + 9, y - 11), (x + 9, y + 1), _CV[key], 2, aa)
            elif key == "outlier":
                cv2.rectangle(foot, (x + 3, y - 11), (x + 15, y + 1), _CV[key], 2, aa)
            else:
                cv2.line(foot, (x, y - 5), (x + 18, y - 5), _CV[key], 2, aa)
            cv2.putText(foot, text, (x + 24, y), _FONT, 0.45, _CV["text"], 1, aa)
            x += 24 + cv2.getTextSize(text, _FONT, 0.45, 1)[0][0] + 22
    ok, data = cv2.imencode(".png", np.vstack([top, canvas, foot]))
    if not ok:  # pragma: no cover
        raise RuntimeError("PNG encoding failed")
    return data.tobytes()


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)[:60]


# ------------------------------------------------------------------------------------------------ the page
_CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.verdict { padding: 0.8em 1.2em; border-radius: 6px; margin: 1em 0; }
.ok { background: #e9f7ef; border: 1px solid #7bc99a; } .bad { background: #fdecea; border: 1px solid #e08a80; }
.warn { background: #fff8e1; border: 1px solid #e6c35c; padding: 0.6em 1.2em; border-radius: 6px; }
.muted { color: #666; font-size: 0.9em; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
img { max-width: 100%; border: 1px solid #ddd; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(360px, 1fr)); gap: 12px; }
.grid figure { margin: 0; } figcaption { font-size: 0.85em; color: #444; }
tr.badrow td { background: #fdecea; }
"""


def _img_tag(data: bytes, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(data).decode("ascii")}">'


def _pose_rows_html(result) -> str:
    out = []
    for row in pose_table(result):
        v, s = row["values"], row["sigmas"]
        cells = "".join(
            f"<td>{_mm(v[i])} &plusmn; {1000 * s[i]:.2g}</td>" if s[i] else f"<td>{_mm(v[i])} (held)</td>"
            for i in range(3)
        )
        cells += "".join(
            f"<td>{v[i]:.4f} &plusmn; {s[i]:.2g}</td>" if s[i] else f"<td>{v[i]:.4f} (held)</td>" for i in range(3, 6)
        )
        out.append(f'<tr><td class="l"><code>{row["name"]}</code></td>{cells}<td>{row["type"]}</td></tr>')
    return "\n".join(out)


def _matrix_html(name: str, h: np.ndarray) -> str:
    rows = "\n".join("  [" + ", ".join(f"{v: .9f}" for v in r) + "]" for r in h)
    return f"<b><code>{name}</code></b> (metres)<pre>[\n{rows}\n]</pre>"


def write_report(
    out_dir: Any,
    result,
    problem,
    *,
    images: Sequence | None = None,
    image_names: Sequence[str] | None = None,
    target=None,
    title: str | None = None,
    failures: Sequence = (),
    check_warnings: Sequence[str] = (),
    truth: Mapping | None = None,
    notes: Sequence[str] = (),
    links: Mapping[str, str] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> ReportFiles:
    """Write the report of a calibration into ``out_dir``: ``report.html`` and the PNGs under ``figures/``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        An existing folder (use :func:`graphcal.io.results.results_folder` for an atomic results folder).
    result : graphcal.calibration.Result
    problem : graphcal.problem.HandEyeProblem
        The problem the result was computed from (robot poses, camera, marks).
    images : sequence, optional
        Per problem image: a numpy image, a path to an image file, or None (residual vectors over an empty frame).
    image_names : sequence of str, optional
        Per problem image, the name to show (file names).
    target : CalibrationObject, optional
        The plate (its outline is drawn); without it the outline is the marks' bounding box.
    title : str, optional
    failures : sequence of (index, name, reason)
        Data-set images without a plate (reported as warnings).
    check_warnings : sequence of str
        The input-pose check's sentences.
    truth : dict, optional
        True poses by name (synthetic data): the errors against them are shown.
    notes : sequence of str
        Extra paragraphs (HTML-escaped) shown under the title.
    links : dict of str to str, optional
        Other files of the results folder to list (label -> relative path).
    progress : callable(i, n, name), optional
        Called before each image overlay is drawn.

    Returns
    -------
    ReportFiles
    """
    out = Path(os.fspath(out_dir))
    if not out.is_dir():
        raise InputError("out_dir", f"{out} is not an existing folder")
    fig_dir = out / "figures"
    img_dir = fig_dir / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    x_name, z_name = _names(result)
    num = problem.num_images
    if image_names is not None and len(image_names) != num:
        raise InputError("image_names", f"has {len(image_names)} names for {num} images")
    if images is not None and len(images) != num:
        raise InputError("images", f"has {len(images)} entries for {num} images")
    names = list(image_names) if image_names is not None else [f"image {i}" for i in range(num)]

    pngs: dict[str, bytes] = {}
    figures: dict[str, Path] = {}
    for key, make in (
        ("history", lambda: _history_figure(result)),
        ("residuals", lambda: _residual_figure(result, names)),
        ("frames", lambda: _frames_figure(result, problem.base_H_tool, target, _first_points(problem))),
        ("correlations", lambda: _correlation_figure(result)),
    ):
        pngs[key] = _png(make())
        figures[key] = _write(fig_dir / f"{key}.png", pngs[key])

    # Per image: the plate projected through the calibrated chain, the marks and their residuals.
    residual_of = {idx: k for k, idx in enumerate(result.images)}
    overlay_list = []  # (index, path, bytes, caption, bad)
    mark_images = [i for i in range(num) if hasattr(problem.observations[i], "pixels")]
    all_norms = [
        np.sqrt(np.sum(result.residuals[residual_of[i]] ** 2, axis=1)) for i in mark_images if i in residual_of
    ]
    top = float(np.percentile(np.concatenate(all_norms), 99)) if all_norms and sum(len(n) for n in all_norms) else 1.0
    cam = problem.camera
    scale = 1.0
    if cam is not None and top > 0:
        raw = 0.03 * cam.width / top
        scale = float(
            10 ** math.floor(math.log10(raw))
            * (
                5
                if raw / 10 ** math.floor(math.log10(raw)) >= 5
                else 2
                if raw / 10 ** math.floor(math.log10(raw)) >= 2
                else 1
            )
        )
    outlier_set = {f.image for f in result.outlier_images}
    for n_done, i in enumerate(mark_images):
        if progress is not None:
            progress(n_done, len(mark_images), names[i])
        obs = problem.observations[i]
        dropped = i in result.dropped_images
        chain = result.poses[x_name] @ problem.chain_middles[i] @ result.poses[z_name]
        plate_pts = target.points if target is not None and hasattr(target, "points") else obs.points_cal
        predicted = _project(cam, chain, plate_pts)
        outline = _project(cam, chain, _plate_outline(target, obs.points_cal))
        axes_len = 0.4 * float(np.max(np.ptp(plate_pts[:, :2], axis=0))) if len(plate_pts) > 1 else 0.02
        ax_pts = _project(cam, chain, np.array([[0, 0, 0], [axes_len, 0, 0], [0, axes_len, 0]], dtype=float))
        axes_px = tuple(ax_pts) if ax_pts is not None and len(ax_pts) == 3 else None
        if i in residual_of:
            k = residual_of[i]
            residual = result.residuals[k]
            outliers = result.outlier_points[k]
            rms = math.sqrt(np.mean(np.sum(residual**2, axis=1)))
            status = ""
        else:  # a dropped image: its residuals against the final chain
            proj = _project(cam, chain, obs.points_cal, keep_all=True)
            residual = proj - obs.pixels
            outliers = np.zeros(0, dtype=int)
            rms = math.sqrt(np.nanmean(np.sum(residual**2, axis=1)))
            residual = np.nan_to_num(residual)
            status = " - DROPPED (does not fit the others)"
        bad = dropped or i in outlier_set
        if i in outlier_set and not dropped:
            status = " - does not fit the others"
        caption = f"{i}: {names[i]} - {obs.num_points} marks, RMS {rms:.3g} px{status}"
        img = load_image(images[i]) if images is not None else None
        data = _overlay_png(img, cam, obs, residual, predicted, outline, axes_px, caption, scale, outliers, bad)
        path = _write(img_dir / f"{i:03d}-{_safe(Path(str(names[i])).stem)}.png", data)
        overlay_list.append((i, path, data, caption, bad))

    # ---------------------------------------------------------------------------------------------- HTML
    warnings = [
        _with_cli_words(w)
        for w in plain_warnings(result, image_names=names, failures=failures, check_warnings=check_warnings)
    ]
    ok = result.converged and not warnings
    title = title or f"graphcal hand-eye calibration: {result.setup} camera"
    ep = result.error_pose
    if result.converged:
        summary = [f"<b>Converged</b> in {result.iterations} iterations."]
    else:
        summary = [f"<b>NOT converged</b>: {html.escape(result.stop_reason)}."]
    summary.append(
        f"Reprojection RMS <b>{result.rms_pixels:.3g} px</b>; 3D error (RMS distance of the plate points from "
        f"their marks' lines of sight) <b>{1000 * result.rms_metres:.3g} mm</b>."
    )
    if ep is not None:
        summary.append(
            f"Pose chain against the per-image plate poses: RMS {1000 * ep.rms_translation:.3g} mm / "
            f"{ep.rms_rotation_deg:.3g} deg, max {1000 * ep.max_translation:.3g} mm / {ep.max_rotation_deg:.3g} deg."
        )
    summary.append(
        f"{len(result.images)} images used of {num}"
        + (f"; {len(result.dropped_images)} dropped" if result.dropped_images else "")
        + (f"; {len(failures)} more without a plate" if failures else "")
        + "."
    )
    cov = result.covariance
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="muted">{html.escape(_SETUP_WORDS[result.setup])}. Made by graphcal '
        f"{_version()} on {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')}. Lengths in mm and angles in degrees on "
        "this page; the result file stores metres.</p>",
    ]
    for note in notes:
        parts.append(f"<p>{html.escape(note)}</p>")
    parts.append(f'<div class="verdict {"ok" if ok else "bad"}">' + "<br>".join(summary) + "</div>")
    parts.append("<h2>Warnings</h2>")
    if warnings:
        parts.append('<div class="warn"><ul>' + "".join(f"<li>{html.escape(w)}</li>" for w in warnings) + "</ul></div>")
    else:
        parts.append("<p>None: the motion determines every parameter, no image or mark stands out.</p>")

    parts.append("<h2>Result</h2>")
    scale_words = (
        "from the pixel sigma you declared" if cov.scale == "declared" else "scaled by the noise the residuals show"
    )
    parts.append(
        "<p>HALCON pose parameters (type 0: <code>p_parent = R p + t</code>, <code>R = Rx(rx) Ry(ry) Rz(rz)</code>), "
        "&plusmn; one standard deviation "
        f"({scale_words}"
        f", {cov.pixel_sigma:.3g} px).</p>"
    )
    parts.append(
        '<table><tr><th class="l">pose</th><th>tx [mm]</th><th>ty [mm]</th><th>tz [mm]</th>'
        "<th>rx [deg]</th><th>ry [deg]</th><th>rz [deg]</th><th>type</th></tr>"
    )
    parts.append(_pose_rows_html(result))
    parts.append("</table>")
    meanings = {
        "cam_H_tool": "maps tool coordinates into the camera frame (HALCON's ToolInCamPose / CamFinalPose)",
        "base_H_cal": "the plate in the robot base frame (CalObjInBasePose / BaseFinalPose)",
        "cam_H_base": "maps base coordinates into the camera frame (BaseInCamPose / CamFinalPose)",
        "tool_H_cal": "the plate in the tool frame (CalObjInToolPose / BaseFinalPose)",
    }
    parts.append("<ul>" + "".join(f"<li><code>{n}</code>: {meanings[n]}</li>" for n in (x_name, z_name)) + "</ul>")
    derived = "tool_H_cam" if result.setup == "moving" else "base_H_cam"
    hd = invert(result.poses[x_name])
    pd = matrix_to_halcon_pose(hd, 0)
    parts.append(
        f"<p>The camera's own pose, <code>{derived}</code> = inverse of <code>{x_name}</code>: t = "
        f"[{', '.join(_mm(v) for v in pd[:3])}] mm, r = [{', '.join(f'{v:.4f}' for v in pd[3:6])}] deg "
        f"(type 0).</p>"
    )
    if truth:
        from graphcal.pose import rotation_angle

        rows = []
        for name in (x_name, z_name):
            if name in truth:
                t = np.asarray(truth[name], dtype=float)
                dr = math.degrees(rotation_angle(result.poses[name][:3, :3], t[:3, :3]))
                dt = 1000.0 * float(np.linalg.norm(result.poses[name][:3, 3] - t[:3, 3]))
                rows.append(f'<tr><td class="l"><code>{name}</code></td><td>{dt:.4f}</td><td>{dr:.5f}</td></tr>')
        parts.append(
            '<p>Against the known truth (synthetic data):</p><table><tr><th class="l">pose</th>'
            "<th>translation error [mm]</th><th>rotation error [deg]</th></tr>" + "".join(rows) + "</table>"
        )
    parts.append("<details><summary>Matrices and HALCON tuples</summary>")
    for name in (x_name, z_name):
        parts.append(_matrix_html(name, result.poses[name]))
        parts.append(
            f"<p>HALCON pose: <code>[{', '.join(f'{v:.10g}' for v in matrix_to_halcon_pose(result.poses[name], 0))}]"
            "</code></p>"
        )
    parts.append(_matrix_html(derived, hd))
    parts.append("</details>")

    parts.append("<h2>Uncertainty</h2>")
    corr_rows = "".join(
        f'<tr><td class="l"><code>{a}</code></td><td class="l"><code>{b}</code></td><td>{v:+.3f}</td></tr>'
        for a, b, v in cov.strongest_correlations(5)
    )
    if cov.scale == "declared":
        noise = (
            f"The standard deviations assume the pixel sigma you declared, {cov.pixel_sigma:.3g} px; the variance "
            f"factor s0&sup2; = {cov.variance_factor:.3g} says how the residuals compare with it (1: as declared, "
            "much more than 1: the marks are noisier than declared, or the model does not fit)."
        )
    else:
        noise = (
            f"The standard deviations assume the mark noise the residuals show: {cov.pixel_sigma:.3g} px per "
            f"coordinate (variance factor s0&sup2; = {cov.variance_factor:.3g} relative to 1 px)."
        )
    parts.append(
        f"<p>{noise} Strongest correlations (|r| near 1: the data can hardly tell the two parameters apart; tilting "
        "the tool about more varied axes helps):</p>"
    )
    parts.append(
        '<table><tr><th class="l">parameter</th><th class="l">parameter</th><th>r</th></tr>' + corr_rows + "</table>"
    )
    parts.append(_img_tag(pngs["correlations"], "correlation matrix"))

    parts.append("<h2>Error per iteration</h2>")
    parts.append(_img_tag(pngs["history"], "error history"))
    parts.append("<h2>Residuals per image</h2>")
    parts.append(_img_tag(pngs["residuals"], "residuals per image"))
    parts.append(_image_table_html(result, names, problem))
    parts.append("<h2>Frames</h2>")
    parts.append(_img_tag(pngs["frames"], "3D view of the frames"))
    if overlay_list:
        parts.append("<h2>Images</h2>")
        parts.append(
            f"<p>Each image with the plate projected through the calibrated chain (cyan: outline and predicted marks, "
            "red/green arrows: the plate's x and y axes), the measured marks (yellow +) and the residual vectors "
            "(red, "
            f"magnified {scale:.3g} times). Click an image for its full size PNG.</p>"
        )
        parts.append('<div class="grid">')
        for _, path, data, caption, bad in overlay_list:
            style = ' style="color:#b00"' if bad else ""
            rel = path.relative_to(out).as_posix()
            parts.append(
                f'<figure><a href="{rel}">{_img_tag(data, caption)}</a>'
                f"<figcaption{style}>{html.escape(caption)}</figcaption></figure>"
            )
        parts.append("</div>")
    if links:
        parts.append(
            "<h2>Files</h2><ul>"
            + "".join(
                f'<li><a href="{html.escape(p)}">{html.escape(p)}</a>: {html.escape(label)}</li>'
                for label, p in links.items()
            )
            + "</ul>"
        )
    parts.append("</body></html>")
    page = _write(out / "report.html", "\n".join(parts).encode("utf-8"))
    return ReportFiles(page, figures, tuple(p for _, p, _, _, _ in overlay_list))


def _with_cli_words(text: str) -> str:
    """Name the command-line option beside the Python keyword a warning suggests."""
    for api, cli in (("robust='huber'", "--robust huber"), ("drop_outlier_images=True", "--drop-outlier-images")):
        text = text.replace(api, f"{api} (graphcal calibrate {cli})")
    return text


def _version() -> str:
    from graphcal import __version__

    return __version__


def _first_points(problem) -> np.ndarray | None:
    for obs in problem.observations:
        if hasattr(obs, "points_cal"):
            return np.asarray(obs.points_cal)
    return None


def _project(camera, cam_H_obj: np.ndarray, points: np.ndarray, keep_all: bool = False) -> np.ndarray | None:
    if camera is None:
        return None
    pts = np.asarray(points, dtype=float) @ cam_H_obj[:3, :3].T + cam_H_obj[:3, 3]
    try:
        ok = camera.valid_mask(pts)
    except Exception:  # noqa: BLE001
        ok = pts[:, 2] > 0
    uv = np.full((len(pts), 2), np.nan)
    if ok.any():
        uv[ok] = camera.project(pts[ok], check=False)
    return uv if keep_all else uv[np.all(np.isfinite(uv), axis=1)]


def _image_table_html(result, names, problem) -> str:
    rows = []
    ep = result.error_pose
    outlier_set = {f.image for f in result.outlier_images}
    for k, idx in enumerate(result.images):
        r = result.residuals[k]
        if len(r):
            norm = np.sqrt(np.sum(r**2, axis=1))
            d = result.sight_distances[k]
            cells = (
                f"<td>{len(r)}</td><td>{math.sqrt(np.mean(norm**2)):.3g}</td><td>{norm.max():.3g}</td>"
                f"<td>{1000 * math.sqrt(np.mean(d**2)):.3g}</td><td>{len(result.outlier_points[k])}</td>"
            )
        else:
            cells = "<td>pose</td><td>-</td><td>-</td><td>-</td><td>-</td>"
        if ep is not None and k < len(ep.translation):
            cells += f"<td>{1000 * ep.translation[k]:.3g}</td><td>{ep.rotation_deg[k]:.3g}</td>"
        else:
            cells += "<td>-</td><td>-</td>"
        cls = ' class="badrow"' if idx in outlier_set else ""
        rows.append(f'<tr{cls}><td>{idx}</td><td class="l">{html.escape(names[idx])}</td>{cells}</tr>')
    for idx in result.dropped_images:
        rows.append(
            f'<tr class="badrow"><td>{idx}</td><td class="l">{html.escape(names[idx])}</td>'
            '<td colspan="7" class="l">dropped: does not fit the others</td></tr>'
        )
    head = (
        '<table><tr><th>#</th><th class="l">image</th><th>marks</th><th>RMS [px]</th><th>max [px]</th>'
        "<th>3D RMS [mm]</th><th>outliers</th><th>chain vs PnP [mm]</th><th>chain vs PnP [deg]</th></tr>"
    )
    return "<details><summary>Per-image table</summary>" + head + "".join(rows) + "</table></details>"
