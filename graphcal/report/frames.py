"""The report's 3D view of the frames: base, tool, camera and plate for every robot pose, in perspective and from
above."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from graphcal.pose import invert
from graphcal.report.geometry import plate_outline

__all__ = ["frames_figure"]

_COLOURS = {"x": "#d62728", "y": "#2ca02c", "z": "#1f77b4"}


def _camera_glyph(ax, base_H_cam: np.ndarray, size: float, colour: str = "#ff7f0e", alpha: float = 1.0) -> None:
    """A small pyramid: apex at the camera centre, base toward +z (the viewing direction)."""
    corners = np.array([[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]]) * size * 0.5
    c = corners @ base_H_cam[:3, :3].T + base_H_cam[:3, 3]
    o = base_H_cam[:3, 3]
    for p in c:
        ax.plot([o[0], p[0]], [o[1], p[1]], [o[2], p[2]], color=colour, linewidth=0.8, alpha=alpha)
    loop = np.vstack([c, c[:1]])
    ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color=colour, linewidth=0.8, alpha=alpha)


def frames_figure(result, base_H_tool: np.ndarray, target, points: np.ndarray | None) -> Figure:
    """The base, tool, camera and plate frames in the robot base frame, for every image used or dropped.

    Parameters
    ----------
    result : graphcal.Result
    base_H_tool : (M, 4, 4) float
        The problem's robot poses, metres.
    target : CalibrationObject or None
        The plate (its outline is drawn); without it the outline of ``points``.
    points : (N, 3) float or None
        Plate points in the plate frame, metres.

    Returns
    -------
    matplotlib.figure.Figure
        A perspective view and the view from above (down the base z axis); axes in metres.
    """
    robot = np.asarray(base_H_tool, dtype=float)[sorted(list(result.images) + list(result.dropped_images))]
    outline = plate_outline(target, points)
    x_name, z_name = result.unknown_names
    if result.setup == "moving":
        cams = robot @ invert(result.poses[x_name])
        plates = np.array([result.poses[z_name]])
    else:
        cams = np.array([invert(result.poses[x_name])])
        plates = robot @ result.poses[z_name]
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
