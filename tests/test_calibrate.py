"""The Pythonic API: truth recovery, held parameters, start values, reentrancy, bad input."""

from __future__ import annotations

import threading

import _bounds as bounds
import numpy as np
import pytest
from _scenes import perspective_cameras, perturb, pose_errors, tangent_error

from graphcal.calibration import calibrate, start_values
from graphcal.cameras import TelecentricDivisionCamera
from graphcal.errors import InputError, ProjectionError
from graphcal.initialize import complete_start
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import halcon_plate_points, make_scene

SETUPS = ("moving", "stationary")


def _start(scene, deg=10.0, mm=50.0, seed=7):
    rng = np.random.default_rng(seed)
    return {name: perturb(h, deg, mm, rng) for name, h in scene.truth.items()}


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("model", ["division", "polynomial", "pinhole"])
def test_zero_noise_recovers_truth(setup, model):
    scene = make_scene(setup, camera=perspective_cameras()[model], num_images=12, pixel_noise=0.0, seed=3)
    result = calibrate(scene.problem, start=_start(scene))
    assert result.converged
    for name, truth in scene.truth.items():
        rot, trans = pose_errors(result.poses[name], truth)
        assert rot < 1e-8, (name, rot)
        assert trans < 1e-8, (name, trans)
    assert result.rms_pixels < 1e-6


@pytest.mark.parametrize("setup", SETUPS)
def test_noisy_data_within_four_sigma(setup):
    sigma = 0.3
    scene = make_scene(setup, num_images=15, pixel_noise=sigma, seed=11)
    result = calibrate(scene.problem, start=_start(scene), pixel_sigma=sigma)
    # The information matrix of the whitened residuals, inverted, is the covariance in the tangent space.
    cov = np.linalg.inv(result.information)
    x_name, z_name = scene.problem.unknown_names
    err = np.r_[
        tangent_error(result.poses[x_name], scene.truth[x_name]),
        tangent_error(result.poses[z_name], scene.truth[z_name]),
    ]
    z_scores = err / np.sqrt(np.diag(cov))
    assert np.all(np.abs(z_scores) < 4.0), z_scores
    # The final RMS is the noise level (2-D residual RMS = sqrt(2) sigma).
    assert 0.8 * np.sqrt(2) * sigma < result.rms_pixels < 1.2 * np.sqrt(2) * sigma


def test_telecentric_with_depth_held():
    camera = TelecentricDivisionCamera(
        magnification=0.05, kappa=-100.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    truth = None
    scene = make_scene("moving", camera=camera, num_images=12, pixel_noise=0.0, seed=5, max_tilt_deg=30)
    truth = scene.truth
    start = _start(scene, deg=5.0, mm=10.0)
    # The depth along the optical axis is unobservable: hold camTz (z of cam_H_tool, type 0) at its true value.
    start["cam_H_tool"][2, 3] = truth["cam_H_tool"][2, 3]
    result = calibrate(scene.problem, start=start, hold={"cam_H_tool": ["tz"]})
    assert result.poses["cam_H_tool"][2, 3] == truth["cam_H_tool"][2, 3]
    for name in truth:
        rot, trans = pose_errors(result.poses[name], truth[name])
        assert rot < 1e-8 and trans < 1e-8, (name, rot, trans)


def test_a_hold_needs_a_start_pose():
    # Held at graphcal's own closed-form estimate the parameter would be off by that estimate's error, outside every
    # sigma (the covariance leaves it out): refused. A start pose of either unknown carries a measurement.
    scene = make_scene("moving", num_images=6, seed=4)
    with pytest.raises(InputError, match=r"^hold: holds tz of 'base_H_cal' at its start value, but no start pose"):
        calibrate(scene.problem, hold={"base_H_cal": ["tz"]})
    with pytest.raises(InputError, match=r"^hold: .*start=\{'cam_H_tool': \.\.\.\}"):
        calibrate(scene.problem, start={}, hold={"cam_H_tool": "rx"})
    given = {"cam_H_tool": scene.truth["cam_H_tool"]}
    result = calibrate(scene.problem, start=given, hold={"base_H_cal": ["tz"]}, warn=False)
    assert result.held["base_H_cal"] == ("tz",) and result.converged
    with pytest.raises(InputError, match="^hold: names 'cam_H_base'"):  # a wrong name: the name check's message
        calibrate(scene.problem, hold={"cam_H_base": ["tz"]})


def test_telecentric_needs_start_values():
    camera = TelecentricDivisionCamera(
        magnification=0.05, kappa=0.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    scene = make_scene("moving", camera=camera, num_images=5, pixel_noise=0.0, seed=5)
    with pytest.raises(InputError, match="telecentric"):
        calibrate(scene.problem)


@pytest.mark.parametrize("setup", SETUPS)
def test_closed_form_start_is_close_and_calibration_without_start_agrees(setup):
    scene = make_scene(setup, num_images=15, pixel_noise=0.2, seed=21)
    starts = start_values(scene.problem)
    for name, truth in scene.truth.items():
        rot, trans = pose_errors(starts[name], truth)
        assert np.degrees(rot) < 2.0, (name, np.degrees(rot))
        assert trans < 0.020, (name, trans)
    auto = calibrate(scene.problem)
    given = calibrate(scene.problem, start=_start(scene))
    bound = bounds.converged_poses(given)  # two converged points of one minimum (tests/_bounds.py)
    for name in scene.truth:
        rot, trans = pose_errors(auto.poses[name], given.poses[name])
        assert rot < bound and trans < bound, (name, rot, trans, bound)


@pytest.mark.parametrize("setup", SETUPS)
def test_one_start_pose_completes_the_other(setup):
    scene = make_scene(setup, num_images=8, pixel_noise=0.0, seed=2)
    x_name, z_name = scene.problem.unknown_names
    x, z = complete_start(scene.problem, camera_pose=scene.truth[x_name], image=3, cam_H_cal=scene.cam_H_cal[3])
    np.testing.assert_allclose(z, scene.truth[z_name], atol=1e-12)
    x, z = complete_start(scene.problem, plate_pose=scene.truth[z_name], image=4, cam_H_cal=scene.cam_H_cal[4])
    np.testing.assert_allclose(x, scene.truth[x_name], atol=1e-12)
    # From PnP of one noise-free image, and through calibrate's start argument.
    result = calibrate(scene.problem, start={x_name: perturb(scene.truth[x_name], 3.0, 10.0, np.random.default_rng(1))})
    for name in scene.truth:
        rot, trans = pose_errors(result.poses[name], scene.truth[name])
        assert rot < 1e-8 and trans < 1e-8


@pytest.mark.parametrize("param", ["tx", "ty", "tz", "rx", "ry", "rz"])
@pytest.mark.parametrize("which", [0, 1])
def test_hold_one_parameter(param, which):
    scene = make_scene("moving", num_images=10, pixel_noise=0.0, seed=4)
    name = scene.problem.unknown_names[which]
    start = _start(scene, deg=5.0, mm=20.0)
    from graphcal.pose import matrix_to_pose_params, pose_params_to_matrix

    # Put the held parameter of the start pose at its true value (type 0 parameters).
    k = ["tx", "ty", "tz", "rx", "ry", "rz"].index(param)
    p_start = matrix_to_pose_params(start[name], 0)
    p_true = matrix_to_pose_params(scene.truth[name], 0)
    p_start[k] = p_true[k]
    start[name] = pose_params_to_matrix(p_start, 0)
    result = calibrate(scene.problem, start=start, hold={name: [param]})
    p_final = result.pose_parameters[name]
    # The start matrix's parameter (matrices are re-orthonormalised on entry, so not bit for bit: the HALCON
    # facade's tests check exactness for tuples).
    assert abs(p_final[k] - matrix_to_pose_params(start[name], 0)[k]) < 1e-12
    assert abs(p_final[k] - p_true[k]) < 1e-9
    for n in scene.truth:
        rot, trans = pose_errors(result.poses[n], scene.truth[n])
        assert rot < 1e-8 and trans < 1e-8, (n, rot, trans)


def test_cost_non_increasing_under_lm():
    scene = make_scene("stationary", num_images=15, pixel_noise=0.5, seed=8)
    result = calibrate(scene.problem, start=_start(scene, deg=20.0, mm=80.0))
    h = np.array(result.history_pixels)
    assert np.all(h[1:] <= h[:-1] * (1 + 1e-12)), h
    assert result.iterations >= 2


def test_gauss_newton_agrees_with_lm():
    scene = make_scene("moving", num_images=10, pixel_noise=0.3, seed=9)
    start = _start(scene, deg=3.0, mm=10.0)
    lm = calibrate(scene.problem, start=start)
    gn = calibrate(scene.problem, start=start, optimizer="gauss-newton")
    bound = bounds.converged_poses(lm)  # two converged points of one minimum (tests/_bounds.py)
    for name in scene.truth:
        rot, trans = pose_errors(lm.poses[name], gn.poses[name])
        assert rot < bound and trans < bound, (name, rot, trans, bound)


@pytest.mark.parametrize("setup", SETUPS)
def test_camera_to_base(setup):
    scene = make_scene(setup, num_images=8, pixel_noise=0.0, seed=12)
    result = calibrate(scene.problem, start=scene.truth)
    # A plate point seen in image 2, in the camera frame, must land where the truth puts it in the base frame.
    p_cal = np.array([0.01, -0.02, 0.0])
    p_cam = scene.cam_H_cal[2][:3, :3] @ p_cal + scene.cam_H_cal[2][:3, 3]
    if setup == "moving":
        expected = scene.truth["base_H_cal"][:3, :3] @ p_cal + scene.truth["base_H_cal"][:3, 3]
        got = result.camera_to_base(p_cam, base_H_tool=scene.problem.base_H_tool[2])
        with pytest.raises(InputError, match="base_H_tool"):
            result.camera_to_base(p_cam)
    else:
        base_H_cal = scene.problem.base_H_tool[2] @ scene.truth["tool_H_cal"]
        expected = base_H_cal[:3, :3] @ p_cal + base_H_cal[:3, 3]
        got = result.camera_to_base(p_cam)
    np.testing.assert_allclose(got, expected, atol=1e-10)


def test_two_threads_give_the_same_results_as_in_sequence():
    scenes = [make_scene(s, num_images=12, pixel_noise=0.3, seed=30 + i) for i, s in enumerate(SETUPS)]
    sequential = [calibrate(s.problem) for s in scenes]
    out = [None, None]

    def run(i):
        out[i] = calibrate(scenes[i].problem)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for seq, par in zip(sequential, out):
        for name in seq.poses:
            np.testing.assert_array_equal(seq.poses[name], par.poses[name])


def test_points_behind_camera_at_start_raise():
    scene = make_scene("moving", num_images=6, pixel_noise=0.0, seed=1)
    start = dict(scene.truth)
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    start["cam_H_tool"] = flip @ start["cam_H_tool"]
    with pytest.raises(ProjectionError, match="behind the camera"):
        calibrate(scene.problem, start=start)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"hold": {"cam_H_base": ["tz"]}}, "hold"),
        ({"hold": {"cam_H_tool": ["tz", "qq"]}}, "unknown parameters"),
        ({"optimizer": "newton"}, "optimizer"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"start": {"cam_H_base": np.eye(4)}}, "start"),
        ({"start": {"cam_H_tool": np.ones((4, 4)), "base_H_cal": np.eye(4)}}, "cam_H_tool"),
        ({"hold_pose_types": {"cam_H_tool": 7}}, "hold_pose_types"),
    ],
)
def test_bad_arguments(kwargs, match):
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match=match):
        calibrate(scene.problem, **kwargs)


def test_bad_problems():
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=1)
    p = scene.problem
    with pytest.raises(InputError, match="setup"):
        HandEyeProblem("eye-in-hand", p.camera, p.observations, p.base_H_tool)
    with pytest.raises(InputError, match="at least 3 images"):
        HandEyeProblem("moving", p.camera, p.observations[:2], p.base_H_tool[:2])
    with pytest.raises(InputError, match="base_H_tool"):
        HandEyeProblem("moving", p.camera, p.observations, p.base_H_tool[:4])
    with pytest.raises(InputError, match="camera"):
        HandEyeProblem("moving", "division", p.observations, p.base_H_tool)
    pts = halcon_plate_points()
    with pytest.raises(InputError, match="pixels"):
        Observation(pts, np.zeros((48, 2)))
    bad = np.zeros((49, 2))
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        Observation(pts, bad)
    with pytest.raises(InputError, match="at least 4 points"):
        Observation(pts[:3], np.zeros((3, 2)))


def test_pnp_survives_the_view_where_ippe_returns_nan():
    """A plate turned about one camera axis: OpenCV's IPPE reports success with NaN; graphcal falls back."""
    import cv2

    from graphcal.cameras import PinholeCamera
    from graphcal.initialize import plate_poses_from_marks

    k = np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]])
    pts = np.array([[(i - 3) * 0.1, (j - 2) * 0.1, 0.0] for i in range(7) for j in range(5)])
    rot = cv2.Rodrigues(np.array([0.0, np.pi - np.arctan(0.5), 0.0]))[0]
    uv, _ = cv2.projectPoints(pts @ rot.T + [0, 0, 1.118033988749895], np.zeros(3), np.zeros(3), k, np.zeros(5))
    pose = plate_poses_from_marks(PinholeCamera(k, np.zeros(5), 640, 480), [pts], [uv.reshape(-1, 2)])[0]
    np.testing.assert_allclose(pose[:3, :3], rot, atol=1e-9)
    np.testing.assert_allclose(pose[:3, 3], [0, 0, 1.118033988749895], atol=1e-9)
