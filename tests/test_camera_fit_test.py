"""The camera's two tests from each image's Gram matrix: the camera-against-the-images-alone F test
(graphcal.budget.camera_fit_test) from its Schur complement, the camera-in-chain score test from its blocks.

One image of a plane does not determine the camera (a homography has 8 parameters, the plate pose and a pinhole
camera 10), so the compressed system of an image with the camera's columns is compress's symmetric-root fallback,
which is not triangular: its rows 6 .. 6 + k are not the camera's with the plate pose eliminated, and the
statistic taken from them was rounding noise (on rct_test_set_10x10_eye_in_hand 41, or 31 when the own fits'
translations were rounded differently by 1e-15 relative, 52 at 1e-13; the Schur complement gives 1136 each time).
The score test needs only products of the rows, blocks of the same Gram matrix.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import PinholeCamera, calibrate
from graphcal.engine import chain_batch
from graphcal.synthetic import make_scene

_K = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])


def _camera_alone(problem) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(problem)
    return next(t for t in result.error_budget.tests if t.label == "camera alone")


def test_the_statistic_has_its_f_distribution_when_the_camera_is_right():
    """Synthetic scenes with the true camera and pixel noise only: F(9, 2N - 6M - 9) under the hypothesis, mean
    about 1 (measured: 1.01; the former rows gave 0.53 on these 16). The mean of 16 scenes within 1 +- 0.4
    (F(9, large) has a standard deviation of 0.47, the mean of 16 0.12: 3.4 of them)."""
    camera = PinholeCamera(_K, np.zeros(5), 1280, 1024)
    stats = []
    for seed in range(16):
        test = _camera_alone(make_scene("moving", camera=camera, num_images=20, seed=100 + seed).problem)
        assert test.dof[0] == 9
        stats.append(test.statistic)
    assert 0.6 <= float(np.mean(stats)) <= 1.4, stats


@pytest.mark.parametrize("name", ["rct_test_set_10x10_eye_in_hand", "visp_tutorial_eye_in_hand_2022"])
def test_the_statistic_does_not_follow_the_rounding_of_the_own_fits(data_dir, name, monkeypatch):
    """The images' own fits rounded differently (translations scaled by 1 + 1e-13 noise, below the own fits'
    step tolerance, 1e-11 from the screen's fits, 1e-12 before session 11): the statistic within 1e-4 relative
    (measured: 6e-8 on rct, 1e-5 on visp; the former one moved by 25 % and more). The Gram matrix is evaluated at
    the rounded poses (not read from the own fits' last rows, which the rounding does not reach)."""
    problem = real_problem(data_dir, name)
    plain = _camera_alone(problem).statistic
    original = chain_batch.ChainBatch.own_fits
    rng = np.random.default_rng(0)

    def rounded(self, x_value, z_value, iterations=20, start=None, step_bound=None):
        poses, floor = original(self, x_value, z_value, iterations, start, step_bound)
        poses = poses.copy()
        poses[:, :3, 3] *= 1.0 + 1e-13 * rng.normal(size=(len(poses), 3))
        self.last_rows = None  # (the Gram matrix evaluated at the rounded poses, not read from the last rows)
        return poses, floor

    monkeypatch.setattr(chain_batch.ChainBatch, "own_fits", rounded)
    moved = _camera_alone(problem).statistic
    assert abs(moved - plain) <= 1e-4 * plain, (plain, moved)


def _compressed_score_statistic(marks, solution, fit, assessment) -> float:
    """The camera-in-chain score statistic as graphcal computed it before (from the compressed systems of an
    IntrinsicsMarksTerm evaluated at the solution): the reference for the Gram-block form."""
    import gtsam

    from graphcal.budget import intrinsics_test, sandwich
    from graphcal.engine import INTRINSICS_KEY, IntrinsicsMarksTerm, IntrinsicsModel, refinable_parameters

    model = IntrinsicsModel(marks.camera, refinable_parameters(marks.camera))
    term = IntrinsicsMarksTerm(model, marks.middles, marks.points_cal, marks.pixels, marks.pixel_sigma,
                               marks.point_weights)  # fmt: skip
    term.bind(solution.unknowns)
    values = gtsam.Values(solution.values)
    values.insert(INTRINSICS_KEY, np.zeros(model.dim))
    term.evaluate(values, jacobians=True)
    batch = term.batch
    n, k = fit.params.shape[2], model.dim
    pose, params = batch.compressed_systems()
    gradient = np.einsum("mki,mk->i", params, batch.b)
    gradient[:n] = 0.0  # (no image screened: the poses' pull is the whole objective's, zero at the fit)
    other = np.zeros((n + k, n + k))
    other[:n, :n] = fit.information - fit.marks_information
    h, meat = sandwich(pose, params, fit.systems.robot_map, assessment.rot_var, assessment.trans_var,
                       assessment.pixel_var, other, fit.pose_group)  # fmt: skip
    return intrinsics_test(gradient, h, meat, k).statistic


@pytest.mark.parametrize("name", ["rct_test_set_10x10_eye_in_hand", "visp_tutorial_eye_in_hand_2022"])
def test_the_score_test_from_gram_blocks_matches_the_compressed_systems(data_dir, name, monkeypatch):
    """The camera-in-chain statistic from the Gram matrices' blocks against the former compressed-system form:
    within 1e-5 relative (measured: 9e-7 at most on ten sets and synthetic scenes; the compressed form's symmetric
    root, which clips an image's negative rounding eigenvalues, is the less accurate one: the Gram form moves by
    1e-10 under 1e-14 perturbations of the Gram matrices)."""
    from graphcal import model_choice

    seen = []
    original = model_choice.intrinsics_tests

    def recorded(marks, solution, fit, assessment):
        got = original(marks, solution, fit, assessment)
        if not assessment.screened:
            seen.append((got[1].statistic, _compressed_score_statistic(marks, solution, fit, assessment)))
        return got

    monkeypatch.setattr(model_choice, "intrinsics_tests", recorded)
    import graphcal.calibration

    monkeypatch.setattr(graphcal.calibration, "intrinsics_tests", recorded)
    _camera_alone(real_problem(data_dir, name))
    assert seen
    for gram_form, compressed_form in seen:
        assert abs(gram_form - compressed_form) <= 1e-5 * abs(compressed_form), (gram_form, compressed_form)


def test_an_own_fit_that_leaves_its_plate_pose_undetermined_is_eliminated_by_least_squares():
    """Gram matrices whose plate-pose block is singular in one image (an own fit gone astray: its marks behind
    the camera contribute no rows): the camera's normal equations with the pose eliminated by the pseudo-inverse,
    against the same elimination computed image by image from the rows (within 1e-9 relative)."""
    from graphcal.model_choice import _camera_normals

    rng = np.random.default_rng(5)
    rows = rng.normal(size=(4, 6 + 3 + 1, 40))
    rows[2, 4:6] = 0.0  # image 2: two plate-pose columns without any row
    gram = rows @ rows.transpose(0, 2, 1)
    h, g, floor = _camera_normals(gram)
    for i in range(4):
        pose, camera, residual = rows[i, :6].T, rows[i, 6:9].T, rows[i, 9]
        project = np.eye(40) - pose @ np.linalg.pinv(pose)  # onto what the plate pose cannot explain
        assert np.allclose(h[i], camera.T @ project @ camera, rtol=1e-9, atol=1e-9 * np.abs(h[i]).max())
        assert np.allclose(g[i], camera.T @ project @ residual, rtol=1e-9, atol=1e-9 * np.abs(g[i]).max())
        assert abs(floor[i] - residual @ project @ residual) <= 1e-9 * floor[i]
