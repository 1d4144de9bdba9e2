"""Several cameras solved jointly through the extension API."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import exp_so3, log_so3, perturb, pose_errors

from graphcal.calibration import calibrate
from graphcal.errors import InputError
from graphcal.extensions import AdditionalCamera
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import default_camera, make_scene


def two_camera_scene(seed: int, sigma: float = 0.3):
    """A moving stereo pair: camera 2 60 mm beside camera 1, turned 8 degrees; both see the plate."""
    scene = make_scene("moving", num_images=15, pixel_noise=sigma, seed=seed, distance=(0.3, 0.45), max_tilt_deg=25)
    cam2_H_cam1 = np.eye(4)
    cam2_H_cam1[:3, :3] = exp_so3([0.0, np.radians(8.0), 0.0])
    cam2_H_cam1[:3, 3] = [-0.06, 0.0, 0.005]
    x2 = cam2_H_cam1 @ scene.truth["cam_H_tool"]
    camera = default_camera()
    rng = np.random.default_rng(seed + 1)
    obs2 = []
    for c1, o in zip(scene.cam_H_cal, scene.problem.observations):
        c2 = cam2_H_cam1 @ c1
        p = o.points_cal @ c2[:3, :3].T + c2[:3, 3]
        uv = camera.project(p)
        inside = (uv > 5).all() and (uv[:, 0] < camera.width - 6).all() and (uv[:, 1] < camera.height - 6).all()
        obs2.append(Observation(o.points_cal, uv + rng.normal(0, sigma, uv.shape)) if inside else None)
    return scene, x2, obs2, camera


def test_two_cameras_jointly_recover_both_and_their_relative_pose():
    scene, x2, obs2, camera = two_camera_scene(seed=1, sigma=0.0)
    second = AdditionalCamera("cam2_H_tool", camera, obs2, perturb(x2, 3.0, 10.0, np.random.default_rng(2)))
    result = calibrate(scene.problem, extensions=[second])
    out = result.extensions["cam2_H_tool"]
    rot, trans = pose_errors(out["pose"], x2)
    assert rot < 1e-8 and trans < 1e-8
    expected = scene.truth["cam_H_tool"] @ np.linalg.inv(x2)
    rot, trans = pose_errors(out["cam1_H_cam2"], expected)
    assert rot < 1e-8 and trans < 1e-8
    assert sum(o is not None for o in obs2) >= 8 and out["rms_pixels"] < 1e-6


def test_joint_is_at_least_as_accurate_and_the_relative_covariance_is_honest():
    nees, joint_err, alone_err = [], [], []
    for trial in range(20):
        sigma = 0.3
        scene, x2, obs2, camera = two_camera_scene(seed=10 + trial, sigma=sigma)
        second = AdditionalCamera("cam2_H_tool", camera, obs2, x2, pixel_sigma=sigma)
        joint = calibrate(scene.problem, pixel_sigma=sigma, extensions=[second])
        out = joint.extensions["cam2_H_tool"]
        seen = [i for i, o in enumerate(obs2) if o is not None]
        alone2 = calibrate(
            HandEyeProblem("moving", camera, [obs2[i] for i in seen], scene.problem.base_H_tool[seen]),
            pixel_sigma=sigma,
        )
        joint_err.append(pose_errors(out["pose"], x2)[0])
        alone_err.append(pose_errors(alone2.cam_H_tool, x2)[0])
        # Adding the first camera's data can only add information about camera 2: every sigma shrinks.
        assert np.all(np.sqrt(np.diag(out["pose_covariance"])) < alone2.covariance.tangent_standard_deviations[6:])
        truth_rel = scene.truth["cam_H_tool"] @ np.linalg.inv(x2)
        d = np.linalg.inv(truth_rel) @ out["cam1_H_cam2"]
        e = np.r_[log_so3(d[:3, :3]), d[:3, 3]]
        nees.append(float(e @ np.linalg.solve(out["cam1_H_cam2_covariance"], e)))
    assert np.median(joint_err) <= np.median(alone_err)
    assert 3.5 < np.mean(nees) < 9.0, np.mean(nees)


def test_bad_additional_camera():
    scene, x2, obs2, camera = two_camera_scene(seed=1)
    with pytest.raises(InputError, match="cam2.observations"):
        calibrate(scene.problem, extensions=[AdditionalCamera("cam2", camera, obs2[:3], x2)])
    with pytest.raises(InputError, match="cam2.start"):
        AdditionalCamera("cam2", camera, obs2, np.ones((4, 4)))
    with pytest.raises(InputError, match="held parameters"):
        calibrate(
            scene.problem,
            hold={"base_H_cal": ["tz"]},
            start=scene.truth,
            extensions=[AdditionalCamera("cam2", camera, obs2, x2)],
        )


def test_additional_camera_uses_the_robot_pose_variables_under_robot_noise():
    from _scenes import exp_so3

    scene, x2, obs2, camera = two_camera_scene(seed=1, sigma=0.2)
    rng = np.random.default_rng(2)
    noisy = scene.problem.base_H_tool.copy()
    for h in noisy:
        h[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0, 1.7e-3, 3))
        h[:3, 3] += rng.normal(0, 1e-3, 3)
    problem = HandEyeProblem("moving", scene.problem.camera, scene.problem.observations, noisy)
    second = AdditionalCamera("cam2_H_tool", camera, obs2, x2, pixel_sigma=0.2)
    result = calibrate(problem, pixel_sigma=0.2, robot_noise=(1.7e-3, 1e-3), extensions=[second])
    # Both cameras are explained to their noise level by the same corrected robot poses.
    assert result.rms_pixels < 0.35 and result.extensions["cam2_H_tool"]["rms_pixels"] < 0.35


def test_a_fixed_second_camera_has_no_constant_relative_pose():
    scene, x2, obs2, camera = two_camera_scene(seed=1, sigma=0.0)
    # A camera fixed in the cell watching the fixed plate: cam2_H_cal_i = cam2_H_base base_H_cal for every image.
    cam2_H_base = x2 @ np.linalg.inv(scene.problem.base_H_tool[0])
    fixed_obs = []
    for o in scene.problem.observations:
        c2 = cam2_H_base @ scene.truth["base_H_cal"]
        fixed_obs.append(Observation(o.points_cal, camera.project(o.points_cal @ c2[:3, :3].T + c2[:3, 3])))
    fixed = AdditionalCamera(
        "cam2_H_base",
        camera,
        fixed_obs,
        perturb(cam2_H_base, 2.0, 5.0, np.random.default_rng(3)),
        moves_with_first=False,
    )
    out = calibrate(scene.problem, extensions=[fixed]).extensions["cam2_H_base"]
    rot, trans = pose_errors(out["pose"], cam2_H_base)
    assert rot < 1e-8 and trans < 1e-8
    assert out["cam1_H_cam2"] is None and out["cam1_H_cam2_covariance"] is None
