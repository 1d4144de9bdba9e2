"""The plate pose work's shortcuts (issue 17, branch s10-pnpscreen) against the computations they replace.

* ``graphcal.transforms.exp_se3`` computes its coefficients in one array and both series matrices in one product
  each: bit for bit the former code (kept here as the reference), from tiny twists (the series) to several radians,
  mixed, and through NaN.
* The gross-mark screen's fits hand the normal matrices their last steps formed to the deleted residuals
  (``_ImageFits._deleted``) instead of forming them again: bit for bit those formed from the Jacobian, with every
  mark in the fit and with gross marks left out (weights 0/1), also for the fits stopped by the iteration cap.
* ``ChainBatch.own_fits`` takes a converged fit's floor from its last linearisation (the sum before the last step
  less what the step explains) instead of evaluating the marks again at the new poses: within 1e-12 relative of a
  fresh evaluation at the returned poses (the sums' own rounding at two poses 1e-14 apart is 1e-14; measured
  7e-14 of main's floor, whose last evaluation sits 4e-14 further along), the poses bit for bit main's.
* ``left_perturbation_rows`` forms both pixel coordinates' cross products in one product each: bit for bit.
* The ideal coordinates of images with equal mark counts are split by one reshape: the same arrays as
  ``np.split``'s.
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem, screen_starts, solution_batch

from graphcal import PinholeCamera
from graphcal.gross_marks import _image_fits
from graphcal.initialize import _ideal_coordinates
from graphcal.problem import Observation
from graphcal.synthetic import make_scene
from graphcal.transforms import exp_se3

_SKEW_ENTRIES = np.array([1, 2, 3, 5, 6, 7])
_SKEW_COMPONENTS = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGNS = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])


def _former_exp_se3(xi: np.ndarray) -> np.ndarray:
    """graphcal.transforms.exp_se3 as it was at 7595cf5."""
    w, v = xi[:, :3], xi[:, 3:]
    m = len(xi)
    th2 = np.einsum("mi,mi->m", w, w)
    small = th2 < 1e-10
    any_small = bool(small.any())
    if any_small and bool(small.all()):
        a, b, c = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    else:
        th2_safe = np.where(small, 1.0, th2) if any_small else th2
        th = np.sqrt(th2_safe)
        sin = np.sin(th)
        a, b, c = sin / th, (1.0 - np.cos(th)) / th2_safe, (th - sin) / (th2_safe * th)
        if any_small:
            a = np.where(small, 1.0 - th2 / 6.0, a)
            b = np.where(small, 0.5 - th2 / 24.0, b)
            c = np.where(small, 1.0 / 6.0 - th2 / 120.0, c)
    a, b, c = a[:, None, None], b[:, None, None], c[:, None, None]
    skew = np.zeros((m, 3, 3))
    skew.reshape(m, 9)[:, _SKEW_ENTRIES] = w[:, _SKEW_COMPONENTS] * _SKEW_SIGNS
    skew2 = skew @ skew
    out = np.zeros((m, 4, 4))
    out[:, :3, :3] = np.eye(3) + a * skew + b * skew2
    out[:, :3, 3] = ((np.eye(3) + b * skew + c * skew2) @ v[:, :, None])[:, :, 0]
    out[:, 3, 3] = 1.0
    return out


def test_the_se3_exponential_is_the_former_code_bit_for_bit():
    rng = np.random.default_rng(4)
    for scale in (3.0, 1.0, 1e-2, 1e-4, 1e-5, 1e-6, 1e-9, 1e-12, 0.0):
        for m in (0, 1, 2, 20, 300):
            xi = rng.normal(size=(m, 6)) * scale
            assert exp_se3(xi).tobytes() == _former_exp_se3(xi).tobytes(), (scale, m)
    mixed = rng.normal(size=(60, 6))
    mixed[::3] *= 1e-7  # (both branches in one call)
    mixed[1::7] = 0.0
    assert exp_se3(mixed).tobytes() == _former_exp_se3(mixed).tobytes()
    mixed[4, 2] = np.nan
    got, former = exp_se3(mixed), _former_exp_se3(mixed)
    assert np.array_equal(got, former, equal_nan=True) and np.isnan(got[4]).any() and np.isfinite(got[5]).all()


def _scene(setup: str, distorted: bool, seed: int, gross: bool):
    camera = None
    if distorted:
        k = np.array([[1200.0, 0.0, 640.0], [0.0, 1180.0, 512.0], [0.0, 0.0, 1.0]])
        camera = PinholeCamera(k, np.array([-0.12, 0.05, 4e-4, -3e-4, 0.0]), 1280, 1024)
    problem = make_scene(setup, camera=camera, num_images=10, seed=seed).problem
    obs = list(problem.observations)
    if gross:  # two images with gross marks (the weighted fits), one of them with fewer marks (padding)
        for image, marks in ((2, (3, 17)), (6, (30,))):
            pixels = obs[image].pixels.copy()
            pixels[list(marks)] += 40.0
            obs[image] = Observation(obs[image].points_cal, pixels)
        obs[6] = Observation(obs[6].points_cal[:40].copy(), obs[6].pixels[:40].copy())
    return problem.camera, obs


@pytest.mark.parametrize(("setup", "distorted", "gross"), [("moving", False, False), ("stationary", True, True)])
def test_the_deleted_residuals_from_the_fits_normal_matrices_are_those_formed_again(setup, distorted, gross):
    camera, obs = _scene(setup, distorted, seed=5, gross=gross)
    tested, fits = _image_fits(camera, range(len(obs)), [o.points_cal for o in obs], [o.pixels for o in obs])
    rows = np.arange(len(tested))
    for cap in (True, False):  # (a fit stopped by the iteration cap is linearised again: its normals too)
        start = fits.pose.copy()
        if cap:  # far from the minimum: more steps than the cap
            start[:, :3, 3] *= 1.05
        active = fits.mask.copy()
        if gross:
            active[:, 3] = False  # (some marks out: the weighted products)
        fits.active = active
        normal = np.full((len(rows), 6, 6), np.nan)
        pose, residuals, jacobian = fits._solve(rows, active, start, normals=normal)
        fits._deleted(rows, residuals, jacobian, normal)
        handed = fits.deleted.copy()
        fits._deleted(rows, residuals, jacobian)
        assert handed.tobytes() == fits.deleted.tobytes(), cap


@pytest.mark.parametrize("name", ["pinhole", "visp_tutorial_eye_in_hand_2022", "rct_test_set_charuco_static_camera"])
def test_the_own_fits_floor_is_a_fresh_evaluations(data_dir, name):
    from graphcal import calibrate

    if name == "pinhole":
        k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
        problem = make_scene("moving", camera=PinholeCamera(k, np.zeros(5), 1280, 1024), num_images=20, seed=11).problem
    else:
        problem = real_problem(data_dir, name)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(problem)
    batch, x, z = solution_batch(problem, result)
    for start in (screen_starts(problem), None):  # (from the screen's poses, and from the chain)
        poses, floor = batch.own_fits(x, z, start=start)
        batch.evaluate_at_poses(poses)
        fresh = batch.sq_norms
        assert np.all(np.abs(floor - fresh) <= 1e-12 * fresh), np.abs(floor - fresh).max() / fresh.max()


def test_ideal_coordinates_split_by_one_reshape_are_np_splits():
    camera, obs = _scene("moving", True, seed=2, gross=False)
    pixels = [o.pixels for o in obs]
    got = _ideal_coordinates(camera, pixels)
    _, directions = camera.line_of_sight(np.concatenate(pixels))
    ideal = directions[:, :2] / directions[:, 2:3]
    former = np.split(ideal, np.cumsum([len(p) for p in pixels])[:-1])
    assert len(got) == len(former) and all(a.tobytes() == b.tobytes() for a, b in zip(got, former))
    uneven = pixels[:3] + [pixels[3][:20]]  # (unequal counts: np.split itself)
    assert [len(a) for a in _ideal_coordinates(camera, uneven)] == [49, 49, 49, 20]


def test_the_left_perturbation_rows_are_the_former_codes_bit_for_bit():
    """Both pixel coordinates' cross products in one product each (graphcal.transforms.left_perturbation_rows), as
    the former loop over the two computed them."""
    from graphcal.transforms import left_perturbation_rows

    rng = np.random.default_rng(8)
    x, y, z = rng.normal(size=(3, 500))
    jacobian = rng.normal(size=(6, 500))
    former = np.empty((2, 6, 500))
    for k in (0, 1):
        a0, a1, a2 = jacobian[3 * k], jacobian[3 * k + 1], jacobian[3 * k + 2]
        np.subtract(y * a2, z * a1, out=former[k, 0])
        np.subtract(z * a0, x * a2, out=former[k, 1])
        np.subtract(x * a1, y * a0, out=former[k, 2])
        former[k, 3:] = jacobian[3 * k : 3 * k + 3]
    assert left_perturbation_rows(x, y, z, jacobian).tobytes() == former.tobytes()


@pytest.mark.parametrize("count", [5, 6, 7])
def test_an_image_whose_marks_lie_in_one_line_is_named_not_an_opencv_error(count):
    """Marks in one row of the plate: with five IPPE finds no pose and OpenCV's iterative PnP refuses fewer than six
    (it raised cv2.error through calibrate()); with six or seven OpenCV returned a wrong pose, which the chain test
    then blamed on the image's robot pose (a review). An InputError naming the problem's image, whatever the count."""
    from dataclasses import replace

    from graphcal import calibrate
    from graphcal.errors import InputError

    problem = make_scene("moving", num_images=10, seed=4).problem
    obs = list(problem.observations)
    points = obs[3].points_cal
    row = np.flatnonzero(np.isclose(points[:, 1], points[0, 1]))[:count]  # one row of the plate
    assert len(row) == count
    obs[3] = Observation(points[row].copy(), obs[3].pixels[row].copy())
    with pytest.raises(InputError, match=rf"observations\[3\]: this image's {count} marks lie on one line"):
        calibrate(replace(problem, observations=tuple(obs)))
