"""Pose-pair input: images that give the plate pose (3D sensors, external detectors) in the same graph."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from _scenes import exp_so3, pose_errors

from graphcal.calibration import calibrate
from graphcal.errors import InputError
from graphcal.problem import HandEyeProblem, Observation, PoseObservation
from graphcal.synthetic import make_scene

MANIFESTS = Path(__file__).resolve().parents[1] / "examples" / "datasets"


def _noisy_pose(h, rot_sigma, trans_sigma, rng):
    out = h.copy()
    out[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0, rot_sigma, 3))
    out[:3, 3] = h[:3, 3] + rng.normal(0, trans_sigma, 3)
    return out


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_pose_pairs_only_recover_the_truth_and_estimate_their_sigmas(setup):
    scene = make_scene(setup, num_images=40, pixel_noise=0.0, seed=5)
    rng = np.random.default_rng(6)
    rot_sigma, trans_sigma = np.radians(0.05), 0.0005
    obs = [PoseObservation(_noisy_pose(c, rot_sigma, trans_sigma, rng)) for c in scene.cam_H_cal]
    problem = HandEyeProblem(setup, None, obs, scene.problem.base_H_tool)
    result = calibrate(problem)
    assert result.pose_sigmas_estimated
    est_rot, est_trans = result.pose_sigmas
    assert 0.8 < est_rot / rot_sigma < 1.2 and 0.8 < est_trans / trans_sigma < 1.2, result.pose_sigmas
    sd = result.covariance.tangent_standard_deviations
    x_name, z_name = problem.unknown_names
    for block, name in ((0, z_name), (1, x_name)):
        rot, trans = pose_errors(result.poses[name], scene.truth[name])
        # Within 4 sigma of the reported uncertainty (norms of 3 components: allow 4 x the largest sigma x sqrt 3).
        assert rot < 4 * np.sqrt(3) * sd[6 * block : 6 * block + 3].max(), (name, rot)
        assert trans < 4 * np.sqrt(3) * sd[6 * block + 3 : 6 * block + 6].max(), (name, trans)
    assert np.isnan(result.rms_pixels) and len(result.pose_residuals) == 40


def test_marks_and_pose_observations_in_one_graph():
    scene = make_scene("moving", num_images=16, pixel_noise=0.2, seed=7)
    rng = np.random.default_rng(8)
    obs = list(scene.problem.observations[:8]) + [
        PoseObservation(_noisy_pose(c, np.radians(0.02), 0.0002, rng)) for c in scene.cam_H_cal[8:]
    ]
    problem = HandEyeProblem("moving", scene.problem.camera, obs, scene.problem.base_H_tool)
    assert problem.mark_images == tuple(range(8)) and problem.pose_images == tuple(range(8, 16))
    both = calibrate(problem, pose_sigmas=(np.radians(0.02), 0.0002), pixel_sigma=0.2)
    marks_only = calibrate(problem.subset(range(8)), pixel_sigma=0.2)
    assert both.pose_sigmas == (np.radians(0.02), 0.0002) and not both.pose_sigmas_estimated
    # More information: every reported sigma shrinks.
    assert np.all(both.covariance.tangent_standard_deviations < marks_only.covariance.tangent_standard_deviations)
    for name in scene.truth:
        rot, trans = pose_errors(both.poses[name], scene.truth[name])
        assert np.degrees(rot) < 0.05 and trans < 0.3e-3
    assert len(both.residuals[10]) == 0 and 10 in both.pose_residuals


def test_camera_is_required_for_marks():
    scene = make_scene("moving", num_images=4, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match="camera"):
        HandEyeProblem("moving", None, scene.problem.observations, scene.problem.base_H_tool)
    with pytest.raises(InputError, match="cam_H_cal"):
        PoseObservation(np.ones((4, 4)))
    obs = [PoseObservation(c) for c in scene.cam_H_cal]
    problem = HandEyeProblem("moving", None, obs, scene.problem.base_H_tool)
    with pytest.raises(InputError, match="rotation_sigma"):
        calibrate(problem, pose_sigmas=(0.0, 0.001))
    assert isinstance(scene.problem.observations[0], Observation)


def _visp_pose(path):
    """A ViSP vpPoseVector YAML (tx ty tz in m, theta-u in rad) as a 4x4, written out here."""
    data = yaml.safe_load(path.read_text())
    v = np.array([row[0] for row in data["data"]], dtype=float)
    h = np.eye(4)
    h[:3, :3] = exp_so3(v[3:])
    h[:3, 3] = v[:3]
    return h


def test_visp_2018_pose_pairs_match_the_published_result(data_dir):
    folder = data_dir / "visp_tutorial_poses_2018"
    base_H_tool = np.array([_visp_pose(folder / f"pose_fPe_{i}.yaml") for i in range(1, 9)])
    cam_H_target = [PoseObservation(_visp_pose(folder / f"pose_cPo_{i}.yaml")) for i in range(1, 9)]
    result = calibrate(HandEyeProblem("moving", None, cam_H_target, base_H_tool))
    tool_H_cam = np.linalg.inv(result.cam_H_tool)
    # The published eMc (tool <- cam, metres), as the set's shipped manifest carries it from the tutorial text.
    manifest = yaml.safe_load((MANIFESTS / "visp_tutorial_poses_2018.yaml").read_text())
    published = np.array(manifest["reference"]["tool_H_cam"]["matrix"], dtype=float)
    assert manifest["reference"]["tool_H_cam"]["unit"] == "m"
    rot, trans = pose_errors(tool_H_cam, published)
    assert np.degrees(rot) < 0.5 and trans < 0.005, (np.degrees(rot), trans)


def test_declared_pose_sigmas_are_kept_and_a_misfit_is_said():
    # Declared pose sigmas are the covariance's (scale 'declared', as a declared pixel sigma is), not rescaled by
    # the residuals; where the residuals reject them, a warning says so (a trial: tabb with --pose-sigmas 0.1 1
    # had its sigmas silently rescaled by 2.4 while the text said "given").
    scene = make_scene("moving", num_images=40, pixel_noise=0.0, seed=5)
    rng = np.random.default_rng(6)
    rot_sigma, trans_sigma = np.radians(0.05), 0.0005
    obs = [PoseObservation(_noisy_pose(c, rot_sigma, trans_sigma, rng)) for c in scene.cam_H_cal]
    problem = HandEyeProblem("moving", None, obs, scene.problem.base_H_tool)
    right = calibrate(problem, pose_sigmas=(rot_sigma, trans_sigma), warn=False)
    third = calibrate(problem, pose_sigmas=(rot_sigma / 3, trans_sigma / 3), warn=False)
    assert right.covariance.scale == third.covariance.scale == "declared"
    assert not right.pose_sigmas_estimated and "pose-sigmas-misfit" not in {d.code for d in right.diagnostics}
    # The same relative weights: the same solution, and an information nine times larger. Bound: the two solves
    # may stop at different points within their tolerance (measured 2.3e-15 relative here; 1e-9 allows any CPU's
    # summation order and a differing last step).
    sd_right, sd_third = right.covariance.tangent_standard_deviations, third.covariance.tangent_standard_deviations
    np.testing.assert_allclose(sd_third, sd_right / 3, rtol=1e-9)
    [misfit] = [d for d in third.diagnostics if d.code == "pose-sigmas-misfit"]
    assert misfit.severity == "warning" and 2.4 < misfit.parameters["ratio"] < 3.6 and misfit.parameters["p"] < 1e-3
    assert "Leave pose_sigmas out" in misfit.message


def test_options_that_would_change_nothing_are_refused():
    # A trial: pixel_sigma on pose pairs and pose_sigmas on images with marks were accepted and ignored, and
    # model='intrinsics' on pose pairs said "refining the intrinsics of a NoneType is not supported".
    scene = make_scene("moving", num_images=6, pixel_noise=0.0, seed=1)
    pairs = HandEyeProblem("moving", None, [PoseObservation(c) for c in scene.cam_H_cal], scene.problem.base_H_tool)
    with pytest.raises(InputError, match="^pixel_sigma: is the marks' noise in pixels"):
        calibrate(pairs, pixel_sigma=0.3)
    for model in ("intrinsics", "per-image", "pixel-noise"):
        with pytest.raises(InputError, match=f"^model: '{model}' needs images with marks"):
            calibrate(pairs, model=model)
    with pytest.raises(InputError, match="^pose_sigmas: is the noise of measured target poses"):
        calibrate(scene.problem, pose_sigmas=(0.001, 0.001))
