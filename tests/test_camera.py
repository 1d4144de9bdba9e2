"""Camera models: projection against independent formulas, Jacobians against central differences, lines of
sight, valid fields, HALCON tuples and OpenCV conversions."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from graphcal.cameras import (
    NEWTON_TOLERANCE,
    CameraModel,
    DivisionCamera,
    PinholeCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
    camera_from_halcon,
    camera_from_opencv,
    camera_to_opencv,
)
from graphcal.errors import GraphcalError, InputError, ProjectionError, UnsupportedModelError

W, H = 1280, 1024
COMMON = dict(sx=6.0e-6, sy=6.1e-6, cx=641.3, cy=509.7, width=W, height=H)
DIV = dict(focus=0.012, kappa=-700.0, **COMMON)
POLY = dict(focus=0.012, k1=900.0, k2=-3.0e6, k3=2.0e9, p1=0.06, p2=-0.04, **COMMON)
TDIV = dict(magnification=0.25, kappa=-300.0, **COMMON)
TPOLY = dict(magnification=0.25, k1=500.0, k2=-1.0e6, k3=1.0e9, p1=0.03, p2=0.02, **COMMON)
K_CV = np.array([[2010.0, 0.0, 641.3], [0.0, 1995.0, 509.7], [0.0, 0.0, 1.0]])
DIST_CV = np.array([-0.21, 0.12, 0.0012, -0.0009, -0.03])


def all_cameras() -> list[CameraModel]:
    return [
        DivisionCamera(**DIV),
        PolynomialCamera(**POLY),
        TelecentricDivisionCamera(**TDIV),
        TelecentricPolynomialCamera(**TPOLY),
        PinholeCamera(K_CV, DIST_CV, W, H),
    ]


def scene_points(camera: CameraModel, n: int = 400, seed: int = 0) -> np.ndarray:
    """Camera-frame points whose images fall inside the image (lines of sight of random pixels)."""
    rng = np.random.default_rng(seed)
    pix = np.column_stack([rng.uniform(0, W - 1, n), rng.uniform(0, H - 1, n)])
    origins, dirs = camera.line_of_sight(pix)
    if camera.is_telecentric:
        return origins + dirs * rng.uniform(-0.5, 0.5, n)[:, None]
    return dirs * rng.uniform(0.25, 0.6, n)[:, None] / dirs[:, 2:3]


# ------------------------------------------------------------------------------------------ independent formulas
def division_reference(p: np.ndarray, focus, kappa, sx, sy, cx, cy, telecentric=False) -> np.ndarray:
    """HALCON's division projection written out (conventions 3.3), one point at a time."""
    out = []
    for x, y, z in p:
        u, v = (focus * x, focus * y) if telecentric else (focus * x / z, focus * y / z)
        d = 1.0 + math.sqrt(1.0 - 4.0 * kappa * (u * u + v * v))
        out.append((2.0 * u / d / sx + cx, 2.0 * v / d / sy + cy))
    return np.array(out)


def polynomial_undistort(ud, vd, k1, k2, k3, p1, p2):
    """HALCON's polynomial model, distorted -> undistorted image plane (conventions 3.3)."""
    r2 = ud * ud + vd * vd
    radial = k1 * r2 + k2 * r2**2 + k3 * r2**3
    u = ud + ud * radial + p1 * (r2 + 2 * ud * ud) + 2 * p2 * ud * vd
    v = vd + vd * radial + 2 * p1 * ud * vd + p2 * (r2 + 2 * vd * vd)
    return u, v


def test_division_matches_formula():
    cam = DivisionCamera(**DIV)
    p = scene_points(cam)
    expected = division_reference(p, 0.012, -700.0, 6.0e-6, 6.1e-6, 641.3, 509.7)
    np.testing.assert_allclose(cam.project(p), expected, rtol=0, atol=1e-9)
    # pincushion (kappa > 0) too
    cam2 = DivisionCamera(**{**DIV, "kappa": 400.0})
    np.testing.assert_allclose(
        cam2.project(p), division_reference(p, 0.012, 400.0, 6.0e-6, 6.1e-6, 641.3, 509.7), rtol=0, atol=1e-9
    )


def test_telecentric_division_matches_formula():
    cam = TelecentricDivisionCamera(**TDIV)
    p = scene_points(cam)
    expected = division_reference(p, 0.25, -300.0, 6.0e-6, 6.1e-6, 641.3, 509.7, telecentric=True)
    np.testing.assert_allclose(cam.project(p), expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("telecentric", [False, True])
def test_polynomial_matches_formula(telecentric):
    """The projected pixel, pushed through HALCON's distorted -> undistorted formula, gives the point back."""
    params = TPOLY if telecentric else POLY
    cam = TelecentricPolynomialCamera(**params) if telecentric else PolynomialCamera(**params)
    p = scene_points(cam)
    pix = cam.project(p)
    ud = (pix[:, 0] - 641.3) * 6.0e-6
    vd = (pix[:, 1] - 509.7) * 6.1e-6
    u, v = polynomial_undistort(ud, vd, params["k1"], params["k2"], params["k3"], params["p1"], params["p2"])
    if telecentric:
        eu, ev = 0.25 * p[:, 0], 0.25 * p[:, 1]
    else:
        eu, ev = 0.012 * p[:, 0] / p[:, 2], 0.012 * p[:, 1] / p[:, 2]
    # 1e-15 m on the image plane = 1.6e-10 pixel
    np.testing.assert_allclose(u, eu, rtol=0, atol=1e-15)
    np.testing.assert_allclose(v, ev, rtol=0, atol=1e-15)


def test_polynomial_inverse_converges_across_the_image_including_corners():
    cam = PolynomialCamera(**POLY)
    xs = np.linspace(0, W - 1, 65)
    ys = np.linspace(0, H - 1, 53)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    corners = np.array([[0, 0], [W - 1, 0], [0, H - 1], [W - 1, H - 1], [-0.5, -0.5], [W - 0.5, H - 0.5]])
    grid = np.vstack([grid, corners])
    ud = (grid[:, 0] - 641.3) * 6.0e-6
    vd = (grid[:, 1] - 509.7) * 6.1e-6
    u, v = polynomial_undistort(ud, vd, 900.0, -3.0e6, 2.0e9, 0.06, -0.04)
    # the point on the undistorted image plane projects to the grid pixel through the Newton inverse
    pts = np.column_stack([u, v, np.full_like(u, 0.012)])
    pix = cam.project(pts)
    half_diagonal = math.hypot(max(641.3 + 0.5, W - 0.5 - 641.3) * 6.0e-6, max(509.7 + 0.5, H - 0.5 - 509.7) * 6.1e-6)
    err_plane = np.abs(pix - grid) * np.array([6.0e-6, 6.1e-6])
    assert err_plane.max() <= NEWTON_TOLERANCE * half_diagonal
    assert np.abs(pix - grid).max() < 1e-8  # pixels


def test_pinhole_matches_cv2_project_points():
    cam = PinholeCamera(K_CV, DIST_CV, W, H)
    p = scene_points(cam)
    rvec = np.zeros(3)
    tvec = np.zeros(3)
    expected, _ = cv2.projectPoints(p, rvec, tvec, K_CV, DIST_CV)
    np.testing.assert_allclose(cam.project(p), expected.reshape(-1, 2), rtol=0, atol=1e-9)
    # short distortion vectors are padded, as OpenCV does with 4 values
    cam4 = PinholeCamera(K_CV, DIST_CV[:4], W, H)
    expected4, _ = cv2.projectPoints(p, rvec, tvec, K_CV, DIST_CV[:4])
    np.testing.assert_allclose(cam4.project(p), expected4.reshape(-1, 2), rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------ Jacobians
@pytest.mark.parametrize("camera", all_cameras(), ids=lambda c: type(c).__name__)
def test_jacobian_matches_central_differences(camera):
    p = scene_points(camera, n=300, seed=3)
    pix, jac = camera.project_with_jacobian(p)
    np.testing.assert_array_equal(pix, camera.project(p))
    assert jac.shape == (300, 2, 3)
    h = 1e-6  # length unit; points are 0.25-0.6 away (telecentric: image-plane scale ~ 1e-3)
    num = np.empty_like(jac)
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num[:, :, k] = (camera.project(p + d) - camera.project(p - d)) / (2 * h)
    scale = np.abs(jac).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(jac - num) / scale) < 1e-6


@pytest.mark.parametrize("camera", all_cameras(), ids=lambda c: type(c).__name__)
def test_project_then_line_of_sight_passes_through_the_point(camera):
    p = scene_points(camera, n=500, seed=7)
    origins, dirs = camera.line_of_sight(camera.project(p))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-14)
    assert np.all(dirs[:, 2] > 0)
    w = p - origins
    dist = np.linalg.norm(w - np.sum(w * dirs, axis=1)[:, None] * dirs, axis=1)
    assert dist.max() < 1e-12
    if camera.is_telecentric:
        np.testing.assert_array_equal(origins[:, 2], 0.0)
        np.testing.assert_array_equal(dirs, np.tile([0.0, 0.0, 1.0], (len(p), 1)))
    else:
        np.testing.assert_array_equal(origins, 0.0)
    # HALCON's two-point form lies on the same line
    pp, qq = camera.line_of_sight_points(camera.project(p))
    d2 = (qq - pp) / np.linalg.norm(qq - pp, axis=1)[:, None]
    np.testing.assert_allclose(d2, dirs, atol=1e-12)


# ------------------------------------------------------------------------------------------ valid fields
@pytest.mark.parametrize("camera", all_cameras(), ids=lambda c: type(c).__name__)
def test_project_planes_is_project_with_jacobian_in_the_batch_layout(camera):
    # Valid points, one behind the camera and (perspective) one far outside the field: the solver's batch reads
    # pixels, Jacobians and validity from project_planes and must get exactly what the (N, 3) API gives.
    p = scene_points(camera, n=200, seed=5)
    p[7] = [0.01, 0.02, -0.3]
    if not camera.is_telecentric:
        p[11] = [40.0, -35.0, 1.0]
    # Coordinates as strided views of one (3, N) array, as the batch passes them.
    planes = np.ascontiguousarray(p.T)
    pix, jac, valid = camera.project_planes(planes[0], planes[1], planes[2], jacobian=True)
    ref_pix, ref_jac = camera.project_with_jacobian(p, check=False)
    np.testing.assert_array_equal(pix, ref_pix.T)
    np.testing.assert_array_equal(jac, ref_jac.reshape(-1, 6).T)
    ref_valid = camera.valid_mask(p)
    assert not ref_valid.all() or camera.is_telecentric
    np.testing.assert_array_equal(np.ones(len(p), bool) if valid is None else valid, ref_valid)
    pix_only, none, valid_only = camera.project_planes(planes[0], planes[1], planes[2])
    assert none is None
    np.testing.assert_array_equal(pix_only, ref_pix.T)
    np.testing.assert_array_equal(np.ones(len(p), bool) if valid_only is None else valid_only, ref_valid)


@pytest.mark.parametrize(
    "camera", [DivisionCamera(**DIV), PinholeCamera(K_CV, DIST_CV, W, H)], ids=["halcon", "default"]
)
def test_project_planes_names_bad_coordinate_arrays(camera):
    x = np.array([0.01, 0.02])
    with pytest.raises(InputError, match=r"x, y, z: must have one length, got 2, 2, 3"):
        camera.project_planes(x, x, np.array([0.3, 0.4, 0.5]))
    with pytest.raises(InputError, match=r"x, y, z: must be three 1-D float64 arrays"):
        camera.project_planes(x, x, [0.3, 0.4])
    with pytest.raises(InputError, match=r"x, y, z: must be three 1-D float64 arrays"):
        camera.project_planes(x[None], x[None], np.array([[0.3, 0.4]]))


def test_points_behind_the_camera_raise_and_check_false_stays_finite():
    cam = DivisionCamera(**DIV)
    p = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, -0.5], [0.0, 0.1, 0.0], [0.01, 0.02, 0.4]])
    with pytest.raises(ProjectionError, match=r"points_cam: 2 of 4 points are behind the camera.*index 1"):
        cam.project(p)
    with pytest.raises(ProjectionError):
        cam.project_with_jacobian(p)
    pix, jac = cam.project_with_jacobian(p, check=False)
    assert np.isfinite(pix).all() and np.isfinite(jac).all()
    np.testing.assert_array_equal(cam.valid_mask(p), [True, False, False, True])
    np.testing.assert_allclose(pix[[0, 3]], cam.project(p[[0, 3]]))


def test_division_valid_field_for_positive_kappa():
    cam = DivisionCamera(**{**DIV, "kappa": 4000.0})
    # 1 - 4 kappa r^2 < 0 for r > 1/(2 sqrt(kappa)) = 7.9 mm on the image plane: x/z > 0.66
    p = np.array([[0.01, 0.0, 1.0], [0.9, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, -1.2, 1.0]])
    with pytest.raises(ProjectionError, match=r"2 of 4 points lie outside the division model's valid field.*index 1"):
        cam.project(p)
    pix, jac = cam.project_with_jacobian(p, check=False)
    assert np.isfinite(pix).all() and np.isfinite(jac).all()
    np.testing.assert_array_equal(cam.valid_mask(p), [True, False, True, False])
    # a pixel on the other branch of the division model has no line of sight
    far_pixel = np.array([[641.3 + 1.2 / math.sqrt(4000.0) / 6.0e-6, 509.7]])
    with pytest.raises(ProjectionError, match="pixels"):
        cam.line_of_sight(far_pixel)
    origins, dirs = cam.line_of_sight(far_pixel, check=False)
    np.testing.assert_allclose(dirs, [[0.0, 0.0, 1.0]])


def test_polynomial_valid_field_beyond_the_fold():
    # k1 < 0: the radial map r (1 + k1 r^2) folds at r^2 = -1 / (3 k1)
    cam = PolynomialCamera(**{**POLY, "k1": -3000.0, "k2": 0.0, "k3": 0.0, "p1": 0.0, "p2": 0.0})
    r_fold = math.sqrt(1 / 9000.0)
    u_fold = r_fold * (1 - 3000.0 * r_fold**2)  # largest undistorted radius reached
    inside = u_fold * 0.9 / 0.012
    outside = u_fold * 1.2 / 0.012
    p = np.array([[inside, 0.0, 1.0], [outside, 0.0, 1.0]])
    np.testing.assert_array_equal(cam.valid_mask(p), [True, False])
    with pytest.raises(ProjectionError, match=r"1 of 2 points lie outside the polynomial model's valid field"):
        cam.project(p)
    pix, jac = cam.project_with_jacobian(p, check=False)
    assert np.isfinite(pix).all() and np.isfinite(jac).all()


def test_telecentric_projects_any_z():
    cam = TelecentricDivisionCamera(**TDIV)
    p = np.array([[0.001, 0.002, -3.0], [0.001, 0.002, 0.0], [0.001, 0.002, 5.0]])
    pix = cam.project(p)
    np.testing.assert_allclose(pix, np.repeat(pix[:1], 3, axis=0))
    assert cam.valid_mask(p).all()


def test_empty_input():
    for cam in all_cameras():
        pix, jac = cam.project_with_jacobian(np.zeros((0, 3)))
        assert pix.shape == (0, 2) and jac.shape == (0, 2, 3)
        o, d = cam.line_of_sight(np.zeros((0, 2)))
        assert o.shape == (0, 3) and d.shape == (0, 3)


# ------------------------------------------------------------------------------------------ HALCON tuples
def test_halcon_tuples_round_trip():
    div = DivisionCamera(**DIV)
    assert div.to_halcon() == [0.012, -700.0, 6.0e-6, 6.1e-6, 641.3, 509.7, W, H]
    assert div.to_halcon("named") == ["area_scan_division", 0.012, -700.0, 6.0e-6, 6.1e-6, 641.3, 509.7, W, H]
    for cam in all_cameras()[:4]:
        for form in ("legacy", "named"):
            back = camera_from_halcon(cam.to_halcon(form))
            p = scene_points(cam, n=50)
            np.testing.assert_allclose(back.project(p), cam.project(p), rtol=0, atol=1e-9)
            if form == "named" or not cam.is_telecentric:
                assert back == cam
    assert isinstance(camera_from_halcon(div), DivisionCamera)
    assert isinstance(div.to_halcon()[6], int)


def test_legacy_telecentric_is_magnification_one_and_exact():
    legacy = [0.0, -300.0 * 0.25**2, 6.0e-6 / 0.25, 6.1e-6 / 0.25, 641.3, 509.7, W, H]
    cam = camera_from_halcon(legacy)
    assert isinstance(cam, TelecentricDivisionCamera) and cam.magnification == 1.0
    named = TelecentricDivisionCamera(**TDIV)
    p = scene_points(named, n=100)
    np.testing.assert_allclose(cam.project(p), named.project(p), rtol=0, atol=1e-9)
    np.testing.assert_allclose(named.to_halcon("legacy"), legacy, rtol=1e-15)
    tpoly = TelecentricPolynomialCamera(**TPOLY)
    back = camera_from_halcon(tpoly.to_halcon("legacy"))
    assert isinstance(back, TelecentricPolynomialCamera) and back.magnification == 1.0
    np.testing.assert_allclose(back.project(p), tpoly.project(p), rtol=0, atol=1e-9)


def test_pinhole_to_halcon():
    exact = PinholeCamera(K_CV, np.zeros(5), W, H)
    cam = camera_from_halcon(exact.to_halcon())
    p = scene_points(exact, n=50)
    np.testing.assert_allclose(cam.project(p), exact.project(p), rtol=0, atol=1e-9)
    with pytest.raises(UnsupportedModelError, match="camera_from_opencv"):
        PinholeCamera(K_CV, DIST_CV, W, H).to_halcon()


def test_halcon_tuple_layouts_come_from_one_table():
    from graphcal.cameras.halcon_models import HALCON_MODELS, halcon_model

    # The layouts of docs/camera-models.md section 7, written out.
    tail = ("Sx", "Sy", "Cx", "Cy", "ImageWidth", "ImageHeight")
    expected = {
        "area_scan_division": (DivisionCamera, ("Focus", "Kappa", *tail)),
        "area_scan_polynomial": (PolynomialCamera, ("Focus", "K1", "K2", "K3", "P1", "P2", *tail)),
        "area_scan_telecentric_division": (TelecentricDivisionCamera, ("Magnification", "Kappa", *tail)),
        "area_scan_telecentric_polynomial": (
            TelecentricPolynomialCamera,
            ("Magnification", "K1", "K2", "K3", "P1", "P2", *tail),
        ),
    }
    assert [m.name for m in HALCON_MODELS] == list(expected)
    for name, (cls, labels) in expected.items():
        row, got = halcon_model(name)
        assert got is cls and row.labels == labels
    with pytest.raises(InputError, match="unknown HALCON camera model 'area_scan_fisheye'"):
        halcon_model("area_scan_fisheye")
    tdiv = TelecentricDivisionCamera(**TDIV)
    assert tdiv.to_halcon("named") == [
        "area_scan_telecentric_division",
        0.25,
        -300.0,
        6.0e-6,
        6.1e-6,
        641.3,
        509.7,
        W,
        H,
    ]
    assert tdiv.to_halcon() == [0.0, -300.0 * 0.25 * 0.25, 6.0e-6 / 0.25, 6.1e-6 / 0.25, 641.3, 509.7, W, H]
    tpoly = TelecentricPolynomialCamera(**TPOLY)
    m2 = 0.25 * 0.25
    assert tpoly.to_halcon() == [0.0, 500.0 * m2, -1.0e6 * m2 * m2, 1.0e9 * m2 * m2 * m2, 0.03 * 0.25, 0.02 * 0.25,
                                 6.0e-6 / 0.25, 6.1e-6 / 0.25, 641.3, 509.7, W, H]  # fmt: skip


# ------------------------------------------------------------------------------------------ parameters
@pytest.mark.parametrize(
    "cls, params",
    [
        (DivisionCamera, DIV),
        (PolynomialCamera, POLY),
        (TelecentricDivisionCamera, TDIV),
        (TelecentricPolynomialCamera, TPOLY),
    ],
    ids=lambda v: getattr(v, "__name__", ""),
)
def test_halcon_parameters_are_the_constructor_keywords_in_tuple_order(cls, params):
    cam = cls(**params)
    got = cam.parameters()
    assert got == params
    assert list(got)[0] in ("focus", "magnification") and list(got)[-6:] == ["sx", "sy", "cx", "cy", "width", "height"]
    assert cam.to_halcon("named")[1:] == list(got.values())
    assert cls(**got) == cam
    assert isinstance(got["width"], int) and isinstance(got["height"], int)


def test_pinhole_parameters():
    cam = PinholeCamera(K_CV, DIST_CV, W, H)
    assert cam.parameters() == {
        "fx": 2010.0, "fy": 1995.0, "cx": 641.3, "cy": 509.7,
        "k1": -0.21, "k2": 0.12, "p1": 0.0012, "p2": -0.0009, "k3": -0.03, "width": W, "height": H,
    }  # fmt: skip


@pytest.mark.parametrize("camera", all_cameras(), ids=lambda c: type(c).__name__)
def test_with_parameters_changes_only_what_it_is_told(camera):
    before = camera.parameters()
    assert camera.with_parameters() == camera
    changed = camera.with_parameters(cx=650.0, height=1000)
    assert type(changed) is type(camera) and changed is not camera
    assert changed.parameters() == {**before, "cx": 650.0, "height": 1000}
    assert camera.parameters() == before  # the camera itself is not modified
    p = scene_points(camera, n=20)
    shifted = changed.project(p) - camera.project(p)
    np.testing.assert_allclose(shifted[:, 0], 650.0 - 641.3, atol=1e-9)  # the principal point moves every pixel
    np.testing.assert_allclose(shifted[:, 1], 0.0, atol=1e-9)


def test_with_parameters_refusals_name_the_parameter():
    cam = DivisionCamera(**DIV)
    with pytest.raises(InputError, match=r"^k1: DivisionCamera has no such parameter; its parameters are focus, kappa"):
        cam.with_parameters(k1=1.0)
    with pytest.raises(InputError, match=r"^sx: must be > 0, got 0.0"):
        cam.with_parameters(sx=0.0)
    with pytest.raises(InputError, match=r"^focus, magnification: PinholeCamera has no such parameter.*fx, fy"):
        PinholeCamera(K_CV, DIST_CV, W, H).with_parameters(focus=0.01, magnification=1.0)
    with pytest.raises(InputError, match=r"^K: fx and fy must be > 0"):
        PinholeCamera(K_CV, DIST_CV, W, H).with_parameters(fx=-1.0)


def test_a_model_without_parameters_says_so():
    class Minimal(CameraModel):
        is_telecentric = False
        project = project_with_jacobian = valid_mask = line_of_sight = line_of_sight_points = to_halcon = None

    with pytest.raises(UnsupportedModelError, match="Minimal does not list its parameters"):
        Minimal().parameters()
    with pytest.raises(UnsupportedModelError, match="Minimal does not list its parameters"):
        Minimal().with_parameters(cx=1.0)


def test_the_compatibility_module_reexports_the_same_objects():
    import sys

    import graphcal.cameras

    sys.modules.pop("graphcal.camera", None)
    with pytest.warns(DeprecationWarning, match="graphcal.cameras"):
        import graphcal.camera

    assert graphcal.camera.__all__ == graphcal.cameras.__all__
    for name in graphcal.camera.__all__:
        assert getattr(graphcal.camera, name) is getattr(graphcal.cameras, name), name


# ------------------------------------------------------------------------------------------ malformed input
GOOD8 = [0.012, -700.0, 6.0e-6, 6.0e-6, 640.0, 512.0, 1280, 1024]


@pytest.mark.parametrize(
    "cam_param, error, message",
    [
        (GOOD8[:7], InputError, r"cam_param: must have 8 \(division\) or 12 \(polynomial\) values.*got 7"),
        ([float("nan")] + GOOD8[1:], InputError, r"cam_param: Focus \(value 0\) must be finite"),
        (GOOD8[:2] + [0.0] + GOOD8[3:], InputError, r"cam_param: Sx must be > 0, got 0.0"),
        (GOOD8[:3] + [-1e-6] + GOOD8[4:], InputError, r"cam_param: Sy must be > 0"),
        (GOOD8[:6] + [1280.5, 1024], InputError, r"cam_param: ImageWidth must be a positive integer"),
        (GOOD8[:7] + [0], InputError, r"cam_param: ImageHeight must be a positive integer"),
        ([-0.012] + GOOD8[1:], InputError, r"cam_param: Focus must be > 0"),
        (GOOD8[:1] + ["x"] + GOOD8[2:], InputError, r"cam_param: Kappa \(value 1\) must be a number"),
        ([0.012, -700.0, 0.1, 0.0] + GOOD8[2:], UnsupportedModelError, r"cam_param: 10 values is a legacy tilt"),
        ([0.012] + [0.0] * 5 + [0.1, 0.0] + GOOD8[2:], UnsupportedModelError, r"cam_param: 14 values is a legacy tilt"),
        (GOOD8 + [0.0, 1e-5, 0.0], UnsupportedModelError, r"cam_param: 11 values is a legacy line-scan"),
        (["area_scan_tilt_division", *GOOD8[:2], 0.1, 0.0, 0.0, *GOOD8[2:]], UnsupportedModelError, "tilt"),
        (["line_scan_division", *GOOD8, 0.0, 1e-5, 0.0], UnsupportedModelError, "line-scan"),
        (["area_scan_hypercentric_division", *GOOD8], UnsupportedModelError, "hypercentric"),
        (["area_scan_fisheye", *GOOD8], InputError, "unknown camera model 'area_scan_fisheye'"),
        (["area_scan_division", *GOOD8[:7]], InputError, r"needs 8 values after the name, got 7"),
        (["area_scan_telecentric_division", 0.0, *GOOD8[1:]], InputError, r"Magnification must be > 0"),
        (["area_scan_division", 0.0, *GOOD8[1:]], InputError, r"Focus must be > 0"),
        ("area_scan_division", InputError, "must be a HALCON camera-parameter tuple"),
    ],
)
def test_malformed_tuples(cam_param, error, message):
    with pytest.raises(error, match=message):
        camera_from_halcon(cam_param)


def test_constructor_validation_names_the_parameter():
    with pytest.raises(InputError, match=r"^sx: must be > 0, got 0.0"):
        DivisionCamera(**{**DIV, "sx": 0.0})
    with pytest.raises(InputError, match=r"^kappa: must be finite"):
        DivisionCamera(**{**DIV, "kappa": float("inf")})
    with pytest.raises(InputError, match=r"^width: must be a positive integer"):
        PolynomialCamera(**{**POLY, "width": 0})
    with pytest.raises(InputError, match=r"^magnification: must be > 0"):
        TelecentricDivisionCamera(**{**TDIV, "magnification": -1.0})
    with pytest.raises(InputError, match=r"^focus: must be a number"):
        DivisionCamera(**{**DIV, "focus": "12mm"})
    with pytest.raises(TypeError):
        DivisionCamera(0.012, -700.0, 6e-6, 6e-6, 640, 512, W, H)  # keywords only
    with pytest.raises(InputError, match=r"^K: skew"):
        PinholeCamera([[2000, 1.0, 640], [0, 2000, 512], [0, 0, 1]], [], W, H)
    with pytest.raises(InputError, match=r"^K: must be 3x3"):
        PinholeCamera(np.eye(2), [], W, H)
    with pytest.raises(InputError, match=r"^K: fx and fy must be > 0"):
        PinholeCamera(np.diag([0.0, 1.0, 1.0]), [], W, H)
    with pytest.raises(UnsupportedModelError, match=r"^dist: OpenCV's rational"):
        PinholeCamera(K_CV, [0.1, 0, 0, 0, 0, 0.3, 0, 0], W, H)
    with pytest.raises(InputError, match=r"^dist: contains a non-finite"):
        PinholeCamera(K_CV, [0.1, float("nan")], W, H)


def test_bad_point_arrays():
    cam = DivisionCamera(**DIV)
    with pytest.raises(InputError, match=r"points_cam: must have shape \(N, 3\), got \(4, 2\)"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(InputError, match=r"points_cam: must have shape \(N, 3\), got \(3,\)"):
        cam.project([0.0, 0.0, 1.0])
    with pytest.raises(InputError, match=r"points_cam: contains a non-finite value \(first in row 1"):
        cam.project_with_jacobian([[0, 0, 1], [0, float("nan"), 1]], check=False)
    with pytest.raises(InputError, match=r"points_cam: must be an \(N, 3\) array of numbers"):
        cam.valid_mask([["a", "b", "c"]])
    with pytest.raises(InputError, match=r"pixels: must have shape \(N, 2\)"):
        cam.line_of_sight(np.zeros((2, 3)))
    with pytest.raises(InputError, match="form: must be 'legacy' or 'named'"):
        cam.to_halcon("new")
    assert issubclass(ProjectionError, GraphcalError)


# ------------------------------------------------------------------------------------------ OpenCV conversion
def test_opencv_conversion_is_exact_without_distortion():
    cam = DivisionCamera(**{**DIV, "kappa": 0.0})
    K, dist, residual = camera_to_opencv(cam)
    assert residual == 0.0 and not dist.any()
    np.testing.assert_allclose(K, [[0.012 / 6.0e-6, 0, 641.3], [0, 0.012 / 6.1e-6, 509.7], [0, 0, 1]], rtol=1e-15)
    p = scene_points(cam, n=100)
    cvp, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, dist)
    np.testing.assert_allclose(cvp.reshape(-1, 2), cam.project(p), rtol=0, atol=1e-9)
    for model in ("division", "polynomial"):
        back, residual = camera_from_opencv(K, np.zeros(5), W, H, model=model, pixel_size=6.0e-6)
        assert residual == 0.0
        np.testing.assert_allclose(back.project(p), cam.project(p), rtol=0, atol=1e-9)
    pin = PinholeCamera(K_CV, DIST_CV, W, H)
    K2, d2, r2 = camera_to_opencv(pin)
    assert r2 == 0.0 and np.array_equal(K2, K_CV) and np.array_equal(d2, DIST_CV)


@pytest.mark.parametrize("camera", [DivisionCamera(**DIV), PolynomialCamera(**POLY)], ids=["division", "polynomial"])
def test_halcon_to_opencv_residual_is_what_it_claims(camera):
    K, dist, residual = camera_to_opencv(camera)
    assert 0.0 < residual < 0.5
    # independent check: OpenCV projects points on the HALCON lines of sight of a grid of pixels
    xs, ys = np.meshgrid(np.linspace(0, W - 1, 41), np.linspace(0, H - 1, 31))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    _, dirs = camera.line_of_sight(grid)
    cvp, _ = cv2.projectPoints(dirs, np.zeros(3), np.zeros(3), K, dist)
    rms = math.sqrt(np.mean(np.sum((cvp.reshape(-1, 2) - grid) ** 2, axis=1)))
    assert rms == pytest.approx(residual, rel=1e-6)


@pytest.mark.parametrize("model", ["division", "polynomial"])
def test_opencv_to_halcon_residual_is_what_it_claims(model):
    cam, residual = camera_from_opencv(K_CV, DIST_CV, W, H, model=model, pixel_size=6.0e-6)
    assert isinstance(cam, DivisionCamera if model == "division" else PolynomialCamera)
    assert cam.sx == 6.0e-6 and cam.focus == pytest.approx(2010.0 * 6.0e-6)
    assert 0.0 < residual < (1.5 if model == "division" else 0.1)
    # independent check: lines of sight by cv2.undistortPoints (iterated hard), projected by the HALCON formula
    xs, ys = np.meshgrid(np.linspace(0, W - 1, 41), np.linspace(0, H - 1, 31))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    norm = cv2.undistortPoints(grid.reshape(-1, 1, 2), K_CV, DIST_CV, criteria=crit).reshape(-1, 2)
    p = np.column_stack([norm, np.ones(len(norm))])
    if model == "division":
        halcon = division_reference(p, cam.focus, cam.kappa, cam.sx, cam.sy, cam.cx, cam.cy)
    else:
        halcon = cam.project(p)
        # the polynomial projection itself is checked against the formula in test_polynomial_matches_formula
        ud = (halcon[:, 0] - cam.cx) * cam.sx
        vd = (halcon[:, 1] - cam.cy) * cam.sy
        u, v = polynomial_undistort(ud, vd, cam.k1, cam.k2, cam.k3, cam.p1, cam.p2)
        np.testing.assert_allclose(u, cam.focus * norm[:, 0], atol=1e-14)
        np.testing.assert_allclose(v, cam.focus * norm[:, 1], atol=1e-14)
    rms = math.sqrt(np.mean(np.sum((halcon - grid) ** 2, axis=1)))
    assert rms == pytest.approx(residual, rel=1e-4)


def test_opencv_conversion_refusals():
    with pytest.raises(UnsupportedModelError, match="telecentric"):
        camera_to_opencv(TelecentricDivisionCamera(**TDIV))
    with pytest.raises(InputError, match="model: must be 'division' or 'polynomial'"):
        camera_from_opencv(K_CV, DIST_CV, W, H, model="fisheye")
    with pytest.raises(InputError, match="pixel_size: must be > 0"):
        camera_from_opencv(K_CV, DIST_CV, W, H, pixel_size=0.0)
    # a HALCON tuple is accepted by camera_to_opencv
    K, dist, residual = camera_to_opencv([0.012, 0.0, 6e-6, 6e-6, 640.0, 512.0, 1280, 1024])
    assert residual == 0.0 and K[0, 0] == pytest.approx(2000.0)
