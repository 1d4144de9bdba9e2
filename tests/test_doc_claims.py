"""What docs/halcon.md says about HALCON's operator, checked through the operator itself.

- ``to_estimate='all'`` holds what the motion cannot determine (single-axis motion: BasePose's offset along the
  axis; telecentric camera: CamPose's depth), exactly at the start value, with a warning naming it;
- pure translations raise DegenerateMotionError under either stop criterion, before any iteration;
- NumErrors (line-of-sight distance, reported) can rise while the pixel cost (minimised) falls: the page's example,
  its numbers read from the page.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from _scenes import perturb, pose_errors

from graphcal import halcon
from graphcal.cameras import TelecentricDivisionCamera
from graphcal.errors import DegenerateMotionError, GraphcalWarning
from graphcal.halcon.hand_eye import TO_ESTIMATE_KEYWORDS
from graphcal.pose import halcon_pose_to_matrix, matrix_to_halcon_pose
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import make_scene
from graphcal.testing import scara_scene

HALCON_MD = Path(__file__).resolve().parents[1] / "docs" / "halcon.md"


def _operator_args(problem, start, type_code=0) -> dict:
    """A problem and start poses (by unknown name, 4x4) as the operator's tuples (MRelPoses = the chain middles)."""
    x_name, z_name = problem.unknown_names
    obs = problem.observations
    pts = np.concatenate([o.points_cal for o in obs])
    pix = np.concatenate([o.pixels for o in obs])
    return dict(
        nx=list(pts[:, 0]),
        ny=list(pts[:, 1]),
        nz=list(pts[:, 2]),
        nrow=list(pix[:, 1]),
        ncol=list(pix[:, 0]),
        m_points_of_image=[o.num_points for o in obs],
        m_rel_poses=[v for m in problem.chain_middles for v in matrix_to_halcon_pose(m, 0)],
        base_start_pose=matrix_to_halcon_pose(start[z_name], type_code),
        cam_start_pose=matrix_to_halcon_pose(start[x_name], 0),
        cam_param=problem.camera.to_halcon("legacy"),
    )


def _off(scene, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {name: perturb(h, 2.0, 5.0, rng) for name, h in scene.truth.items()}


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_all_holds_the_offset_along_a_scara_axis_with_a_warning(setup):
    scene = scara_scene(setup)
    x_name, z_name = scene.problem.unknown_names
    args = _operator_args(scene.problem, _off(scene, 1))
    with pytest.warns(GraphcalWarning, match=r"base_start_pose\.tz \(HALCON baseTz\) held at its start value"):
        base, cam, _ = halcon.hand_eye_calibration(**args, to_estimate="all")
    assert base[2] == args["base_start_pose"][2]  # exactly: the same number
    # The rest is determined: rotations and the plate's offset across the axis (the axis is base z / tool z).
    rot, _ = pose_errors(halcon_pose_to_matrix(cam), scene.truth[x_name])
    assert np.degrees(rot) < 0.05
    z_final = halcon_pose_to_matrix(base)
    assert np.degrees(pose_errors(z_final, scene.truth[z_name])[0]) < 0.05
    assert np.linalg.norm(z_final[:2, 3] - scene.truth[z_name][:2, 3]) < 0.5e-3


def test_a_parameter_held_by_the_caller_is_not_held_again():
    scene = scara_scene("moving")
    args = _operator_args(scene.problem, _off(scene, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", GraphcalWarning)
        halcon.hand_eye_calibration(**args, to_estimate=[k for k in TO_ESTIMATE_KEYWORDS if k != "baseTz"])


def test_an_r_minus_t_start_pose_with_a_held_parameter_on_scara_data_refuses():
    scene = scara_scene("moving")
    args = _operator_args(scene.problem, _off(scene, 1), type_code=1)
    with pytest.raises(DegenerateMotionError, match="hold it yourself"):
        halcon.hand_eye_calibration(**args, to_estimate=[k for k in TO_ESTIMATE_KEYWORDS if k != "baseRa"])


def test_all_holds_a_telecentric_cameras_depth_with_a_warning():
    camera = TelecentricDivisionCamera(
        magnification=0.05, kappa=-100.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    scene = make_scene("moving", camera=camera, num_images=12, pixel_noise=0.0, seed=5, max_tilt_deg=30)
    args = _operator_args(scene.problem, _off(scene, 2))
    with pytest.warns(GraphcalWarning, match=r"cam_start_pose\.tz \(HALCON camTz\) held at its start value"):
        base, cam, num_errors = halcon.hand_eye_calibration(**args, to_estimate="all", max_iterations=30)
    assert cam[2] == args["cam_start_pose"][2]
    truth = scene.truth["cam_H_tool"]
    # Exact marks: everything but the held depth comes back to the truth (1e-6 m, 1e-6 deg: far below any noise).
    rot, _ = pose_errors(halcon_pose_to_matrix(cam), truth)
    assert np.degrees(rot) < 1e-6 and np.allclose(cam[:2], truth[:2, 3], atol=1e-6)
    assert num_errors[-1] < 1e-9


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize(
    "stop",
    [("CountIterations", 15, 0.0005), ("CountIterations", 0, 0.0005), ("MinError", 15, 0.0005), ("MinError", 5, 1.0)],
    ids=["count-15", "count-0", "min-error", "min-error-met-at-start"],
)
@pytest.mark.parametrize("start", ["truth", "off"])
def test_pure_translations_raise_under_either_stop_criterion(setup, stop, start):
    scene = scara_scene(setup, rotate=False)
    args = _operator_args(scene.problem, scene.truth if start == "truth" else _off(scene, 3))
    criterion, iterations, min_error = stop
    with pytest.raises(DegenerateMotionError, match="not observable from this robot motion"):
        halcon.hand_eye_calibration(
            **args, to_estimate="all", stop_criterion=criterion, max_iterations=iterations, min_error=min_error
        )


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_pure_translations_with_the_plates_translations_held_are_determined(setup):
    scene = scara_scene(setup, rotate=False)
    x_name, z_name = scene.problem.unknown_names
    start = {x_name: _off(scene, 4)[x_name], z_name: scene.truth[z_name]}
    free = [k for k in TO_ESTIMATE_KEYWORDS if k not in ("baseTx", "baseTy", "baseTz")]
    _, cam, _ = halcon.hand_eye_calibration(**_operator_args(scene.problem, start), to_estimate=free)
    rot, trans = pose_errors(halcon_pose_to_matrix(cam), scene.truth[x_name])
    assert np.degrees(rot) < 0.05 and trans < 0.5e-3


def _pixel_rms(problem, observations, base, cam) -> float:
    """RMS of the reprojection-error norms at the operator's output poses, computed here from the camera model."""
    x, z = halcon_pose_to_matrix(cam), halcon_pose_to_matrix(base)
    residuals = []
    for middle, obs in zip(problem.chain_middles, observations):
        h = x @ middle @ z
        residuals.append(problem.camera.project(obs.points_cal @ h[:3, :3].T + h[:3, 3]) - obs.pixels)
    return float(np.sqrt(np.mean(np.sum(np.concatenate(residuals) ** 2, axis=1))))


def test_num_errors_can_rise_while_the_pixel_cost_falls_as_halcon_md_says():
    # The page's example: 10 images 0.2-1.2 m away, exact marks except the nearest image's (image 0), shifted 15 px.
    scene = make_scene("moving", num_images=10, pixel_noise=0.0, seed=3, distance=(0.2, 1.2))
    p = scene.problem
    obs = list(p.observations)
    obs[0] = Observation(obs[0].points_cal, obs[0].pixels + np.array([15.0, 0.0]))
    shifted = HandEyeProblem(p.setup, p.camera, obs, p.base_H_tool)
    args = _operator_args(shifted, scene.truth)
    rms, num_errors = [], None
    for k in (0, 1, 2):
        base, cam, num_errors = halcon.hand_eye_calibration(**args, max_iterations=k)
        rms.append(_pixel_rms(shifted, obs, base, cam))
    assert rms[1] < rms[0] and num_errors[1] > num_errors[0]  # the cost falls, the reported error rises
    text = " ".join(HALCON_MD.read_text(encoding="utf-8").split())
    m = re.search(
        r"pixel RMS falls from ([\d.]+) px to ([\d.]+) px in the first iteration while `num_errors` rises from "
        r"([\d.]+) mm to ([\d.]+) mm \(then ([\d.]+) mm\)",
        text,
    )
    assert m, "docs/halcon.md no longer states the example"
    shown = [float(v) for v in m.groups()]
    measured = [rms[0], rms[1], *(1000 * e for e in num_errors)]
    for s, v in zip(shown, measured):
        decimals = len(str(s).split(".")[1])
        assert abs(s - v) <= 0.5 * 10.0**-decimals + 1e-12, (shown, measured)


@pytest.mark.parametrize(
    "seed, options",
    [(8, {}), (1, {"estimate_robot_noise": True}), (1, {"drop_outlier_images": True})],
    ids=["refined-camera", "robot-noise", "dropped-image"],
)
def test_every_path_of_calibrate_says_what_the_motion_made_it_hold(seed, options):
    # Refits restart from unknowns that already hold baseTz; the warning must survive them (docs/quality.md,
    # "Observability"). Seed 8 is a scene whose marks pull the camera: the model refines it (a refit).
    from graphcal import calibrate
    from graphcal.testing import with_image_replaced

    scene = scara_scene("moving", seed=seed)
    problem = with_image_replaced(scene.problem, 4, 9) if "drop_outlier_images" in options else scene.problem
    with pytest.warns(GraphcalWarning, match=r"base_H_cal\.tz \(HALCON baseTz\) held at its start value"):
        result = calibrate(problem, **options)
    assert [d.code for d in result.diagnostics].count("held-single-axis") == 1
    assert result.held["base_H_cal"] == ("tz",)
    if seed == 8:
        assert result.model == "intrinsics"  # the path this case is for
    if "drop_outlier_images" in options:
        assert result.dropped_images == (4,)


def test_start_values_behind_the_camera_name_the_image_file():
    # Image 0 is a pose observation, so the first image with marks is the problem's image 1 (the marks term's 0).
    from graphcal import PoseObservation, calibrate
    from graphcal.errors import ProjectionError

    scene = make_scene("moving", num_images=6, pixel_noise=0.0, seed=1)
    p = scene.problem
    obs = [PoseObservation(scene.cam_H_cal[0])] + list(p.observations[1:])
    problem = HandEyeProblem("moving", p.camera, obs, p.base_H_tool, [f"shot-{i}.png" for i in range(6)])
    start = dict(scene.truth)
    start["cam_H_tool"] = np.diag([1.0, -1.0, -1.0, 1.0]) @ start["cam_H_tool"]  # the plate behind the camera
    with pytest.raises(ProjectionError, match=r"first in shot-1\.png \(image 1\)"):
        calibrate(problem, start=start)


def test_too_few_images_left_after_dropping_names_them():
    from graphcal import calibrate
    from graphcal.errors import InputError

    # Three images, one with every mark 100 px off: with a declared sigma the fit flags images, and dropping them
    # would leave fewer than 3 (which ones a 3-image fit blames is not the point here: that they are named is).
    scene = make_scene("moving", num_images=3, pixel_noise=0.2, seed=3)
    p = scene.problem
    obs = list(p.observations)
    obs[2] = Observation(obs[2].points_cal, obs[2].pixels + np.array([80.0, -60.0]))
    problem = HandEyeProblem("moving", p.camera, obs, p.base_H_tool, [f"shot-{i}.png" for i in range(3)])
    with pytest.raises(InputError, match=r"drop_outlier_images: dropping the outlier images shot-\d\.png \(\d\)"):
        calibrate(problem, start=scene.truth, robust="huber", pixel_sigma=0.2, drop_outlier_images=True)
