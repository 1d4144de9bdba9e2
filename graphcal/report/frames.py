"""The report's 3D view of the frames: base, tool, camera and plate for every robot pose, in perspective and from
above.

Drawn as SVG by :mod:`graphcal.report.svg`; the 3D view is projected here (:func:`project`): a camera at elevation
22 deg and azimuth -60 deg (matplotlib's angles: the eye above the base x-y plane, in front of the base x axis and
to its right), looking at the centre of a cube that holds every frame, in a mild perspective (the eye
:data:`EYE_DISTANCE` half-edges of the cube from its centre).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from graphcal.pose import invert
from graphcal.report.geometry import plate_outline
from graphcal.report.svg import Figure, segments_path, stroke
from graphcal.report.ticks import nice_ticks, tick_labels

__all__ = ["frames_figure", "project", "ELEVATION", "AZIMUTH", "EYE_DISTANCE"]

_COLOURS = {"x": "#d62728", "y": "#2ca02c", "z": "#1f77b4"}
_CAMERA, _PLATE, _PATH, _TOOL = "#ff7f0e", "#9467bd", "#bfbfbf", "#404040"
#: More robot poses than this (a stream) have their frames drawn at this many evenly spaced ones.
MAX_FRAMES = 100
ELEVATION, AZIMUTH = math.radians(22.0), math.radians(-60.0)
#: The eye's distance from the cube's centre, in half-edges of the cube (8: a mild perspective).
EYE_DISTANCE = 8.0


def _view_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(toward the eye, screen right, screen up): unit vectors in the base frame."""
    ce, se, ca, sa = math.cos(ELEVATION), math.sin(ELEVATION), math.cos(AZIMUTH), math.sin(AZIMUTH)
    eye = np.array([ce * ca, ce * sa, se])
    right = np.array([-sa, ca, 0.0])
    up = np.array([-se * ca, -se * sa, ce])
    return eye, right, up


def project(points: np.ndarray, centre: np.ndarray, half: float) -> np.ndarray:
    """Base-frame points (N, 3) [m] on the view plane (N, 2): right and up, in half-edges of the view cube (its
    corners land within about +-1.9).

    The cube of half-edge ``half`` [m] around ``centre`` (3,) [m] is scaled to +-1, turned so the eye lies along
    (cos 22 cos -60, cos 22 sin -60, sin 22) and projected from :data:`EYE_DISTANCE` onto the plane through the
    centre: a point at depth d toward the eye is scaled by D / (D - d).
    """
    eye, right, up = _view_axes()
    q = (np.asarray(points, dtype=float) - centre) / half
    s = EYE_DISTANCE / (EYE_DISTANCE - q @ eye)
    return np.stack([s * (q @ right), s * (q @ up)], axis=-1)


class _Segments:
    """Line segments in 3D, grouped by style (colour, width [pt], opacity): one SVG path per group and view."""

    def __init__(self) -> None:
        self.groups: dict[tuple, list[np.ndarray]] = {}
        self.on_top: dict[tuple, bool] = {}  # drawn in the view from above too

    def add(self, starts, ends, colour: str, width: float, alpha: float, on_top: bool = True) -> None:
        key = (colour, width, alpha, on_top)
        self.groups.setdefault(key, []).append(np.stack([np.atleast_2d(starts), np.atleast_2d(ends)], axis=1))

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

    def draw(self, fig: Figure, to_px, top=None) -> None:
        """Onto ``fig`` through ``to_px`` ((N, 3) -> (N, 2) pixels); with ``top`` (axes) the on-top groups there."""
        for (colour, width, alpha, on_top), parts in self.groups.items():
            segs = np.concatenate(parts)
            if top is not None:
                if on_top:
                    top.segments(segs[:, :, :2], colour, width, alpha)
                continue
            a, b = to_px(segs[:, 0]), to_px(segs[:, 1])
            fig.path(segments_path(a, b), stroke(colour, width * 100 / 72, alpha))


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
    graphcal.report.svg.Figure
        1200 x 580 px: the view of :func:`project` (left, a cube with its three axes in metres) and the view from
        above (down the base z axis, right). Beyond :data:`MAX_FRAMES` robot poses the frames are drawn at that
        many evenly spaced ones, with the tool's path through all.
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

    fig = Figure(1200, 580)
    to_px = _view_box(fig, centre, half, box=(12, 50, 560, 500))
    _cube(fig, to_px, centre, half)
    p = to_px(path)
    fig.polyline(p[:, 0], p[:, 1], _PATH, width=0.8 * 100 / 72)
    lines.draw(fig, to_px)
    for pose_points, shape, colour, size in ((robot, "o", _TOOL, 3.2), (cams, "^", _CAMERA, 4.0),
                                             (plates, "s", _PLATE, 4.0)):  # fmt: skip
        q = to_px(pose_points[:, :3, 3])
        fig.markers(q[:, 0], q[:, 1], shape, colour, size)
    base = to_px(np.zeros((1, 3)))[0]
    fig.text(base[0] + 6, base[1], "base", size=9, weight="bold")
    for glyphs, word, colour in ((cams, "camera", _CAMERA), (plates, "plate", _PLATE)):
        if len(glyphs) == 1:
            q = to_px(glyphs[:, :3, 3])[0]
            fig.text(q[0] + 6, q[1], word, size=9, colour=colour)
    fig.text(286, 50, "perspective view", size=10, anchor="middle")

    side = 447.0
    top = fig.axes(627 + (549 - side) / 2, 58, side, side)
    top.set_xlim(centre[0] - half, centre[0] + half)
    top.set_ylim(centre[1] - half, centre[1] + half)
    top.line(path[:, 0], path[:, 1], _PATH, width=0.8)
    lines.draw(fig, to_px, top=top)
    top.annotate(0, 0, "base", dx=-6, dy=-12, anchor="end", size=9, weight="bold")
    top.scatter(robot[:, 0, 3], robot[:, 1, 3], "o", _TOOL, 3.2, label="tool (flange), one per robot pose")
    top.scatter(cams[:, 0, 3], cams[:, 1, 3], "^", _CAMERA, 4.7,
                label="camera" + (", one per robot pose" if len(cams) > 1 else ""))  # fmt: skip
    top.scatter(plates[:, 0, 3], plates[:, 1, 3], "s", _PLATE, 4.7,
                label="plate" + (", one per robot pose" if len(plates) > 1 else ""))  # fmt: skip
    for glyphs, word, colour in ((cams, "camera", _CAMERA), (plates, "plate", _PLATE)):
        if len(glyphs) == 1:
            top.annotate(glyphs[0, 0, 3], glyphs[0, 1, 3], word, dx=6, dy=6, size=9, colour=colour)
    top.xlabel, top.ylabel = "base x [m]", "base y [m]"
    top.label_size, top.tick_size = 8, 7
    top.grid_axis = "both"
    top.title = "seen from above (looking down the base z axis)"
    top.legend(loc="below", ncol=3, size=8, frame=False)
    which = f"all {len(path)}" if len(shown) == len(path) else f"{len(shown)} evenly spaced of {len(path)}"
    fig.text(
        600,
        22,
        f"Frames in the robot base frame for {which} robot poses: frame axes x red, y green, z blue; "
        f"{'the camera rides on the tool' if result.setup == 'moving' else 'the plate rides on the tool'}",
        size=10,
        anchor="middle",
    )
    return fig


def _view_box(fig: Figure, centre: np.ndarray, half: float, box) -> Callable[[np.ndarray], np.ndarray]:
    """The map from base-frame points (N, 3) to figure pixels (N, 2) that fits the view cube, with room for its
    tick and axis labels, into ``box`` (left, top, width, height) [px]."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    c = project(centre + half * corners, centre, half)
    lo, hi = c.min(axis=0), c.max(axis=0)
    left, top, w, h = box
    margin = 48.0  # px for the tick and axis labels outside the cube
    k = min((w - 2 * margin) / (hi[0] - lo[0]), (h - 2 * margin) / (hi[1] - lo[1]))
    mid_x, mid_y = left + w / 2, top + h / 2
    cx, cy = 0.5 * (lo + hi)

    def to_px(points: np.ndarray) -> np.ndarray:
        v = project(np.atleast_2d(points), centre, half)
        return np.stack([mid_x + k * (v[:, 0] - cx), mid_y - k * (v[:, 1] - cy)], axis=-1)

    return to_px


def _cube(fig: Figure, to_px, centre: np.ndarray, half: float) -> None:
    """The view cube's three far panes (grey, with grid lines at the ticks) and three axes along its near edges,
    ticked and labelled in metres, as matplotlib's 3D axes."""
    eye, right, _ = _view_axes()
    far = -np.sign(eye)  # each axis' far side, in half-edges: the panes lie there
    ticks = [nice_ticks(centre[i] - half, centre[i] + half, 6) for i in range(3)]
    grid, panes = [], []
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        corner = np.empty((4, 3))
        for n, (sj, sk) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
            corner[n, i], corner[n, j], corner[n, k] = far[i], sj, sk
        q = to_px(centre + half * corner)
        panes.append("M" + "L".join(f"{a:.1f} {b:.1f}" for a, b in q) + "z")
        for axis, other in ((j, k), (k, j)):
            for t in ticks[axis]:
                a, b = np.empty(3), np.empty(3)
                a[i] = b[i] = far[i]
                a[axis] = b[axis] = (t - centre[axis]) / half
                a[other], b[other] = -1, 1
                pa, pb = to_px(centre + half * np.array([a, b]))
                grid.append(f"M{pa[0]:.1f} {pa[1]:.1f}L{pb[0]:.1f} {pb[1]:.1f}")
    fig.path("".join(panes), 'fill="#f2f2f2" stroke="#d0d0d0" stroke-width="0.8"')
    fig.path("".join(grid), stroke("#ffffff", 1.0))
    # The axes: x and y along the floor's near edges, z up the edge furthest right on the screen.
    near = np.sign(eye)
    rightmost = np.sign(right)
    edges = (
        (0, np.array([0.0, near[1], -1.0]), np.array([0.0, near[1], 0.0])),
        (1, np.array([near[0], 0.0, -1.0]), np.array([near[0], 0.0, 0.0])),
        (2, np.array([rightmost[0], rightmost[1], 0.0]), np.array([rightmost[0], rightmost[1], 0.0]) / math.sqrt(2)),
    )
    for axis, at, outward in edges:
        a, b = at.copy(), at.copy()
        a[axis], b[axis] = -1, 1
        pa, pb = to_px(centre + half * np.array([a, b]))
        d = f"M{pa[0]:.1f} {pa[1]:.1f}L{pb[0]:.1f} {pb[1]:.1f}"
        labels = tick_labels(ticks[axis])
        for t, lab in zip(ticks[axis], labels):
            p = at.copy()
            p[axis] = (t - centre[axis]) / half
            q0, q1, q2 = to_px(centre + half * np.array([p, p + 0.05 * outward, p + 0.2 * outward]))
            d += f"M{q0[0]:.1f} {q0[1]:.1f}L{q1[0]:.1f} {q1[1]:.1f}"
            fig.text(q2[0], q2[1], lab, size=7, anchor=_anchor(q2[0] - q0[0]), valign="middle")
        fig.path(d, stroke("#000", 0.8))
        p = at.copy()
        p[axis] = 0.0
        q0, q1 = to_px(centre + half * np.array([p, p + 0.5 * outward]))
        fig.text(q1[0], q1[1], f"base {'xyz'[axis]} [m]", size=8, anchor=_anchor(q1[0] - q0[0]), valign="middle")


def _anchor(dx: float) -> str:
    """Text to the left of, centred on or to the right of its point, by the screen direction [px] it lies in."""
    return "end" if dx < -8 else "start" if dx > 8 else "middle"
