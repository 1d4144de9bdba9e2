"""The plate-scale check (graphcal.plate_scale) against synthetic truth: a plate declared off by a known factor
is named, with the true scale within the stated sigmas; healthy scenes are not; re-fitting with the measured scale
gives the true poses; scaling the robot's translations instead gives the same scale.

Scenes: graphcal.synthetic.make_scene, 20 images, 0.2 px pixel noise (bench/plate_scale.py has the statistics).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from graphcal import HandEyeProblem, Observation, calibrate
from graphcal.plate_scale import MIN_DEVIATION, SIGNIFICANCE
from graphcal.synthetic import make_scene
from graphcal.transforms import exp_se3


def _problem(setup: str, factor: float, seed: int, robot=(0.0, 0.0)) -> tuple[HandEyeProblem, dict]:
    """The scene with the plate declared at ``factor`` times its true size and robot-pose errors ``robot`` (deg,
    m per axis) on the given poses; (problem, truth)."""
    scene = make_scene(setup, num_images=20, seed=seed, pixel_noise=0.2)
    poses = np.asarray(scene.problem.base_H_tool)
    if robot[0] > 0:
        rng = np.random.default_rng(100 + seed)
        m = len(poses)
        xi = np.concatenate([rng.normal(0, math.radians(robot[0]), (m, 3)), rng.normal(0, robot[1], (m, 3))], 1)
        poses = poses @ exp_se3(xi)
    obs = [Observation(o.points_cal * factor, o.pixels) for o in scene.problem.observations]
    return HandEyeProblem(setup, scene.problem.camera, obs, poses), scene.truth


def _calibrate(problem, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate(problem, **kw)


def _named(result):
    found = [d for d in result.diagnostics if d.code == "plate-scale"]
    return found[0] if found else None


def _camera_error(result, truth) -> float:
    name = result.unknown_names[0]
    return float(np.linalg.norm(result.poses[name][:3, 3] - truth[name][:3, 3]))


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("factor", [0.99, 0.98])
def test_a_scaled_plate_is_named_with_the_true_scale(setup, factor):
    problem, _ = _problem(setup, factor, seed=4)
    result = _calibrate(problem)
    named = _named(result)
    assert named is not None, [d.code for d in result.diagnostics]
    scale, sigma = named.parameters["scale"], named.parameters["sigma"]
    # The truth: the plate is 1 / factor of its declared size. The bench finds it within 2 sigma in 17-20 of 20
    # scenes at 1-2 %: 3 sigma here.
    assert abs(scale - 1 / factor) < 3 * sigma, (scale, sigma)
    assert named.parameters["z"] > SIGNIFICANCE and abs(scale - 1) > MIN_DEVIATION
    for phrase in ("square size / the target file", "robot's translation unit/scale"):
        assert phrase in named.message
    # The verdict follows the bias: untrusted exactly when the correction moves a pose by more than 2 sigma.
    assert (named.severity == "error") == (named.parameters["bias"] > 2.0)
    assert result.trusted == (named.severity != "error")


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("robot", [(0.0, 0.0), (0.02, 0.2e-3), (0.05, 0.5e-3)])
def test_a_healthy_scene_is_not_named(setup, robot):
    for seed in range(3):
        problem, _ = _problem(setup, 1.0, seed, robot)
        result = _calibrate(problem)
        assert _named(result) is None, (seed, _named(result).message)


def test_the_measured_scale_gives_the_true_poses():
    problem, truth = _problem("moving", 0.98, seed=4)
    result = _calibrate(problem)
    named = _named(result)
    scale = named.parameters["scale"]
    fixed = HandEyeProblem("moving", problem.camera, [Observation(o.points_cal * scale, o.pixels) for o in
                                                      problem.observations], problem.base_H_tool)  # fmt: skip
    again = _calibrate(fixed)
    before, after = _camera_error(result, truth), _camera_error(again, truth)
    assert after < 0.2 * before, (before, after)
    assert _named(again) is None
    # The predicted move of the camera pose (linearised) against the re-fit's: within 30 % (measured: 5-15 %).
    name = result.unknown_names[0]
    moved = 1000 * np.linalg.norm(again.poses[name][:3, 3] - result.poses[name][:3, 3])
    assert named.parameters["camera_mm"] == pytest.approx(moved, rel=0.3)


def test_robot_translations_scaled_instead_give_the_same_scale():
    """A plate declared at 0.98 of its size (true scale s = 1 / 0.98) is the same chain as the true plate with the
    robot's translations x 1 / 0.98 (too large): the same scale is named."""
    problem, _ = _problem("moving", 0.98, seed=4)
    plate = _named(_calibrate(problem)).parameters["scale"]
    right, _ = _problem("moving", 1.0, seed=4)
    poses = np.array(right.base_H_tool)
    poses[:, :3, 3] /= 0.98
    robot = _named(_calibrate(HandEyeProblem("moving", right.camera, right.observations, poses)))
    assert robot is not None
    # Not the same fit (the base frame's origin scales too), so the scales agree to the estimate's sigma.
    assert abs(robot.parameters["scale"] - plate) < 2 * robot.parameters["sigma"]


def test_pixel_noise_model_names_one_percent():
    """With model='pixel-noise' (the trial's case: 3.41 mm off against a 0.05 mm sigma, no diagnostic) 1 % is named,
    and the one-step estimate falls within 10 % of the deviation (its linearisation, bench: 4-7 %)."""
    problem, _ = _problem("stationary", 0.99, seed=4)
    named = _named(_calibrate(problem, model="pixel-noise"))
    assert named is not None and named.severity == "error"
    assert abs(named.parameters["scale"] - 1 / 0.99) < 0.1 * (1 / 0.99 - 1)


def test_a_telecentric_camera_is_not_checked():
    """Its images do not determine their plate poses (no depth): the check does not apply, and says nothing."""
    from graphcal.cameras import TelecentricDivisionCamera

    camera = TelecentricDivisionCamera(
        magnification=0.05, kappa=-100.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    scene = make_scene("moving", camera=camera, num_images=12, pixel_noise=0.2, seed=5, max_tilt_deg=30)
    result = _calibrate(scene.problem, start=dict(scene.truth), hold={"cam_H_tool": ["tz"]})
    assert not [d for d in result.diagnostics if d.code.startswith("plate-scale")]


def test_swapped_images_are_not_blamed_on_the_plate():
    # Two swapped images (a gross error of their own) pulled the chain's scale: a trial saw "the plate is 2.7e+02 %
    # larger than declared", an error sending the user to measure the plate. The scale is not judged then; the
    # images' own error names them, and the error model's lines say the budget was judged without them.
    from graphcal.report.error_model import error_model_lines

    problem, _ = _problem("moving", 1.0, seed=4)
    obs = list(problem.observations)
    obs[3], obs[7] = obs[7], obs[3]
    swapped = HandEyeProblem("moving", problem.camera, obs, problem.base_H_tool)
    result = _calibrate(swapped)
    gross = [d for d in result.diagnostics if d.code == "image-outside-budget" and d.severity == "error"]
    assert gross and set(gross[0].images) == {3, 7}
    assert _named(result) is None and not result.trusted
    lines = error_model_lines(result)
    assert any("the budget was judged without 2 images far outside it (named below)" in line for line in lines), lines
    # The same plate, declared 2 % small, with the images in order: named (the check still runs where it applies).
    scaled, _ = _problem("moving", 0.98, seed=4)
    assert _named(_calibrate(scaled)) is not None
