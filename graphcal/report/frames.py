"""The report's 3D view of the frames: base, tool, camera and plate for every robot pose, in perspective and from
above."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from graphcal.pose import invert
from graphcal.report.geometry import plate_outline

__all__ = ["frames_figure"]

_COLOURS = {"x": "#d62728", "y": "#2ca02c", "z": "#1f77b4"}
_CAMERA, _PLATE = "#ff7f0e", "#9467bd"
#: More robot poses than this (a stream) have their frames drawn at this many evenly spaced ones.
MAX_FRAMES = 100


class _Segments:
    """Line segments in 3D with their colour (RGBA) and width: drawn as one collection per view, not one artist
    per line (a figure of 1000 robot poses stays a handful of artists)."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.colours: list[tuple] = []
        self.widths: list[float] = []
        self.on_top: list[bool] = []  # drawn in the view from above too

    def add(
        self, starts: np.ndarray, ends: np.ndarray, colour: str, width: float, alpha: float, on_top: bool = True
    ) -> None:
        from matplotlib.colors import to_rgba

        starts, ends = np.atleast_2d(starts), np.atleast_2d(ends)
        self.points.append(np.stack([starts, ends], axis=1))
        self.colours += [to_rgba(colour, alpha)] * len(starts)
        self.widths += [width] * len(starts)
        self.on_top += [on_top] * len(starts)

    def frame(self, h: np.ndarray, size: float, width: float, alpha: float = 0.85) -> None:
        """The axes of a frame (4, 4): x red, y green, z blue."""
        o = h[:3, 3]
        for k, axis in enumerate("xyz"):
            self.add(o, o + size * h[:3, k], _COLOURS[axis], width, alpha)

    def camera(self, base_H_cam: np.ndarray, size: float, alpha: float) -> None:
        """A small pyramid: apex at the camera centre, base toward +z (the viewing direction); perspective only."""
        corners = np.array([[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]]) * size * 0.5
        c = corners @ base_H_cam[:3, :3].T + base_H_cam[:3, 3]
        self.add(np.repeat(base_H_cam[None, :3, 3], 4, axis=0), c, _CAMERA, 0.8, alpha, on_top=False)
        self.add(c, np.roll(c, -1, axis=0), _CAMERA, 0.8, alpha, on_top=False)

    def loop(self, points: np.ndarray, colour: str, width: float, alpha: float) -> None:
        """A closed polyline (K, 3) as K - 1 segments (its last point repeats its first)."""
        self.add(points[:-1], points[1:], colour, width, alpha)

    def draw(self, ax3d, top) -> None:
        from matplotlib.collections import LineCollection
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        segs = np.concatenate(self.points)
        ax3d.add_collection3d(Line3DCollection(segs, colors=self.colours, linewidths=self.widths))
        keep = np.asarray(self.on_top)
        colours, widths = np.asarray(self.colours)[keep], np.asarray(self.widths)[keep]
        top.add_collection(LineCollection(segs[keep][:, :, :2], colors=colours, linewidths=widths))


def _shown(n: int) -> np.ndarray:
    """The poses whose frames are drawn: all up to :data:`MAX_FRAMES`, else that many evenly spaced."""
    if n <= MAX_FRAMES:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, MAX_FRAMES).round().astype(int))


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
        A perspective view and the view from above (down the base z axis); axes in metres. Every frame axis,
        camera glyph and plate outline is a segment of one line collection per view. Beyond :data:`MAX_FRAMES`
        robot poses the frames are drawn at that many evenly spaced ones, with the tool's path through all.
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
    path = robot[:, :3, 3]  # the tool's path through every pose
    shown = _shown(len(robot))  # many poses (a stream): frames at evenly spaced ones, else a solid smear
    robot = robot[shown]
    cams = cams[shown] if len(cams) > 1 else cams
    plates = plates[shown] if len(plates) > 1 else plates
    fig = Figure(figsize=(12, 5.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)

    lines = _Segments()
    lines.frame(np.eye(4), 1.6 * length, 2.5, 1.0)
    for h in robot:
        lines.frame(h, 0.6 * length, 1.0)
    for h in cams:
        lines.camera(h, 0.7 * length, alpha=0.9 if len(cams) == 1 else 0.6)
        lines.frame(h, 0.5 * length, 0.8)
    for h in plates:
        lines.loop(outline @ h[:3, :3].T + h[:3, 3], _PLATE, 1.0, 0.9 if len(plates) == 1 else 0.5)
        lines.frame(h, 0.5 * length, 0.8)
    ax.plot(path[:, 0], path[:, 1], path[:, 2], "-", color="0.75", linewidth=0.8)
    top.plot(path[:, 0], path[:, 1], "-", color="0.75", linewidth=0.8)
    lines.draw(ax, top)
    ax.text(0, 0, 0, "  base", fontsize=9, weight="bold")
    top.annotate("base", (0, 0), textcoords="offset points", xytext=(-6, -12), fontsize=9, weight="bold", ha="right")
    ax.scatter(robot[:, 0, 3], robot[:, 1, 3], robot[:, 2, 3], s=10, color="0.25")
    top.scatter(robot[:, 0, 3], robot[:, 1, 3], s=10, color="0.25", label="tool (flange), one per robot pose", zorder=3)
    ax.scatter(cams[:, 0, 3], cams[:, 1, 3], cams[:, 2, 3], s=16, color=_CAMERA, marker="^")
    top.scatter(
        cams[:, 0, 3],
        cams[:, 1, 3],
        s=22,
        color=_CAMERA,
        marker="^",
        zorder=3,
        label="camera" + (", one per robot pose" if len(cams) > 1 else ""),
    )
    ax.scatter(plates[:, 0, 3], plates[:, 1, 3], plates[:, 2, 3], s=16, color=_PLATE, marker="s")
    top.scatter(
        plates[:, 0, 3],
        plates[:, 1, 3],
        s=22,
        color=_PLATE,
        marker="s",
        zorder=3,
        label="plate" + (", one per robot pose" if len(plates) > 1 else ""),
    )
    for glyphs, word, colour in ((cams, "camera", _CAMERA), (plates, "plate", _PLATE)):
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
    ax.set_title("perspective view", fontsize=10, y=1.0)
    top.set_aspect("equal")
    top.set_xlim(centre[0] - half, centre[0] + half)
    top.set_ylim(centre[1] - half, centre[1] + half)
    top.set_xlabel("base x [m]", fontsize=8)
    top.set_ylabel("base y [m]", fontsize=8)
    top.tick_params(labelsize=7)
    top.grid(alpha=0.3)
    top.set_title("seen from above (looking down the base z axis)", fontsize=10, y=1.0)
    top.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, frameon=False)
    which = f"all {len(path)}" if len(shown) == len(path) else f"{len(shown)} evenly spaced of {len(path)}"
    fig.suptitle(
        f"Frames in the robot base frame for {which} robot poses: frame axes x red, y green, z blue; "
        f"{'the camera rides on the tool' if result.setup == 'moving' else 'the plate rides on the tool'}",
        fontsize=10,
    )
    fig.subplots_adjust(left=0.01, right=0.98, bottom=0.13, top=0.9, wspace=0.12)
    return fig
