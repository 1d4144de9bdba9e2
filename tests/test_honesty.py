"""Honest uncertainty (issue 13): short versions of bench/honesty.py's simulations, against the ground truth.

Every trial is a ``graphcal.synthetic.make_scene`` (default division camera, 7 x 7 plate, 15 images, 0.2 px pixel
noise; moving and stationary camera), calibrated with the defaults (no ``pixel_sigma`` declared). The error of the
estimate is measured against the scene's true poses; NEES = e^T P^-1 e over the 12 pose parameters,
``e = [Log(Z_true^-1 Z), Log(X_true^-1 X)]`` (plate pose first, gtsam's right perturbation, the order of
``Result.covariance.tangent``), P = ``result.covariance.tangent[:12, :12]``.

The bands. For an honest covariance NEES ~ chi-square(12); the mean of n = 30 independent draws has the standard
error sqrt(24 / 30) = 0.89 and its 99.9 % range is [9.3, 15.2] (chi-square(360) / 30). The bench's targets
([10.8, 13.2] etc. at 200 trials) are about +-1.5 standard errors at 30 trials, too tight for a test that must not
fail by chance, so the tests use that 99.9 % range, widened a little where the budget's own estimate adds spread
(per-image error and camera parameters estimated from 15 images): a regression to the pixel-only covariance
under robot noise (mean NEES in the hundreds) or to one variance factor for every component (about 170) fails by
far. The median of 30 chi-square(12) draws has a standard error of about 1.1 (1 / (2 f(m) sqrt(n)), f the density
at the median 11.3): band [7.5, 15.5]. Seeds are fixed: the tests are deterministic.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest
from _scenes import exp_so3, pose_errors

from graphcal.calibration import calibrate
from graphcal.problem import HandEyeProblem
from graphcal.synthetic import default_camera, make_scene

TRIALS = 30
IMAGES = 15
PIXEL_NOISE = 0.2
SEED = 1300

#: Mean NEES band of an honest covariance over 30 trials (99.9 % range of chi-square(360) / 30, rounded out).
MEAN_BAND = (9.0, 15.5)
#: The same where the budget's components are estimated from the 15 images (robot noise, camera priors).
MEAN_BAND_ESTIMATED = (9.0, 16.0)
#: Median NEES band over 30 trials (chi-square(12) median 11.3 +- about 3.5 standard errors).
MEDIAN_BAND = (7.5, 15.5)

ROBOT_ROT = math.radians(0.05)  # per axis, tool frame
ROBOT_TRANS = 0.5e-3
FOCUS_REL = 0.003  # 0.3 % of the focal length, 1 sigma
CENTRE_PX = 2.0  # principal point, px, 1 sigma


def _nees(result, truth: dict) -> float:
    x_name, z_name = result.unknown_names
    e = np.concatenate(
        [
            gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(truth[z_name]) @ result.poses[z_name])),
            gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(truth[x_name]) @ result.poses[x_name])),
        ]
    )
    return float(e @ np.linalg.solve(result.covariance.tangent[:12, :12], e))


def _camera_error(result, truth: dict) -> tuple[float, float]:
    """(rotation rad, translation m) of the camera pose against the truth."""
    name = result.unknown_names[0]
    return pose_errors(result.poses[name], truth[name])


def _scene(setup: str, trial: int):
    # Other seeds for the stationary camera: with the same views and noise the two setups are the same estimation
    # problem up to a fixed change of variables (make_scene derives the robot poses from the views), and NEES is
    # invariant under it; only the robot noise of (b) acts differently.
    seed = SEED + trial + (0 if setup == "moving" else 500)
    return make_scene(setup, num_images=IMAGES, pixel_noise=PIXEL_NOISE, seed=seed)


def _noisy_robot(problem: HandEyeProblem, rng) -> HandEyeProblem:
    """Each reported robot pose the true one times a per-axis rotation and translation in the tool frame."""
    robot = problem.base_H_tool.copy()
    for h in robot:
        h[:3, 3] += h[:3, :3] @ rng.normal(0.0, ROBOT_TRANS, 3)
        h[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0.0, ROBOT_ROT, 3))
    return HandEyeProblem(problem.setup, problem.camera, problem.observations, robot)


def _wrong_camera(problem: HandEyeProblem, rng) -> HandEyeProblem:
    """The problem with a camera off by a draw of the focal length (0.3 %) and principal point (2 px) errors."""
    true = default_camera()
    z = rng.normal(size=3)
    wrong = true.with_parameters(
        focus=true.focus * (1 + FOCUS_REL * z[0]), cx=true.cx + CENTRE_PX * z[1], cy=true.cy + CENTRE_PX * z[2]
    )
    return HandEyeProblem(problem.setup, wrong, problem.observations, problem.base_H_tool)


def _sigmas() -> dict:
    return {"focus": FOCUS_REL * default_camera().focus, "cx": CENTRE_PX, "cy": CENTRE_PX}


def _inside(value: float, band) -> bool:
    return band[0] <= value <= band[1]


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_pixel_noise_only_default_covariance_is_honest(setup):
    """(a) Pixel noise only: the default's mean NEES is chi-square(12)'s, its errors are the exact model's, and the
    per-image test rarely fires (nominal 1 %: more than 3 alarms in 30 trials has a probability of 2e-4)."""
    nees, default_err, exact_err, alarms = [], [], [], 0
    for trial in range(TRIALS):
        scene = _scene(setup, trial)
        default = calibrate(scene.problem)
        exact = calibrate(scene.problem, model="pixel-noise")
        nees.append(_nees(default, scene.truth))
        default_err.append(_camera_error(default, scene.truth))
        exact_err.append(_camera_error(exact, scene.truth))
        alarms += next(t for t in default.error_budget.tests if t.component == "per_image").present
    mean = float(np.mean(nees))
    assert _inside(mean, MEAN_BAND), (mean, nees)
    assert alarms <= 3, alarms
    ratio = np.mean(default_err, axis=0) / np.mean(exact_err, axis=0)
    assert np.all(ratio <= 1.05), ratio


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_robot_noise_default_covariance_is_honest(setup):
    """(b) Robot pose noise 0.5 mm / 0.05 deg per axis, pixel sigma not declared: the default's mean and median
    NEES are chi-square(12)'s, while the exact-robot model's pixel-only covariance is far too small (so the data
    do show the robot noise); the default's errors are no larger than the exact model's (the per-image model keeps
    its estimate; a spurious camera refinement would change it)."""
    rng = np.random.default_rng(SEED)
    nees, nees_exact, default_err, exact_err = [], [], [], []
    for trial in range(TRIALS):
        scene = _scene(setup, trial)
        problem = _noisy_robot(scene.problem, rng)
        default = calibrate(problem)
        exact = calibrate(problem, model="pixel-noise")
        nees.append(_nees(default, scene.truth))
        nees_exact.append(_nees(exact, scene.truth))
        default_err.append(_camera_error(default, scene.truth))
        exact_err.append(_camera_error(exact, scene.truth))
    mean, median = float(np.mean(nees)), float(np.median(nees))
    assert _inside(mean, MEAN_BAND_ESTIMATED), (mean, nees)
    assert _inside(median, MEDIAN_BAND), (median, nees)
    assert np.mean(nees_exact) > 50.0, np.mean(nees_exact)
    ratio = np.mean(default_err, axis=0) / np.mean(exact_err, axis=0)
    assert np.all(ratio <= 1.05), ratio


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_intrinsics_error_with_its_sigmas_default_covariance_is_honest(setup):
    """(c1) The camera off by a draw of its prior (focus 0.3 %, principal point 2 px), those sigmas supplied: the
    refined camera's uncertainty is in the covariance, mean NEES chi-square(12)'s."""
    rng = np.random.default_rng(SEED + 1)
    nees = []
    for trial in range(TRIALS):
        scene = _scene(setup, trial)
        result = calibrate(_wrong_camera(scene.problem, rng), intrinsics_sigmas=_sigmas())
        assert result.model.startswith("intrinsics"), result.model
        nees.append(_nees(result, scene.truth))
    mean = float(np.mean(nees))
    assert _inside(mean, MEAN_BAND_ESTIMATED), (mean, nees)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_intrinsics_error_without_sigmas_is_named_dominant(setup):
    """(c2) The same wrong camera without sigmas: the default finds the camera's error and names it dominant in
    most trials (the issue's target is 80 % at 200 trials; at least 20 of 30 here, two thirds: a detection rate of
    exactly 80 % gives fewer with a probability of 2.6 %). Some principal-point errors are invisible to hand-eye
    data (a shift the camera's rotation absorbs): those trials are not asserted on (bench/honesty.py reports their
    NEES)."""
    rng = np.random.default_rng(SEED + 1)
    dominant = 0
    for trial in range(TRIALS):
        scene = _scene(setup, trial)
        result = calibrate(_wrong_camera(scene.problem, rng))
        dominant += result.error_budget.dominant == "intrinsics"
    assert dominant >= 20, dominant
