"""calibrate()'s per-image steps run in batches (issue 17) against their one-image-at-a-time forms.

The gross-mark screen fits all images' plate poses in one batched Gauss-Newton (graphcal.gross_marks), and the
prediction of a new image's error differentiates all images' marks at once, analytically (the camera's own
Jacobian and the poses' adjoints, graphcal.prediction). Each image's arithmetic is its own, but the batch changes
the order of some sums (batched matrix products, the normal equations solved by LU instead of SVD least squares,
the deleted residuals' 2 x 2 systems by Cramer's rule, the plate points transformed as coordinate planes,
a numpy SE(3) exponential instead of gtsam's), and the reference prediction's central differences have 1e-6 steps
(a rounding of 1e-16 in a projected pixel becomes about 1e-10 of a Jacobian column). Bounds: the same marks
screened and images tested, every scale and residual within 1e-9 relative; the predicted RMS within 1e-9 relative
(measured: 7e-13 for the screen, 1.7e-10 for the analytic prediction, at most, on synthetic scenes and the three
real sets of issue 17). The references are the former code: the screen's in
tests/_gross_marks_reference.py, the prediction's the generic central differences that pose observations still use
(:func:`graphcal.prediction._chain_jacobians`). The per-image error's REML estimate (graphcal.budget) sums its
images by matrix products instead of three-operand einsums: compared with the einsum form on image systems drawn
from the budget's model (the fixed-point iteration; its Newton form is tests/test_reml.py's).
"""

from __future__ import annotations

import math
from dataclasses import replace

import gtsam
import numpy as np
import pytest
from _gross_marks_reference import reference_screen
from _scenes import quiet_calibrate, real_problem

from graphcal import PinholeCamera
from graphcal.gross_marks import _exp_se3, screen_problem
from graphcal.prediction import _budget_terms, _chain_jacobians, _project, expected_mark_errors
from graphcal.problem import Observation
from graphcal.synthetic import make_scene

REAL_SETS = ["visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand", "rct_test_set_charuco_static_camera"]
# Relative bound between the batched and the one-image-at-a-time answers (module docstring).
BOUND = 1e-9


def _moved(problem, moves):
    obs = list(problem.observations)
    for image, mark, delta in moves:
        pixels = obs[image].pixels.copy()
        pixels[mark] += delta
        obs[image] = Observation(obs[image].points_cal, pixels)
    return replace(problem, observations=tuple(obs))


def _pinhole_scene(n, seed):
    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    return make_scene("moving", camera=PinholeCamera(k, np.zeros(5), 1280, 1024), num_images=n, seed=seed).problem


def _noisy_robot(problem):
    """The problem with its robot poses off by 2 mrad and 2 mm per component (a per-image error to predict)."""
    rng = np.random.default_rng(9)
    noisy = [t @ gtsam.Pose3.Expmap(rng.normal(size=6) * 2e-3).matrix() for t in problem.base_H_tool]
    return replace(problem, base_H_tool=np.array(noisy))


def _close(a, b) -> bool:
    return abs(a - b) <= BOUND * max(abs(a), abs(b))


def _assert_same_screen(problem):
    batched, reference = screen_problem(problem), reference_screen(problem)
    assert tuple((m.image, m.mark) for m in batched.marks) == reference["marks"]
    assert batched.tested == reference["tested"]
    assert _close(batched.scale_px, reference["scale_px"]), (batched.scale_px, reference["scale_px"])
    assert _close(batched.largest_sigmas, reference["largest_sigmas"])
    for image, scale in reference["image_scales"].items():
        assert _close(batched.image_scales[image], scale), (image, batched.image_scales[image], scale)
    for mark, residual in zip(batched.marks, reference["residual_px"]):
        assert _close(mark.residual_px, residual), (mark, residual)
    return batched


SYNTHETIC_SCREENS = {
    "clean, moving": lambda: make_scene("moving", num_images=15, seed=2).problem,
    "clean, stationary": lambda: make_scene("stationary", num_images=15, seed=4).problem,
    "three gross marks in two images": lambda: _moved(
        make_scene("moving", num_images=15, seed=2).problem,
        [(3, 10, (40.0, -25.0)), (7, 2, (0, 300.0)), (7, 30, (-60.0, 0.0))],
    ),  # fmt: skip
    "an image with a quarter of its marks off": lambda: _moved(
        make_scene("stationary", num_images=12, seed=5).problem, [(4, k, (25.0 + k, -9.0)) for k in range(0, 36, 3)]
    ),
}


@pytest.mark.parametrize("name", list(SYNTHETIC_SCREENS))
def test_batched_screen_matches_one_image_at_a_time_on_synthetic_scenes(name):
    screen = _assert_same_screen(SYNTHETIC_SCREENS[name]())
    if name.startswith("three"):  # (the reference's answer, not only agreement: the moved marks are found)
        assert {(m.image, m.mark) for m in screen.marks} == {(3, 10), (7, 2), (7, 30)}


@pytest.mark.parametrize("name", REAL_SETS)
def test_batched_screen_matches_one_image_at_a_time_on_real_sets(data_dir, name):
    _assert_same_screen(real_problem(data_dir, name))


def _reference_mark_errors(result, problem, images):
    """Each image's expected mark RMS by the generic per-image central differences (the former code)."""
    out = []
    for i in images:
        points = problem.observations[i].points_cal

        def residual(x, a, z, camera, points=points):
            return _project(result, camera, x @ a @ z, points).ravel()

        j_theta, j_eps = _chain_jacobians(result, points, problem.base_H_tool[i], residual)
        pixel_var, d = _budget_terms(result)
        total = 2 * len(points) * pixel_var
        total += float(np.einsum("ri,ij,rj->", j_theta, result.covariance.tangent, j_theta))
        total += float(np.einsum("ri,i,ri->", j_eps, d, j_eps))
        out.append(math.sqrt(max(total, 0.0) / len(points)))
    return out


def _assert_same_prediction(problem, **options):
    result = quiet_calibrate(problem, **options)
    images = list(problem.mark_images)
    batched = expected_mark_errors(result, [problem.observations[i].points_cal for i in images],
                                   [problem.base_H_tool[i] for i in images])  # fmt: skip
    for i, a, b in zip(images, batched, _reference_mark_errors(result, problem, images)):
        assert _close(a, b), (i, a, b)
    return result


SYNTHETIC_PREDICTIONS = {
    "pinhole, pixel noise": (lambda: _pinhole_scene(20, 11), {}),
    "division camera, stationary": (lambda: make_scene("stationary", num_images=12, seed=3).problem, {}),
    "per-image error": (lambda: _noisy_robot(make_scene("moving", num_images=12, seed=6).problem), {}),
    "refined intrinsics": (lambda: make_scene("moving", num_images=12, seed=7).problem, {"refine_intrinsics": True}),
}


@pytest.mark.parametrize("name", list(SYNTHETIC_PREDICTIONS))
def test_batched_prediction_matches_per_image_central_differences(name):
    build, options = SYNTHETIC_PREDICTIONS[name]
    result = _assert_same_prediction(build(), **options)
    if name == "per-image error":  # the robot error's columns take part
        assert result.error_budget.per_image_rotation > 0 or result.error_budget.per_image_translation > 0


@pytest.mark.parametrize("name", REAL_SETS)
def test_batched_prediction_matches_per_image_central_differences_on_real_sets(data_dir, name):
    _assert_same_prediction(real_problem(data_dir, name))


def test_the_screens_se3_exponential_is_gtsams():
    """The batched Gauss-Newton's exponential against gtsam.Pose3.Expmap, from large twists to tiny ones (the
    Taylor branch) and zero: within 4e-16 per matrix entry (rounding of entries of at most 1)."""
    rng = np.random.default_rng(3)
    for scale in (1.0, 1e-1, 1e-3, 1e-5, 1e-6, 1e-9, 0.0):
        xi = rng.normal(size=(40, 6)) * scale
        expected = np.array([gtsam.Pose3.Expmap(x).matrix() for x in xi])
        assert np.abs(_exp_se3(xi) - expected).max() <= 4e-16 * max(1.0, scale * 10), scale


# ------------------------------------------------------------------------- the per-image error's estimate
def _reference_fit(systems, weights):
    """graphcal.budget._fit as it was, with three-operand einsums."""
    t = systems.T
    normal = np.einsum("mki,mkl,mlj->ij", t, weights, t)
    inverse = np.linalg.pinv(normal, rcond=1e-12, hermitian=True)
    delta = inverse @ np.einsum("mki,mkl,ml->i", t, weights, systems.d)
    return inverse, systems.d - np.einsum("mki,i->mk", t, delta)


def _reference_reml_shape(systems, pixel_var, q):
    """graphcal.budget._reml_shape as it was, with three-operand einsums."""
    noise = pixel_var * np.linalg.inv(systems.N)
    theta = np.array([1e-6, 1e-6])
    for _ in range(100):
        v = noise + theta[0] * q[0] + theta[1] * q[1]
        w = np.linalg.inv(v)
        inverse, u = _reference_fit(systems, w)
        wu = np.einsum("mij,mj->mi", w, u)
        new = theta.copy()
        for c in range(2):
            wq = np.einsum("mij,mjk->mik", w, q[c])
            trace = float(np.einsum("mii->", wq))
            wqw = np.einsum("mij,mjk->mik", wq, w)
            trace -= float(np.trace(inverse @ np.einsum("mki,mkl,mlj->ij", systems.T, wqw, systems.T)))
            if trace > 0:
                new[c] = theta[c] * float(np.einsum("mi,mij,mj->", wu, q[c], wu)) / trace
        new = np.maximum(new, 1e-24)
        if np.all(np.abs(new - theta) <= 1e-6 * theta):
            return new
        theta = new
    return theta


def _systems(seed, m, extra=0):
    """Image systems of M images drawn from the budget's model: pixel noise through each image's information N_i
    and a robot-pose error (2 mrad, 1 mm) through its map, on 12 + ``extra`` chain parameters."""
    from graphcal.budget import ImageSystems

    rng = np.random.default_rng(seed)
    a = rng.normal(size=(m, 6, 6)) * np.array([300.0, 300.0, 300.0, 3000.0, 3000.0, 3000.0])
    info = np.einsum("mki,mkj->mij", a, a) + 1e-3 * np.eye(6)
    t = rng.normal(size=(m, 6, 12 + extra))
    robot_map = rng.normal(size=(m, 6, 6))
    noise = np.array([np.linalg.cholesky(np.linalg.inv(n)) @ rng.normal(size=6) for n in info])
    eps = rng.normal(size=(m, 6)) * np.array([2e-3] * 3 + [1e-3] * 3)
    d = noise + np.einsum("mij,mj->mi", robot_map, eps)
    zeros = np.zeros(m)
    return ImageSystems(chain_sq=zeros, floor_sq=zeros, counts=np.full(m, 49), d=d, N=info, T=t, robot_map=robot_map,
                        own=np.tile(np.eye(4), (m, 1, 1)))  # fmt: skip


@pytest.mark.parametrize(("seed", "m", "extra"), [(1, 8, 0), (2, 15, 9), (3, 40, 0), (4, 200, 4)])
def test_the_per_image_estimate_by_matrix_products_matches_the_einsum_form(monkeypatch, seed, m, extra):
    """estimate_per_image with its sums as matrix products against the former three-operand einsums, both by the
    fixed-point REML iteration (graphcal.reml.reml_fixed_point, Newton's fallback; Newton itself is compared with
    it in tests/test_reml.py): the rotation and translation variances within 1e-9 relative (measured: 7e-15 at
    most here, and on the three real sets every budget field within 1e-10). (The REML iteration stops on a 1e-6
    relative change: a rounding that tipped it by one step would show as about 1e-7, and fail here.)"""
    from graphcal import budget, reml

    def fixed_point(systems, pixel_var, q):
        return reml.reml_fixed_point(systems.T, systems.d, pixel_var * np.linalg.inv(systems.N), q)

    systems = _systems(seed, m, extra)
    monkeypatch.setattr(budget, "_reml_shape", fixed_point)
    new = budget.estimate_per_image(systems, 1.0)
    monkeypatch.setattr(budget, "_fit", _reference_fit)
    monkeypatch.setattr(budget, "_reml_shape", _reference_reml_shape)
    old = budget.estimate_per_image(systems, 1.0)
    assert old[0] > 0 and old[1] > 0  # (a per-image error was estimated: the comparison means something)
    for a, b in zip(new, old):
        assert _close(a, b), (new, old)
