"""The renderer against independent truth: cv2.projectPoints, exact areas, written-out formulas; the
pixel-centre convention of the detectors against images drawn by OpenCV; vector files."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from graphcal.cameras import PinholeCamera
from graphcal.errors import InputError
from graphcal.plates import AsymmetricCircleGrid, Chessboard, Circle, Drawing, HalconCaltab, Polygon, rectangle, render

K = np.array([[900.0, 0.0, 319.3], [0.0, 905.0, 241.6], [0.0, 0.0, 1.0]])


def pinhole(dist=(0.0, 0.0, 0.0, 0.0, 0.0)) -> PinholeCamera:
    return PinholeCamera(K, list(dist), 640, 480)


def fronto(tx=0.0, ty=0.0, z=0.5) -> np.ndarray:
    h = np.eye(4)
    h[:3, 3] = (tx, ty, z)
    return h


def cv_project(points: np.ndarray, pose: np.ndarray, dist=None) -> np.ndarray:
    rvec = cv2.Rodrigues(pose[:3, :3])[0]
    d = np.zeros(5) if dist is None else np.asarray(dist, dtype=float)
    out, _ = cv2.projectPoints(np.asarray(points, dtype=np.float64), rvec, pose[:3, 3].astype(np.float64), K, d)
    return out.reshape(-1, 2)


# ------------------------------------------------------------------------------------------ renderer
@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.00123, -0.00077), (-0.0101, 0.0046)])
def test_disc_centroid_and_area_match_projectpoints(offset):
    """Area-averaged disc: its dark-mass centroid is the projected centre and its mass the projected area."""
    r = 0.004  # 7.2 px at 0.5 m
    drawing = Drawing((rectangle(-0.3, -0.3, 0.3, 0.3, 1.0), Circle(offset, r, 0.0)))
    pose = fronto(0.0021, -0.0013)
    img = render(drawing, pinhole(), pose, white=200.0, black=40.0, background=0.0, quantize=False, supersampling=16)
    mass = (200.0 - img) / 160.0
    ys, xs = np.mgrid[0:480, 0:640]
    centroid = np.array([(mass * xs).sum(), (mass * ys).sum()]) / mass.sum()
    expected = cv_project(np.array([[offset[0], offset[1], 0.0]]), pose)[0]
    np.testing.assert_allclose(centroid, expected, atol=3e-3)  # 16 x 16 samples per edge pixel
    area_px = np.pi * (r * K[0, 0] / 0.5) * (r * K[1, 1] / 0.5)
    assert mass.sum() == pytest.approx(area_px, rel=2e-3)


def test_edge_pixels_hold_the_covered_area():
    """A vertical edge at x = 100.3 px: the pixel at column 100 is 80 % dark (pixel 100 spans 99.5..100.5)."""
    cam = pinhole()
    z = 0.5
    x_edge = (100.3 - K[0, 2]) * z / K[0, 0]  # plate x of the edge
    drawing = Drawing((rectangle(-0.3, -0.3, 0.3, 0.3, 1.0), rectangle(-0.3, -0.3, x_edge, 0.3, 0.0)))
    img = render(drawing, cam, fronto(z=z), white=250.0, black=50.0, background=0.0, quantize=False, supersampling=16)
    row = img[240]
    np.testing.assert_allclose(row[90:100], 50.0)
    np.testing.assert_allclose(row[101:110], 250.0)
    assert row[100] == pytest.approx(50.0 + 200.0 * 0.2, abs=200.0 / 16 / 2)


def test_distorted_camera_marks_project_where_the_model_says():
    """With distortion, the dark-mass centroid of a small disc sits at cv2.projectPoints's distorted point."""
    dist = (-0.25, 0.08, 0.0008, -0.0005, 0.0)
    cam = pinhole(dist)
    centre = np.array([0.09, -0.06, 0.0])  # off-axis: strong distortion
    drawing = Drawing((rectangle(-0.2, -0.2, 0.2, 0.2, 1.0), Circle(centre[:2], 0.0015, 0.0)))
    img = render(drawing, cam, fronto(), white=200.0, black=40.0, background=0.0, quantize=False)
    expected = cv_project(centre[None], fronto(), dist)[0]
    x0, y0 = int(round(expected[0])), int(round(expected[1]))
    win = img[y0 - 12 : y0 + 13, x0 - 12 : x0 + 13]
    mass = (200.0 - win) / 160.0
    ys, xs = np.mgrid[y0 - 12 : y0 + 13, x0 - 12 : x0 + 13]
    centroid = np.array([(mass * xs).sum(), (mass * ys).sum()]) / mass.sum()
    # The centroid of a distorted disc differs from the distorted centre by second-order terms (< 0.01 px).
    np.testing.assert_allclose(centroid, expected, atol=0.01)


def test_blur_noise_and_illumination():
    cam = pinhole()
    flat = Drawing((rectangle(-1, -1, 1, 1, 1.0),))
    img = render(flat, cam, fronto(), white=128.0, noise_sigma=3.0, seed=1, quantize=False)
    assert np.std(img) == pytest.approx(3.0, rel=0.03)
    again = render(flat, cam, fronto(), white=128.0, noise_sigma=3.0, seed=1, quantize=False)
    np.testing.assert_array_equal(img, again)  # seeded
    lit = render(flat, cam, fronto(), white=100.0, illumination=(0.2, -0.1), quantize=False)
    assert lit[240, 0] == pytest.approx(100.0 * (1 + 0.2 * (0 - 319.5) / 640 - 0.1 * (240 - 239.5) / 480))
    assert lit[0, 639] == pytest.approx(100.0 * (1 + 0.2 * (639 - 319.5) / 640 - 0.1 * (0 - 239.5) / 480))
    edge = Drawing((rectangle(-1, -1, 1, 1, 1.0), rectangle(-1, -1, 0.0, 1, 0.0)))
    sharp = render(edge, cam, fronto(), quantize=False)
    soft = render(edge, cam, fronto(), blur_sigma=1.5, quantize=False)
    assert soft[240].sum() == pytest.approx(sharp[240].sum(), rel=1e-3)  # blur keeps the mass
    assert np.count_nonzero(np.diff(soft[240]) != 0) > np.count_nonzero(np.diff(sharp[240]) != 0)
    u8 = render(edge, cam, fronto(), noise_sigma=50.0, seed=0)
    assert u8.dtype == np.uint8 and u8.min() == 0 and u8.max() == 255  # clipped


def test_paint_matches_naive_painter():
    rng = np.random.default_rng(7)
    shapes = [rectangle(-0.1, -0.1, 0.1, 0.1, 1.0)]
    for _ in range(40):
        if rng.random() < 0.5:
            shapes.append(Circle(rng.uniform(-0.1, 0.1, 2), rng.uniform(0.001, 0.02), float(rng.integers(0, 2))))
        else:
            c = rng.uniform(-0.1, 0.1, 2)
            ang = np.sort(rng.uniform(0, 2 * np.pi, 5))
            shapes.append(Polygon(c + 0.02 * np.column_stack([np.cos(ang), np.sin(ang)]), 0.5))
    drawing = Drawing(tuple(shapes))
    pts = rng.uniform(-0.12, 0.12, (3000, 2))
    got = drawing.paint(pts)
    expected = np.full(len(pts), np.nan)
    for k, (x, y) in enumerate(pts):
        if not (-0.1 <= x <= 0.1 and -0.1 <= y <= 0.1):
            continue  # outside the outline: not part of the object
        for s in shapes:
            if isinstance(s, Circle):
                inside = (x - s.centre[0]) ** 2 + (y - s.centre[1]) ** 2 <= s.radius**2
            else:
                v = s.vertices
                cross = [
                    (v[(i + 1) % len(v), 0] - v[i, 0]) * (y - v[i, 1])
                    - (v[(i + 1) % len(v), 1] - v[i, 1]) * (x - v[i, 0])
                    for i in range(len(v))
                ]
                inside = all(c >= 0 for c in cross) or all(c <= 0 for c in cross)
            if inside:
                expected[k] = s.value
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    np.testing.assert_array_equal(got[~np.isnan(got)], expected[~np.isnan(expected)])


def test_render_bad_input():
    cam, plate = pinhole(), HalconCaltab()
    with pytest.raises(InputError, match="white"):
        render(plate, cam, fronto(), white=300)
    with pytest.raises(InputError, match="supersampling"):
        render(plate, cam, fronto(), supersampling=0)
    with pytest.raises(InputError, match="blur_sigma"):
        render(plate, cam, fronto(), blur_sigma=-1)
    with pytest.raises(InputError, match="illumination"):
        render(plate, cam, fronto(), illumination=(0.1,))
    with pytest.raises(InputError, match="obj"):
        render("plate", cam, fronto())
    with pytest.raises(InputError, match="cam_H_obj"):
        render(plate, cam, np.eye(3))
    back = fronto()
    back[:3, :3] = np.diag([1.0, -1.0, -1.0])
    with pytest.raises(InputError, match="back of the object"):
        render(plate, cam, back)


# ------------------------------------------------------------------------------------------ pixel centres
def test_detected_dots_land_where_projectpoints_says_on_opencv_drawn_image():
    """Renderer-free check of the pixel-centre convention: discs drawn by cv2.circle (1/256 px precision)
    at cv2.projectPoints positions are detected there (a half-pixel convention error would show as 0.5 px)."""
    grid = AsymmetricCircleGrid(4, 11, 0.008, 0.008)
    pose = fronto(-0.028, -0.04, 0.6)
    centres = cv_project(grid.points, pose)
    radius = 0.004 * K[0, 0] / 0.6
    big = np.full((480 * 4, 640 * 4), 230, np.uint8)  # drawn at 4x, then area-averaged to 1x
    for x, y in centres:
        c4 = ((x + 0.5) * 4 - 0.5, (y + 0.5) * 4 - 0.5)  # the same point in the 4x image's pixel grid
        cv2.circle(
            big,
            (int(round(c4[0] * 256)), int(round(c4[1] * 256))),
            int(round(radius * 4 * 256)),
            30,
            -1,
            cv2.LINE_AA,
            8,
        )
    img = cv2.resize(big, (640, 480), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.5)
    obs = grid.detect(img, pinhole())
    assert obs is not None and obs.num_points == 44
    err = obs.pixels - centres
    assert np.abs(err.mean(axis=0)).max() < 0.02
    assert np.abs(err).max() < 0.06


def test_detected_corners_land_where_projectpoints_says_on_opencv_drawn_image():
    board = Chessboard(9, 6, 0.02)
    pose = fronto(-0.08, -0.05, 0.7)
    s = board.square
    squares = [
        np.array([[(a - 1) * s, (b - 1) * s, 0], [a * s, (b - 1) * s, 0], [a * s, b * s, 0], [(a - 1) * s, b * s, 0]])
        for b in range(7) for a in range(10) if (a + b) % 2 == 0
    ]  # fmt: skip
    big = np.full((480 * 8, 640 * 8), 220, np.uint8)  # drawn at 8x, then area-averaged to 1x
    for sq in squares:
        quad8 = (cv_project(sq, pose) + 0.5) * 8 - 0.5
        cv2.fillConvexPoly(big, np.rint(quad8 * 256).astype(np.int32), 35, cv2.LINE_8, 8)
    img = cv2.GaussianBlur(cv2.resize(big, (640, 480), interpolation=cv2.INTER_AREA), (0, 0), 0.7)
    obs = board.detect(img, pinhole())
    assert obs is not None
    err = obs.pixels - cv_project(board.points, pose)
    assert np.abs(err.mean(axis=0)).max() < 0.03
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.1


# ------------------------------------------------------------------------------------------ vector files
def test_svg_is_true_scale(tmp_path):
    plate = HalconCaltab(7, 7, 0.0125, 0.5)
    path = plate.to_svg(tmp_path / "plate.svg")
    root = ET.parse(path).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    width_mm = float(root.get("width").removesuffix("mm"))
    view = [float(v) for v in root.get("viewBox").split()]
    assert view[2] == pytest.approx(width_mm)  # 1 user unit = 1 mm
    assert width_mm == pytest.approx(102.5 + 20.0)  # rim 102.5 mm + 10 mm margins
    circles = root.findall("s:circle", ns)
    assert len(circles) == 49
    cx = sorted({round(float(c.get("cx")), 6) for c in circles})
    np.testing.assert_allclose(np.diff(cx), 12.5)
    assert {float(c.get("r")) for c in circles} == {3.125}


def test_pdf_is_valid_and_true_scale(tmp_path):
    board = Chessboard(9, 6, 0.025)
    path = board.to_pdf(tmp_path / "board.pdf")
    data = path.read_bytes()
    assert data.startswith(b"%PDF-1.4") and data.rstrip().endswith(b"%%EOF")
    start = int(re.search(rb"startxref\n(\d+)\n", data).group(1))
    assert data[start : start + 4] == b"xref"
    offsets = [int(m) for m in re.findall(rb"(\d{10}) 00000 n ", data)]
    for k, off in enumerate(offsets, start=1):
        assert data[off : off + len(f"{k} 0 obj")] == f"{k} 0 obj".encode()
    box = [float(v) for v in re.search(rb"/MediaBox \[([\d. ]+)\]", data).group(1).split()]
    # 10 x 7 squares + one-square margins each side = 300 x 225 mm, plus 10 mm page margins.
    assert box[2] == pytest.approx((300 + 20) * 72 / 25.4, abs=1e-3)
    assert data.count(b" re") == 0 and data.count(b"h f") == 1 + 35  # sheet + 35 black squares
