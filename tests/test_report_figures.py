"""The report's figures, drawn as SVG by graphcal.report.svg: what they show, read back from the SVG itself.

Ticks are checked against matplotlib's own locator and formatter where matplotlib is installed (the figures no
longer use it), bar heights against the RMS computed here from the residuals, the 3D view's points against a
projection written out in this file, the stream figure's lines against the gaps cut into a stream.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import pytest

from graphcal import calibrate
from graphcal.report.figures import history_figure, residual_figure
from graphcal.report.frames import frames_figure
from graphcal.report.geometry import first_points
from graphcal.report.svg import break_at_gaps
from graphcal.report.ticks import nice_ticks, tick_format, tick_labels
from graphcal.synthetic import make_scene

_NUM = r"-?\d+(?:\.\d+)?"


def _parsed(svg: str) -> ET.Element:
    """The SVG parsed as XML (it must be well-formed to be inline in the page)."""
    return ET.fromstring(svg)


def _paths(svg: str, cls: str | None = None, fill: str | None = None) -> list[str]:
    root = _parsed(svg)
    out = []
    for el in root.iter("{http://www.w3.org/2000/svg}path"):
        if cls is not None and el.get("class") != cls:
            continue
        if fill is not None and el.get("fill") != fill:
            continue
        out.append(el.get("d"))
    return out


def _texts(svg: str) -> list[str]:
    return ["".join(el.itertext()) for el in _parsed(svg).iter("{http://www.w3.org/2000/svg}text")]


@pytest.mark.parametrize(
    "lo, hi, n",
    [(-0.1, 2.4, 9), (1.56, 2.31, 7), (-0.63, 0.63, 6), (-500, 500, 9), (24.3, 25.4, 9), (0.0012, 0.0047, 5),
     (-3, 117, 4), (1487.2, 1488.9, 9), (0.0, 1e-3, 9)],
)  # fmt: skip
def test_ticks_are_matplotlibs(lo, hi, n):
    """The same tick values as matplotlib's MaxNLocator (default steps) and the same labels as its
    ScalarFormatter without offset or scientific notation."""
    ticker = pytest.importorskip("matplotlib.ticker")
    want = ticker.MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    want = want[(want >= lo - 1e-12 * abs(hi - lo)) & (want <= hi + 1e-12 * abs(hi - lo))]
    got = nice_ticks(lo, hi, n)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * (hi - lo))
    formatter = ticker.ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    assert tick_labels(got) == formatter.format_ticks(want)


@pytest.mark.parametrize(
    "lo, hi",
    [(1.7e9, 1.7e9 + 10), (12345.0, 12346.0), (100000.1, 100000.9), (-1.7e9 - 10, -1.7e9), (720001.0, 720003.0),
     (1487.2, 1488.9), (0.5, 0.5004), (-3, 117)],
)  # fmt: skip
def test_offsets_are_matplotlibs(lo, hi):
    """Ticks sharing four or more leading digits: the same labels and offset text as matplotlib's ScalarFormatter
    with its default offset (and no offset where it has none)."""
    ticker = pytest.importorskip("matplotlib.ticker")
    ticks = nice_ticks(lo, hi, 9)
    formatter = ticker.ScalarFormatter()
    formatter.set_scientific(False)
    formatter.axis = SimpleNamespace(get_view_interval=lambda: (lo, hi))  # all _compute_offset asks of an axis
    want = formatter.format_ticks(ticks)
    assert tick_format(ticks) == (want, formatter.get_offset())


def test_tiny_and_huge_ticks_are_labelled_in_exponent_form():
    assert tick_labels(nice_ticks(0.0, 2.2e-7, 4)) == ["0", "1e\u221207", "2e\u221207"]  # step 1e-7 >= 2.2e-7 / 4
    assert tick_labels([-2e6, 0.0, 2e6]) == ["\u22122e+06", "0", "2e+06"]


def test_a_line_breaks_at_gaps_only():
    t = np.r_[np.arange(0, 1, 0.02), np.arange(1.5, 2, 0.02), np.arange(2.05, 3, 0.02)]  # a 0.5 s gap, a 0.05 s one
    x, y = break_at_gaps(t, np.sin(t))
    breaks = np.flatnonzero(np.isnan(x))
    assert len(breaks) == 1 and x[breaks[0] - 1] < 1.0 < 1.5 <= x[breaks[0] + 1]  # 25 intervals: broken
    assert np.array_equal(x[np.isfinite(x)], t) and np.isnan(y[breaks[0]])  # 2.5 intervals: kept


def _scene_result(setup="moving", num=8, seed=3, **kw):
    scene = make_scene(setup, num_images=num, seed=seed, **kw)
    return scene, calibrate(scene.problem)


def test_residual_figure_has_one_bar_per_image_its_height_the_rms(tmp_path):
    scene, result = _scene_result()
    svg = residual_figure(result, [f"im{i}" for i in range(scene.problem.num_images)]).svg("residuals")
    bars = [m for d in _paths(svg, cls="bar") for m in re.findall(rf"M({_NUM}) ({_NUM})H({_NUM})V({_NUM})", d)]
    rows = [k for k, _ in enumerate(result.images) if len(result.residuals[k])]
    assert len(bars) == len(rows) == 8
    heights = np.array([float(y0) - float(y1) for _, y0, _, y1 in bars])
    lefts = np.array([float(x0) for x0, _, _, _ in bars])
    rms = np.array([math.sqrt(np.mean(np.sum(result.residuals[k] ** 2, axis=1))) for k in rows])
    order = np.argsort(lefts)  # bars left to right in image order
    scale = heights[order] / rms
    # Pixel coordinates are rounded to 0.1 px at both ends of each bar: 0.1 px of height at most.
    assert np.all(np.abs(heights[order] - np.median(scale) * rms) <= 0.1 + 1e-9)
    assert np.median(scale) > 20  # pixels per px of residual: the bars are visible
    labels = _texts(svg)
    assert all(f"{i}: im{i}" in labels for i in result.images)  # each bar labelled with its image
    assert f"overall RMS {result.rms_pixels:.3g} px" in labels


def _history(pixels, metres):
    return SimpleNamespace(history_pixels=pixels, history_metres=metres, iterations=len(pixels) - 1, converged=True)


def test_history_figure_uses_a_log_axis_when_the_error_spans_more_than_20x():
    pixels = [80.0, 9.0, 0.9, 0.51, 0.5]
    svg = history_figure(_history(pixels, [2e-3, 1.8e-3, 1.7e-3, 1.7e-3, 1.7e-3])).svg("history")
    labels = _texts(svg)
    assert {"100", "101", "102"} <= set(labels)  # decades 10^0, 10^1, 10^2 on the pixel axis (log): 0.5 to 80 px
    assert {"1.70", "1.80", "1.90", "2.00"} <= set(labels)  # mm: 1.7 to 2, linear
    # The pixel markers' heights are linear in log10 of the values (0.1 px rounding).
    circles = re.findall(rf"M({_NUM}) ({_NUM})a", _paths(svg, cls="marker")[0])
    y = np.array([float(b) for _, b in circles])
    fit = np.polyfit(np.log10(pixels), y, 1)
    assert len(y) == 5 and fit[0] < 0 and np.max(np.abs(np.polyval(fit, np.log10(pixels)) - y)) < 0.15


def test_history_figure_keeps_a_linear_axis_for_a_small_range():
    svg = history_figure(_history([2.27, 1.61, 1.6, 1.6], [3.1e-3, 2.2e-3, 2.2e-3, 2.2e-3])).svg("history")
    labels = _texts(svg)
    assert {"1.6", "1.8", "2.0", "2.2"} <= set(labels) and not any(t.startswith("10") for t in labels)
    assert "final 1.6" in labels and "Error per iteration: 3 iterations, converged" in labels


def _eye_projection(points, centre, half, distance=8.0):
    """The view written out independently: turn the base frame about z by -(azimuth + 90 deg), then about x by
    elevation - 90 deg, so the eye lies along +z; then a perspective from ``distance`` half-edges."""
    el, az = math.radians(22.0), math.radians(-60.0)
    a, b = -(az + math.pi / 2), el - math.pi / 2
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    cam = ((np.asarray(points) - centre) / half) @ (rx @ rz).T
    s = distance / (distance - cam[:, 2]) if np.isfinite(distance) else np.ones(len(cam))
    return cam[:, :2] * s[:, None]


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_frames_figure_projects_the_tools_as_the_view_says(setup):
    scene, result = _scene_result(setup, num=10, seed=5)
    problem = scene.problem
    svg = frames_figure(result, problem.base_H_tool, None, first_points(problem)).svg("frames")
    outside_axes = re.sub(r"<svg x=.*?</svg>", "", svg[svg.index(">") + 1 :], flags=re.S)  # the 3D view's own
    tools = [d for d in _paths("<svg xmlns='http://www.w3.org/2000/svg'>" + outside_axes, fill="#404040")]
    r = 0.5 * 3.2 * 100 / 72  # the tool markers' radius [px]; the legend's sample is one, the view's path has all
    centres = np.array(
        [(float(x) + round(r, 1), float(y)) for x, y in re.findall(rf"M({_NUM}) ({_NUM})a", max(tools, key=len))]
    )
    # The cube the view holds: around the base origin, every tool, camera and plate, half-edge 0.55 x the extent.
    x_name, z_name = result.unknown_names
    robot = problem.base_H_tool
    cams = robot @ np.linalg.inv(result.poses[x_name]) if setup == "moving" else [np.linalg.inv(result.poses[x_name])]
    plates = [result.poses[z_name]] if setup == "moving" else robot @ result.poses[z_name]
    pts = np.vstack([[0, 0, 0], robot[:, :3, 3], np.array(cams)[:, :3, 3], np.array(plates)[:, :3, 3]])
    centre, half = 0.5 * (pts.min(0) + pts.max(0)), 0.55 * max(np.ptp(pts, axis=0).max(), 0.05)
    for distance, agrees in ((8.0, True), (math.inf, False)):  # the test tells a perspective from a parallel view
        uv = _eye_projection(robot[:, :3, 3], centre, half, distance)
        # Screen pixels = offset + k (u, -v): fit k and the offset, then every point within the 0.1 px rounding.
        design = np.zeros((2 * len(uv), 3))
        design[0::2, 0], design[0::2, 1] = uv[:, 0], 1
        design[1::2, 0], design[1::2, 2] = -uv[:, 1], 1
        coef, *_ = np.linalg.lstsq(design, centres.ravel(), rcond=None)
        worst = np.max(np.abs(design @ coef - centres.ravel()))
        assert len(centres) == 10 and coef[0] > 50
        assert (worst < 0.15) == agrees, (distance, worst)
    assert {"base x [m]", "base y [m]", "base z [m]", "perspective view"} <= set(_texts(svg))


def test_pose_pair_residuals_of_a_stream_are_lines_not_bars():
    """More than MANY_POSE_PAIRS pairs: one path per residual, the pairs in index order; the figure stays small."""
    n = 3000
    rng = np.random.default_rng(2)
    residuals = {i: np.r_[rng.normal(0, 1e-2, 3), rng.normal(0, 1e-3, 3)] for i in range(n)}
    result = SimpleNamespace(images=list(range(n)), residuals=[np.zeros((0, 2))] * n, pose_residuals=residuals,
                             outlier_images=[], outlier_points=[[]] * n)  # fmt: skip
    svg = residual_figure(result, None).svg("pose pairs")
    lines = _paths(svg, cls="line")
    assert len(lines) == 2 and not _paths(svg, cls="bar")
    assert all(d.count("M") == 1 and len(d.split("l")[1].split()) == 2 * (n - 1) for d in lines)
    assert len(svg) < 80_000  # bytes for 2 x 3000 points: tenths of a pixel, relative moves


def test_the_time_alignment_figure_stops_the_robot_curve_at_a_gap():
    """A robot stream with 1.5 s of samples missing: its speed curve is two lines, not one bridging the gap."""
    from graphcal.report.stream_figure import speeds_figure
    from graphcal.streams.coarse import coarse_offset
    from graphcal.streams.simulate import make_streams
    from graphcal.streams.stream import PoseStream

    s = make_streams(4, duration=20.0, offset=0.03, robot_rate=100.0, camera_rate=20.0)
    t = s.robot.times
    keep = (t < t[0] + 8.0) | (t > t[0] + 9.5)
    robot = PoseStream(t[keep], s.robot.poses[keep], "robot stream")
    coarse = coarse_offset(robot, s.target, (-0.3, 0.3))
    alignment = SimpleNamespace(robot=robot, target=s.target, seconds=coarse.seconds, sigma_seconds=1e-3, coarse=coarse)
    svg = speeds_figure(alignment).svg("time alignment")
    robot_lines = [d for d in _paths(svg, cls="line") if d]
    # Overview: robot (2 runs) and target; zoom: robot and the target twice; the scores: one line.
    runs = [d.count("M") for d in robot_lines]
    assert runs[0] == 2 and runs[1] == 1 and len(runs) == 6, runs
    # The zoom centres on the fastest change of speed among the finite speeds, not on the gap's NaN speeds (the
    # first NaN is np.argmax's answer): a whole second of robot samples at 100 Hz, not the half before the gap.
    zoom_points = 1 + len(robot_lines[2].split("l")[1].split()) // 2  # overview robot, target; zoom robot
    assert zoom_points >= 95, zoom_points
    assert {"rotation speed [deg/s]", "correlation"} <= set(_texts(svg))


@pytest.mark.parametrize(
    "pixels, metres",
    [([2.0, 1.0, None], [1e-3, None, None]), ([5.0, 5.0, 5.0], [0.0, 0.0, 0.0]), ([1.0], [1e-3])],
    ids=["missing-values", "constant-and-zero", "start-only"],
)
def test_history_figure_of_odd_histories_is_well_formed(pixels, metres):
    """Missing entries, a flat history, zeros on a would-be log axis, one entry: a well-formed SVG, no 'nan'."""
    svg = history_figure(_history(pixels, metres)).svg("history")
    assert _parsed(svg).tag.endswith("svg") and "nan" not in svg.lower() and "inf" not in svg.lower()


# -- the toolkit on awkward input (a figure that raises loses the whole report, result.json included) ------------


def _axes(yscale="linear", h=300.0):
    from graphcal.report.svg import Figure

    fig = Figure(400, h + 100)
    return fig, fig.axes(60, 30, 300, h, yscale=yscale)


def _well_formed(fig) -> str:
    svg = fig.svg("test")
    assert _parsed(svg).tag.endswith("svg") and "nan" not in svg.lower() and "inf" not in svg.lower()
    return svg


def test_bars_and_a_zero_line_on_a_log_axis_draw_without_raising():
    """matplotlib clips a log axis' non-positive values: the bars stand on the box's bottom edge, hline(0) is
    left out, and the limits are the positive data's."""
    fig, ax = _axes("log")
    ax.bars([0, 1, 2], [0.5, 20.0, 0.0], 0.8, "#1f77b4")
    ax.hline(0.0, "#666")
    ax.hline(3.0, "#f00")
    svg = _well_formed(fig)
    bars = [m for d in _paths(svg, cls="bar") for m in re.findall(rf"M({_NUM}) ({_NUM})H({_NUM})V({_NUM})", d)]
    assert len(bars) == 2  # the bar of height 0 has no place on a log axis
    assert all(abs(float(y0) - 330.0) < 1.0 for _, y0, _, _ in bars)  # from the box's bottom (top 30 + 300)
    assert svg.count('stroke="#f00"') == 1 and 'stroke="#666"' not in svg  # hline(3) drawn, hline(0) not


@pytest.mark.parametrize("what", ["hline", "vline", "vspan", "ylim", "xlim"])
def test_nan_positions_and_limits_are_left_out(what):
    fig, ax = _axes()
    ax.line([0, 1, 2], [1, 3, 2], "#000")
    ax.grid_axis = "both"
    {"hline": lambda: ax.hline(float("nan"), "#f00"), "vline": lambda: ax.vline(float("nan"), "#f00"),
     "vspan": lambda: ax.vspan(float("nan"), 1.0, "#f00", 0.3), "ylim": lambda: ax.set_ylim(float("nan"), 4.0),
     "xlim": lambda: ax.set_xlim(0.0, float("inf"))}[what]()  # fmt: skip
    svg = _well_formed(fig)
    assert '"#f00"' not in svg
    numbers = {float(t) for t in _texts(svg) if re.fullmatch(_NUM, t)}
    assert {0.0, 1.0, 2.0, 3.0} <= numbers  # the axes still have their data's ticks


def test_a_log_axis_ignores_non_positive_limits():
    fig, ax = _axes("log")
    ax.line([0, 1, 2], [0.5, 5.0, 50.0], "#000")
    ax.set_ylim(0.0, 100.0)  # matplotlib warns and keeps the data's lower limit
    svg = _well_formed(fig)
    labels = _texts(svg)
    assert {"100", "101", "102"} <= set(labels)


def test_a_polyline_breaks_at_nan_and_far_points_do_not_overflow():
    fig, ax = _axes()
    ax.line([0, 1, 2, 3, 4], [0, 1, float("nan"), 1, 0], "#000")
    ax.line([0, 1, 2], [0, 1e20, 0], "#00f")  # 1e20 / 4 * 300 px: far beyond int64 in tenths of a pixel
    ax.set_ylim(0.0, 4.0)
    svg = _well_formed(fig)
    first, far = _paths(svg, cls="line")
    assert first.count("M") == 2
    # Clipped to about 1e7 px: the line still goes up from (0, 0) (negative SVG y) and comes back down.
    moves = [float(v) for v in re.findall(_NUM, far.split("l")[1])]
    assert moves[1] < -1e6 and moves[3] > 1e6 and abs(moves[1]) <= 1.1e7


def test_an_axes_without_finite_data_says_so():
    fig, ax = _axes("log")
    ax.line([0, 1], [float("nan"), -1.0], "#000")
    ax.bars([0], [0.0], 0.8, "#000")
    ax.title = "empty"
    svg = _well_formed(fig)
    assert "no data" in _texts(svg) and "empty" in _texts(svg)


def test_neighbouring_ticks_of_a_narrow_range_far_from_zero_differ():
    """Unix stamps (1.7e9 s) over 10 s: each tick its own label (significant digits kept; the figure's axes label
    them 0, 2, .. 10 with the offset +1.7e9)."""
    ticks = nice_ticks(1.7e9, 1.7e9 + 10, 5)
    labels = tick_labels(ticks)
    assert len(set(labels)) == len(labels) == len(ticks)
    assert [float(s.replace("\u2212", "-")) for s in labels] == ticks.tolist()
    fig, ax = _axes()
    ax.line([1.7e9, 1.7e9 + 10], [1.7e9, 1.7e9 + 10], "#000")
    texts = _texts(_well_formed(fig))  # in the figure: relative to an offset, as matplotlib's
    assert texts.count("+1.7e9") == 2 and texts.count("4") == texts.count("10") == 2  # both axes


def test_a_log_axis_over_many_decades_labels_every_nth_decade():
    from graphcal.report.svg import PT

    fig, ax = _axes("log", h=300.0)
    ax.line([0, 1], [1e-20, 1e5], "#000")
    ax.set_ylim(1e-20, 1e5)
    texts = [t for t in _texts(_well_formed(fig)) if t.startswith("10")]
    exponents = sorted(int(t[2:].replace("\u2212", "-")) for t in texts)
    assert 2 <= len(exponents) <= 300 / (2 * 10 * PT)  # 10 pt labels at least twice their height apart
    steps = set(np.diff(exponents).tolist())
    assert len(steps) == 1 and steps.pop() > 1  # every n-th decade


def test_the_zoom_falls_back_to_the_first_sample_without_finite_speeds():
    from graphcal.report.stream_figure import _fastest_change

    t = np.linspace(3.0, 4.0, 11)
    assert _fastest_change(t, np.full(11, np.nan)) == 3.0
    # A speed rising ever faster up to 3.5 s, then NaN: the central differences reach the NaN from 3.5 s on, so the
    # fastest finite change is at 3.4 s.
    speed = np.where(t > 3.55, np.nan, (t - 3.0) ** 3)
    assert _fastest_change(t, speed) == pytest.approx(3.4, abs=1e-12)


def test_the_zoom_shows_both_streams():
    """The robot's fastest change of speed at the end of the recording, after the camera's last sample (seed 5):
    the zoom stays where the camera stream, moved by the offset, covers the whole second."""
    from graphcal.report.stream_figure import speeds_figure
    from graphcal.streams.coarse import coarse_offset
    from graphcal.streams.simulate import make_streams

    s = make_streams(5, duration=12.0, offset=0.081, robot_rate=100.0, camera_rate=15.0)
    coarse = coarse_offset(s.robot, s.target, (-0.3, 0.3))
    alignment = SimpleNamespace(robot=s.robot, target=s.target, seconds=coarse.seconds, sigma_seconds=1e-3,
                                coarse=coarse)  # fmt: skip
    lines = _paths(speeds_figure(alignment).svg("time alignment"), cls="line")
    # overview robot, target; zoom robot, target on its own clock, target moved; the scores
    assert len(lines) == 6
    moved = [d for d in lines[4:5] if d]
    points = 1 + len(moved[0].split("l")[1].split()) // 2 if moved and "l" in moved[0] else 0
    assert points >= 12, points  # about 1 s at 15 Hz, less the samples whose smoothing window passes the ends
