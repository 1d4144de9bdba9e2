"""The cameras' analytic Jacobians of the pixels with respect to their own parameters
(graphcal/cameras/parameter_jacobians.py), against differences of the projection, and what they change in the
solve that refines the camera (graphcal/engine/terms/intrinsics_marks.py).

Truth for the derivatives: Richardson-extrapolated central differences of ``with_parameters(...).project`` (step
``h`` and ``h / 2``, truncation error O(h^4)), each step sized from a coarse difference so that it moves the
pixels by about 0.1 px: the rounding of the projected pixels (~1e-13 px at 1000 px) then contributes ~1e-12 of the
column and the truncation less (measured: at most 1e-11 relative over these cameras). Bound: 1e-8 of the column's
largest entry.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _scenes import real_problem

import graphcal
from graphcal.cameras import (
    CameraModel,
    DivisionCamera,
    PinholeCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
)
from graphcal.cameras.halcon_models import _HalconCamera
from graphcal.engine.terms.intrinsics_marks import IntrinsicsChainBatch
from graphcal.errors import InputError
from graphcal.synthetic import make_scene

_RELATIVE = 1e-8  # of the column's largest entry (see the module's docstring)


def _halcon(cls, rng, distorted: bool):
    """A random camera of a HALCON model: 1280 x 1024 pixels of about 5 um, distortion of up to ~10 % at the
    image corner (coefficients scaled by the image-plane radius R)."""
    sx, sy = rng.uniform(4e-6, 6e-6, 2)
    radius = np.hypot(640 * sx, 512 * sy)
    common = dict(sx=sx, sy=sy, cx=rng.uniform(600, 680), cy=rng.uniform(480, 540), width=1280, height=1024)
    if cls in (DivisionCamera, PolynomialCamera):
        common["focus"] = rng.uniform(0.006, 0.025)
    else:
        common["magnification"] = rng.uniform(0.1, 1.0)
    r2 = radius * radius
    if cls in (DivisionCamera, TelecentricDivisionCamera):
        return cls(kappa=rng.uniform(-0.1, 0.05) / r2 if distorted else 0.0, **common)
    if not distorted:
        return cls(k1=0.0, k2=0.0, k3=0.0, p1=0.0, p2=0.0, **common)
    return cls(k1=rng.uniform(-0.1, 0.1) / r2, k2=rng.uniform(-0.03, 0.03) / r2**2, k3=rng.uniform(-0.01, 0.01) / r2**3,
               p1=rng.uniform(-2e-3, 2e-3) / radius, p2=rng.uniform(-2e-3, 2e-3) / radius, **common)  # fmt: skip


def _pinhole(rng, distorted: bool):
    f = rng.uniform(800, 2500)
    k = [[f, 0.0, rng.uniform(600, 680)], [0.0, f * rng.uniform(0.98, 1.02), rng.uniform(480, 540)], [0, 0, 1]]
    dist = [rng.uniform(-0.2, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-2e-3, 2e-3), rng.uniform(-2e-3, 2e-3),
            rng.uniform(-0.05, 0.05)] if distorted else np.zeros(5)  # fmt: skip
    return PinholeCamera(k, dist, 1280, 1024)


_MODELS = (DivisionCamera, PolynomialCamera, TelecentricDivisionCamera, TelecentricPolynomialCamera, PinholeCamera)


def _camera(cls, rng, distorted: bool):
    return _pinhole(rng, distorted) if cls is PinholeCamera else _halcon(cls, rng, distorted)


def _points(camera, rng, n: int = 200) -> np.ndarray:
    """Points in front of the camera whose pixels cover the image (on the lines of sight of random pixels)."""
    pixels = np.column_stack([rng.uniform(0, camera.width - 1, n), rng.uniform(0, camera.height - 1, n)])
    origins, directions = camera.line_of_sight(pixels)
    return origins + directions * rng.uniform(0.2, 1.5, (n, 1))


def _continuous(camera) -> list:
    return [n for n in camera.parameters() if n not in ("width", "height")]


def _richardson(camera, points, name: str) -> np.ndarray:
    """(N, 2) d pixel / d name by Richardson-extrapolated central differences of the projection."""
    c = camera.parameters()[name]

    def central(h):
        plus = camera.with_parameters(**{name: c + h}).project(points)
        minus = camera.with_parameters(**{name: c - h}).project(points)
        return (plus - minus) / (2 * h)

    h = 1e-6 * (abs(c) or 1.0)
    for _ in range(20):  # a coarse step that moves the pixels measurably (a zero coefficient has no scale)
        coarse = np.abs(central(h)).max()
        if coarse * h >= 1e-3:
            break
        h *= 100.0
    h = 0.1 / coarse  # a step of about 0.1 px
    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.parametrize("cls", _MODELS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("distorted", [True, False], ids=["distorted", "no-distortion"])
def test_the_analytic_jacobian_is_the_derivative_of_the_projection(cls, distorted):
    """Per model, three random cameras, 200 points over the image each, every continuous parameter."""
    rng = np.random.default_rng(17 + _MODELS.index(cls) + 10 * distorted)
    for _ in range(3):
        camera = _camera(cls, rng, distorted)
        points = _points(camera, rng)
        names = _continuous(camera)
        jac = camera.parameter_jacobian(points, names)
        assert jac.shape == (len(points), 2, len(names))
        for col, name in enumerate(names):
            truth = _richardson(camera, points, name)
            err = np.abs(jac[:, :, col] - truth).max()
            assert err <= _RELATIVE * np.abs(truth).max(), (repr(camera), name, err, np.abs(truth).max())


def test_the_planes_layout_is_the_points_layout_transposed():
    rng = np.random.default_rng(3)
    for cls in _MODELS:
        camera = _camera(cls, rng, True)
        points = _points(camera, rng, 50)
        names = _continuous(camera)
        planes = camera.parameter_jacobian_planes(points[:, 0].copy(), points[:, 1].copy(), points[:, 2].copy(), names)
        np.testing.assert_array_equal(planes.transpose(2, 1, 0), camera.parameter_jacobian(points, names))


def test_points_that_cannot_be_projected_get_finite_values():
    """Behind the camera, and outside the division model's valid field (kappa > 0): finite, as project(check=False)."""
    camera = DivisionCamera(focus=0.01, kappa=4e5, sx=5e-6, sy=5e-6, cx=640, cy=512, width=1280, height=1024)
    points = np.array([[0.0, 0.0, -1.0], [0.5, 0.4, 0.5], [0.01, 0.02, 1.0]])  # behind, outside the field, fine
    assert not camera.valid_mask(points)[:2].any()
    assert np.isfinite(camera.parameter_jacobian(points, _continuous(camera))).all()
    pinhole = _pinhole(np.random.default_rng(0), True)
    assert np.isfinite(pinhole.parameter_jacobian(points, _continuous(pinhole))).all()


def test_names_that_are_not_continuous_parameters_are_refused():
    camera = _pinhole(np.random.default_rng(1), True)
    points = np.array([[0.0, 0.0, 1.0]])
    for bad in (["focus"], ["width"], ["fx", "k4"]):
        with pytest.raises(InputError, match="no continuous parameter"):
            camera.parameter_jacobian(points, bad)
    with pytest.raises(InputError, match="points_cam"):
        camera.parameter_jacobian(np.zeros((3, 2)), ["fx"])


def test_a_subclass_has_no_analytic_form_and_is_differenced():
    """A subclass may project otherwise: it gets None (its caller differences its own projection)."""

    class Shifted(PinholeCamera):
        def project(self, points_cam, *, check=True):
            return super().project(points_cam, check=check) + 1.0

    camera = Shifted(np.diag([1000.0, 1000.0, 1.0]) + [[0, 0, 640], [0, 0, 512], [0, 0, 0]], np.zeros(5), 1280, 1024)
    assert camera.parameter_jacobian(np.array([[0.0, 0.0, 1.0]]), ["fx"]) is None


# ------------------------------------------------------------------------------------------------ in the solve
def _off(monkeypatch):
    """The built-in models without their analytic form: the intrinsics batch takes central differences (as before,
    and as for a camera model without one)."""
    for cls in (PinholeCamera, _HalconCamera):
        monkeypatch.setattr(cls, "parameter_jacobian_planes", CameraModel.parameter_jacobian_planes)


def _richardson_columns(batch) -> np.ndarray:
    """(M, k, 2N) d pixel / d v of the batch's points (its layout) by Richardson-extrapolated central differences of
    the cameras at v +- h e_j, h = 0.01 and 0.005 scale units (the scales are typical uncertainties: the projection
    is close to linear over them, and the pixels move by 0.01 columns, far above their rounding)."""
    m, n = batch.mask.shape
    flat = batch.p_cam.reshape(-1, 3)
    k = batch.model.dim
    out = np.empty((m, k, 2 * n))
    for j in range(k):

        def central(h, j=j):
            e = np.zeros(k)
            e[j] = h
            plus = batch.model.camera(batch._v + e).project(flat, check=False)
            minus = batch.model.camera(batch._v - e).project(flat, check=False)
            return (plus - minus) / (2 * h)

        d = (4 * central(0.005) - central(0.01)) / 3
        out[:, j, :] = d.reshape(m, n, 2).transpose(0, 2, 1).reshape(m, 2 * n)
    return out


@pytest.mark.parametrize("cls", _MODELS, ids=lambda c: c.__name__)
def test_the_solve_s_intrinsics_columns_match_the_differenced_ones(cls, monkeypatch):
    """In a refining solve (an 8-image scene through a random distorted camera of each model), at every evaluation,
    the batch's analytic columns d pixel / d v (its layout and the parameters' scales included):

    - against Richardson differences of the cameras at v +- h e_j (:func:`_richardson_columns`): within 1e-5 of
      each parameter's largest entry (measured: at most 6.4e-7, on the polynomial model's k3 column, whose entries
      are ~1e-4 px per scale unit on a plate near the image centre);
    - against the fallback's central differences (step 1e-6 scale units): within 1e-6 px per scale unit. The
      differences err by the pixels' rounding over the step (an ulp at 1000 px is 1.1e-13 px, over 2e-6: 6e-8 per
      ulp; measured: at most 2.4e-7), which on the weak columns is several per cent of the column: the analytic
      columns are the exact ones.
    """
    rng = np.random.default_rng(5 + _MODELS.index(cls))
    camera = _camera(cls, rng, True)
    if camera.is_telecentric:
        camera = camera.with_parameters(magnification=0.06)  # (the 75 mm plate inside the image)
    scene = make_scene("moving", camera=camera, num_images=8, seed=2)
    worst = []
    original = IntrinsicsChainBatch._gram

    def spy(self):
        analytic = self._intrinsics_columns()
        differenced = self._differenced_columns()
        truth = _richardson_columns(self)
        size = np.abs(truth).max(axis=(0, 2))  # per parameter
        worst.append((float(np.abs(analytic - differenced).max()),
                      float((np.abs(analytic - truth).max(axis=(0, 2)) / size).max())))  # fmt: skip
        return original(self)

    monkeypatch.setattr(IntrinsicsChainBatch, "_gram", spy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        graphcal.calibrate(scene.problem, start=scene.truth, refine_intrinsics=True)
    assert worst
    assert max(w[1] for w in worst) <= 1e-5, worst
    assert max(w[0] for w in worst) <= 1e-6, worst


def _cost(result) -> float:
    return sum(float((r * r).sum()) for r in result.residuals)


def _verdicts(result):
    refined = None if result.refined_intrinsics is None else result.refined_intrinsics.names
    return result.model, refined, tuple((t.label, t.present) for t in result.error_budget.tests)


def _compare(problem, monkeypatch, sd_bound: float, **options):
    """Calibrate with the analytic Jacobians and with the differences: the same verdicts, the refined parameters
    and poses within ``sd_bound`` standard deviations, and no higher a cost for the analytic solution."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        analytic = graphcal.calibrate(problem, **options)
        with monkeypatch.context() as m:
            _off(m)
            differenced = graphcal.calibrate(problem, **options)
    assert _verdicts(analytic) == _verdicts(differenced)
    ra, rd = analytic.refined_intrinsics, differenced.refined_intrinsics
    assert ra is not None
    for n in ra.names:
        assert abs(ra.refined[n] - rd.refined[n]) <= sd_bound * ra.standard_deviations[n], n
        assert abs(ra.standard_deviations[n] - rd.standard_deviations[n]) <= 1e-3 * ra.standard_deviations[n], n
    sd = np.sqrt(np.diag(analytic.covariance.parameters))  # HALCON pose parameters, plate pose first
    for offset, name in zip((0, 6), analytic.covariance.names):
        move = np.abs(analytic.pose_parameters[name] - differenced.pose_parameters[name])
        assert (move <= sd_bound * sd[offset : offset + 6]).all(), (name, move / sd[offset : offset + 6])
    # Sigmas and the tests' statistics: relative 1e-3 (measured: sigmas 1.1e-4 at most (the nine pinhole coefficients),
    # statistics 2.1e-5 (visp)).
    np.testing.assert_allclose(np.sqrt(np.diag(differenced.covariance.parameters)), sd, rtol=1e-3, atol=0.0)
    for ta, td in zip(analytic.error_budget.tests, differenced.error_budget.tests):
        assert abs(ta.statistic - td.statistic) <= 1e-3 * abs(ta.statistic), (ta.label, ta.statistic, td.statistic)
    # The analytic Jacobian's fixed point is the minimum; the differenced one's is off it by its error.
    assert _cost(analytic) <= _cost(differenced) * (1 + 1e-12)
    return analytic, differenced


def test_refining_the_visp_camera_moves_floats_by_the_differences_error(data_dir, monkeypatch):
    """visp_tutorial_eye_in_hand_2022, default (the data choose to refine its nine pinhole parameters): the same
    model and verdicts; the differenced Jacobian's fixed point is off the minimum by its error (H^-1 E^T r),
    which on this set measured 1.2e-5 standard deviations (the cost 4e-13 relative above the analytic one's):
    bound 1e-3 sd."""
    _compare(real_problem(data_dir, "visp_tutorial_eye_in_hand_2022"), monkeypatch, 1e-3)


def test_refining_a_distorted_synthetic_camera_moves_floats_by_the_differences_error(monkeypatch):
    """A 20-image scene through a division camera with barrel distortion, refine_intrinsics=True: measured moves of
    3e-6 sd; bound 1e-3 sd. And nine pinhole coefficients, strongly correlated (k1, k2, k3): measured 6e-4 sd (the
    differences' ~1e-6 relative error in the k3 column, amplified by the conditioning); bound 1e-2 sd."""
    division = DivisionCamera(focus=0.012, kappa=-1500.0, sx=5e-6, sy=5e-6, cx=640, cy=512, width=1280, height=1024)
    analytic, _ = _compare(make_scene("moving", camera=division, num_images=20, seed=11).problem, monkeypatch, 1e-3,
                           refine_intrinsics=True)  # fmt: skip
    assert (
        abs(analytic.refined_intrinsics.refined["kappa"] - (-1500.0))
        < 4 * analytic.refined_intrinsics.standard_deviations["kappa"]
    )
    pinhole = PinholeCamera([[1600, 0, 640], [0, 1600, 512], [0, 0, 1]], [-0.2, 0.1, 1e-3, -2e-3, -0.02], 1280, 1024)
    _compare(make_scene("moving", camera=pinhole, num_images=20, seed=11).problem, monkeypatch, 1e-2,
             refine_intrinsics=True)  # fmt: skip
