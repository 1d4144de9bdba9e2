"""Camera intrinsics refined in the graph."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import perspective_cameras, pose_errors

from graphcal.calibration import calibrate
from graphcal.engine import refinable_parameters
from graphcal.errors import InputError
from graphcal.problem import HandEyeProblem, PoseObservation
from graphcal.synthetic import make_scene
from graphcal.validation import leave_one_out


def _wrong_camera_problem(scene, changes):
    wrong = scene.problem.camera.with_parameters(**changes)
    return HandEyeProblem(scene.problem.setup, wrong, scene.problem.observations, scene.problem.base_H_tool)


def test_refined_intrinsics_land_within_four_sigma_of_the_truth():
    scene = make_scene("moving", num_images=20, pixel_noise=0.2, seed=3)
    truth = scene.problem.camera.parameters()
    problem = _wrong_camera_problem(scene, {"focus": 0.01212, "kappa": -500.0, "cx": 645.0})
    result = calibrate(problem, pixel_sigma=0.2, refine_intrinsics=True)
    info = result.refined_intrinsics
    for name in info.names:
        assert abs(info.refined[name] - truth[name]) < 4 * info.standard_deviations[name], name
    assert result.camera.focus == info.refined["focus"]
    for n in scene.truth:
        rot, trans = pose_errors(result.poses[n], scene.truth[n])
        assert np.degrees(rot) < 0.05 and trans < 0.5e-3


def test_leave_one_out_says_when_the_refinement_is_supported():
    scene = make_scene("stationary", num_images=12, pixel_noise=0.2, seed=4)
    # A focal length 2.5 % off and no distortion model: the poses absorb part of it, not all.
    wrong = _wrong_camera_problem(scene, {"focus": 0.0123, "kappa": 0.0})
    before = leave_one_out(wrong, pixel_sigma=0.2, model="pixel-noise")  # the camera held as given
    after = leave_one_out(wrong, pixel_sigma=0.2, refine_intrinsics=True)
    assert after.rms < 0.8 * before.rms  # wrong intrinsics: refining them predicts new images better
    chosen = leave_one_out(wrong, pixel_sigma=0.2)  # the default model: the data ask for the refinement
    assert chosen.rms == pytest.approx(after.rms, rel=1e-6)
    right = leave_one_out(scene.problem, pixel_sigma=0.2, model="pixel-noise")
    right_refined = leave_one_out(scene.problem, pixel_sigma=0.2, refine_intrinsics=True)
    assert right_refined.rms < 1.05 * right.rms  # right intrinsics: refining them costs (almost) nothing
    assert after.rms < 1.05 * right.rms  # and the refined wrong camera predicts as well as the right one


def test_priors_from_a_previous_calibration_hold_the_parameters():
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=5)
    problem = _wrong_camera_problem(scene, {"cx": 645.0})
    held = calibrate(
        problem, pixel_sigma=0.2, refine_intrinsics=["cx", "cy"], intrinsics_sigmas={"cx": 1e-6, "cy": 1e-6}
    )
    assert abs(held.refined_intrinsics.refined["cx"] - 645.0) < 1e-4
    free = calibrate(problem, pixel_sigma=0.2, refine_intrinsics=["cx", "cy"])
    assert abs(free.refined_intrinsics.refined["cx"] - 641.3) < 4 * free.refined_intrinsics.standard_deviations["cx"]


@pytest.mark.parametrize(
    "model, names", [("polynomial", ("focus", "k1", "cx", "cy")), ("pinhole", ("fx", "fy", "cx", "cy", "k1"))]
)
def test_every_model_can_be_refined(model, names):
    camera = perspective_cameras()[model]
    assert set(names) <= set(refinable_parameters(camera))
    scene = make_scene("moving", camera=camera, num_images=12, pixel_noise=0.0, seed=6)
    changes = {n: camera.parameters()[n] * 1.002 for n in names}
    result = calibrate(_wrong_camera_problem(scene, changes), start=scene.truth, refine_intrinsics=names)
    assert result.rms_pixels < 1e-6
    for name in names:
        true = camera.parameters()[name]
        assert abs(result.refined_intrinsics.refined[name] - true) < 1e-7 * abs(true), name


def test_bad_refinement_requests():
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match="refine_intrinsics"):
        calibrate(scene.problem, refine_intrinsics=["sx"])
    with pytest.raises(InputError, match="intrinsics_sigmas"):
        calibrate(scene.problem, refine_intrinsics=["cx"], intrinsics_sigmas={"cy": 1.0})
    with pytest.raises(InputError, match="refine_intrinsics"):
        calibrate(scene.problem, refine_intrinsics=True, robot_noise=(1e-3, 1e-3))
    poses = HandEyeProblem("moving", None, [PoseObservation(c) for c in scene.cam_H_cal], scene.problem.base_H_tool)
    with pytest.raises(InputError, match="camera"):
        calibrate(poses, refine_intrinsics=True)
