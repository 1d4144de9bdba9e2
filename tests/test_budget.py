"""The error budget, the model choice and what a calibration predicts (issue 13), against independent truth:
synthetic scenes with known poses and known per-image errors, per-image PnP fits, Monte Carlo draws."""

from __future__ import annotations

import math
import warnings

import gtsam
import numpy as np
import pytest
from _scenes import quiet_calibrate

from graphcal import HandEyeProblem, calibrate
from graphcal.budget import PER_IMAGE_ALPHA
from graphcal.cameras import TelecentricDivisionCamera
from graphcal.errors import GraphcalWarning, InputError
from graphcal.initialize import plate_poses
from graphcal.io.results import read_result, write_result
from graphcal.prediction import base_point_error, expected_mark_error, middle_of
from graphcal.problem import PoseObservation
from graphcal.synthetic import make_scene
from graphcal.validation import cross_check, leave_one_out

ROT, TRANS = math.radians(0.05), 0.0005  # the robot pose noise per axis: 0.05 deg, 0.5 mm


def _right(h, xi):
    return h @ gtsam.Pose3.Expmap(np.asarray(xi, dtype=float)).matrix()


def _noisy_robot(problem, rng, rot=ROT, trans=TRANS):
    """The problem with its robot poses off by a right perturbation in the tool frame (what a real robot reports
    differs from where it is)."""
    noisy = np.array([_right(t, np.r_[rng.normal(0, rot, 3), rng.normal(0, trans, 3)]) for t in problem.base_H_tool])
    return HandEyeProblem(problem.setup, problem.camera, problem.observations, noisy)


def _nees(result, truth) -> float:
    names = (result.unknown_names[1], result.unknown_names[0])  # plate pose first, as the covariance
    e = np.concatenate([gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(truth[n]) @ result.poses[n])) for n in names])
    return float(e @ np.linalg.solve(result.covariance.tangent[:12, :12], e))


def test_the_floor_is_the_images_own_pnp_fits():
    """floor_rms is the RMS residual of each image's own plate pose fit: computed here by PnP, independently of
    the compressed systems the budget reads it from (the robot poses are noisy, which must not matter)."""
    scene = make_scene("moving", num_images=10, pixel_noise=0.3, seed=11)
    problem = _noisy_robot(scene.problem, np.random.default_rng(11))
    result = quiet_calibrate(problem)
    sq, count = 0.0, 0
    for obs, pose in zip(problem.observations, plate_poses(problem)):
        p = obs.points_cal @ pose[:3, :3].T + pose[:3, 3]
        sq += float(np.sum((problem.camera.project(p) - obs.pixels) ** 2))
        count += len(obs.pixels)
    assert result.error_budget.floor_rms == pytest.approx(math.sqrt(sq / count), rel=0.01)
    # The floor estimates the noise: 0.3 px per coordinate, from 2N - 6M degrees of freedom.
    assert result.error_budget.pixel_sigma == pytest.approx(0.3, rel=0.06)


def test_a_per_image_error_is_found_and_measured():
    """Robot poses off by 0.5 mm / 0.05 deg per axis: the model says so, and estimates the size (median of 12
    scenes within 20 % of the truth: each estimate comes from 15 images, 6 degrees of freedom each)."""
    rot, trans = [], []
    for seed in range(12):
        scene = make_scene("moving", num_images=15, pixel_noise=0.2, seed=40 + seed)
        result = quiet_calibrate(_noisy_robot(scene.problem, np.random.default_rng(seed)))
        assert result.model == "per-image"
        assert result.error_budget.dominant == "per_image"
        rot.append(result.error_budget.per_image_rotation)
        trans.append(result.error_budget.per_image_translation)
    assert np.median(rot) == pytest.approx(ROT, rel=0.2)
    assert np.median(trans) == pytest.approx(TRANS, rel=0.2)


def test_pixel_noise_alone_rarely_raises_the_per_image_test():
    """30 scenes with exact robot poses: the F test's level is 1 %, so 4 or more alarms would happen with
    probability 3e-4 if the test held its level; and the default is then today's pixel-noise covariance."""
    alarms = 0
    for seed in range(30):
        scene = make_scene("stationary", num_images=15, pixel_noise=0.2, seed=200 + seed)
        result = quiet_calibrate(scene.problem)
        test = next(t for t in result.error_budget.tests if t.component == "per_image")
        alarms += test.present
        if result.model == "pixel-noise":
            np.testing.assert_array_equal(result.covariance.tangent, result.pixel_covariance.tangent)
    assert PER_IMAGE_ALPHA == 0.01 and alarms <= 3


def test_a_gross_error_is_screened_not_absorbed():
    """One image paired with a robot pose 20 mm off: it is flagged by the budget's screening, and the per-image
    error is estimated from the others (near the 0.5 mm the robot has)."""
    scene = make_scene("moving", num_images=15, pixel_noise=0.2, seed=7)
    problem = _noisy_robot(scene.problem, np.random.default_rng(7))
    poses = problem.base_H_tool.copy()
    poses[5] = _right(poses[5], [0, 0, 0, 0.02, 0, 0])
    result = quiet_calibrate(HandEyeProblem(problem.setup, problem.camera, problem.observations, poses))
    assert result.error_budget.screened == (5,)
    assert "image-outside-budget" in [d.code for d in result.diagnostics]
    assert result.error_budget.per_image_translation < 2 * TRANS


def test_an_image_the_refit_puts_back_is_not_reported_as_screened(monkeypatch):
    """The screening's second look: when the refit without the screened image finds it inside the budget after
    all (simulated here by the judge finding nothing outlying), the whole fit stands and nothing is reported as
    screened (the result used to keep the first look's screening)."""
    import graphcal.calibration as calibration

    scene = make_scene("moving", num_images=15, pixel_noise=0.2, seed=7)
    problem = _noisy_robot(scene.problem, np.random.default_rng(7))
    poses = problem.base_H_tool.copy()
    poses[5] = _right(poses[5], [0, 0, 0, 0.02, 0, 0])
    problem = HandEyeProblem(problem.setup, problem.camera, problem.observations, poses)
    monkeypatch.setattr(calibration, "_still_outlying", lambda *args: {})
    result = quiet_calibrate(problem)
    assert result.error_budget.screened == ()
    assert "image-outside-budget" not in [d.code for d in result.diagnostics]


def test_robot_noise_has_its_own_scale():
    """The defect the issue names: with estimate_robot_noise and no declared pixel sigma, one variance factor
    scaled the robot's part too (mean NEES 173 with 8 images). Each component now has its own scale: the mean NEES
    of 20 scenes is near 12 (band [8, 17]: 20 trials of a 12-dof chi-square have a mean within +-3 of 12 with
    probability 0.99; the errors-in-variables covariance is itself approximate)."""
    nees = []
    for seed in range(20):
        scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=300 + seed)
        result = quiet_calibrate(_noisy_robot(scene.problem, np.random.default_rng(seed)), estimate_robot_noise=True)
        assert result.model == "robot-noise" and result.covariance.scale == "floor"
        nees.append(_nees(result, scene.truth))
    assert 8 < np.mean(nees) < 17


def test_models_can_be_forced_and_conflicts_are_named():
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=3)
    forced = quiet_calibrate(scene.problem, model="per-image")
    assert forced.model == "per-image" and forced.covariance.scale == "error-budget"
    refined = quiet_calibrate(scene.problem, model="intrinsics")
    names = refined.covariance.parameter_names
    assert refined.model == "intrinsics" and names[:12] == forced.covariance.parameter_names
    assert names[12:] == tuple(f"intrinsics.{n}" for n in refined.refined_intrinsics.names)
    assert refined.covariance.tangent.shape == (len(names), len(names))
    with pytest.raises(InputError, match="model"):
        calibrate(scene.problem, model="pixel-noise", refine_intrinsics=True)
    with pytest.raises(InputError, match="model"):
        calibrate(scene.problem, model="per-image", robot_noise=(1e-3, 1e-3))
    with pytest.raises(InputError, match="model"):
        calibrate(scene.problem, model="best")


def test_halcon_quality_keeps_halcons_meaning():
    """HALCON's 'standard_deviation' and 'covariance' are those of pixel noise; Result.covariance has the budget."""
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=5)
    result = quiet_calibrate(_noisy_robot(scene.problem, np.random.default_rng(5)))
    assert result.model == "per-image"
    assert result.halcon_quality("standard_deviation") == list(result.pixel_covariance.standard_deviations[:12])
    assert np.all(result.covariance.standard_deviations[:12] > result.pixel_covariance.standard_deviations[:12] * 0.5)
    assert result.covariance.standard_deviations[9:12].sum() > result.pixel_covariance.standard_deviations[9:12].sum()


def test_a_new_images_error_agrees_with_monte_carlo():
    """expected_mark_error (central differences through the chain) against draws of its three sources: the
    calibration's covariance (poses), the per-image error (robot pose) and the pixel noise; within 5 % (2000 draws
    of a sum of many squares)."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=9)
    result = quiet_calibrate(_noisy_robot(scene.problem, np.random.default_rng(9)))
    budget = result.error_budget
    obs, base_H_tool = scene.problem.observations[0], scene.problem.base_H_tool[0]
    rng = np.random.default_rng(1)
    cov = result.covariance.tangent[:12, :12]
    chol = np.linalg.cholesky(cov + 1e-30 * np.eye(12))
    x0, z0 = result.cam_H_tool, result.base_H_cal
    base = result.camera.project(obs.points_cal @ (x0 @ middle_of("moving", base_H_tool) @ z0)[:3, :3].T
                                 + (x0 @ middle_of("moving", base_H_tool) @ z0)[:3, 3])  # fmt: skip
    sq = []
    for _ in range(2000):
        xi = chol @ rng.normal(size=12)
        z, x = _right(z0, xi[:6]), _right(x0, xi[6:])
        eps = np.r_[rng.normal(0, budget.per_image_rotation, 3), rng.normal(0, budget.per_image_translation, 3)]
        c = x @ middle_of("moving", _right(base_H_tool, eps)) @ z
        seen = result.camera.project(obs.points_cal @ c[:3, :3].T + c[:3, 3])
        seen = seen + rng.normal(0, budget.pixel_sigma, seen.shape)
        sq.append(np.mean(np.sum((seen - base) ** 2, axis=1)))
    expected = expected_mark_error(result, obs.points_cal, base_H_tool)
    assert math.sqrt(np.mean(sq)) == pytest.approx(expected, rel=0.05)


def test_a_base_point_error_agrees_with_monte_carlo():
    """base_point_error against draws of the camera pose (its covariance) and of the robot pose (the per-image
    error): the RMS 3-D error of a camera point mapped into the base, within 5 %."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=10)
    result = quiet_calibrate(_noisy_robot(scene.problem, np.random.default_rng(10)))
    budget = result.error_budget
    rng = np.random.default_rng(2)
    cov = result.covariance.tangent[6:12, 6:12]
    chol = np.linalg.cholesky(cov)
    x0 = result.cam_H_tool
    t = scene.problem.base_H_tool[3]
    p = np.array([0.0, 0.0, 0.4, 1.0])
    exact = t @ np.linalg.inv(x0) @ p
    sq = []
    for _ in range(4000):
        x = _right(x0, chol @ rng.normal(size=6))
        eps = np.r_[rng.normal(0, budget.per_image_rotation, 3), rng.normal(0, budget.per_image_translation, 3)]
        sq.append(np.sum((_right(t, eps) @ np.linalg.inv(x) @ p - exact)[:3] ** 2))
    assert math.sqrt(np.mean(sq)) == pytest.approx(base_point_error(result, 0.4), rel=0.05)


def test_leave_one_out_predicts_what_it_sees():
    """On a scene with robot pose noise, the folds' predictions match the left-out images (actual over predicted
    within [0.7, 1.4]; the jackknife median within [0.6, 1.8]: 12 images make both statistics noisy) and the fields
    are consistent: pooled over marks, 12 jackknife ratios."""
    scene = make_scene("stationary", num_images=12, pixel_noise=0.2, seed=21)
    problem = _noisy_robot(scene.problem, np.random.default_rng(21))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        loo = leave_one_out(problem)
    assert loo.images == tuple(range(12)) and loo.jackknife_sigma_ratio.shape == (12,)
    counts = np.array([len(problem.observations[i].pixels) for i in loo.images])
    pooled = math.sqrt(np.sum(loo.predicted_rms_per_image**2 * counts) / counts.sum())
    assert loo.predicted_rms == pytest.approx(pooled, rel=1e-12)
    assert 0.7 < loo.ratio < 1.4 and 0.6 < loo.median_jackknife_ratio < 1.8
    assert loo.agrees


def test_pose_pairs_are_predicted_as_poses():
    """A pose-pair problem: each left-out pair's pose residual is predicted from the fold's pose sigmas and
    covariance (deg and length unit), not pixels."""
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=4)
    rng = np.random.default_rng(4)
    measured = [
        PoseObservation(_right(c, np.r_[rng.normal(0, 2e-3, 3), rng.normal(0, 1e-3, 3)])) for c in scene.cam_H_cal
    ]
    problem = HandEyeProblem("moving", None, measured, scene.problem.base_H_tool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        loo = leave_one_out(problem)
        result = calibrate(problem)
    assert result.model == "pose-noise" and result.error_budget is None
    assert loo.images == () and loo.pose_images == tuple(range(10)) and math.isnan(loo.rms)
    assert loo.pose_rms.shape == (2,) and 0.6 < loo.ratio < 1.6


def test_cross_check_says_when_it_did_not_run():
    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=2)
    skipped = cross_check(scene.problem, limit=5)
    assert not skipped.ran and skipped.agrees is None and "more than 5" in skipped.summary
    assert skipped.as_dict()["ran"] is False


def test_result_file_keeps_the_model_and_the_budget(tmp_path):
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=3)
    result = quiet_calibrate(scene.problem, model="intrinsics+per-image")
    path = write_result(result, tmp_path / "result.json")
    back = read_result(path)
    assert back.model == "intrinsics+per-image"
    assert back.error_budget["pixel_sigma_px"] == pytest.approx(result.error_budget.pixel_sigma)
    assert back.covariance.shape == result.covariance.parameters.shape


def test_noise_free_and_telecentric_data_have_no_per_image_test():
    scene = make_scene("moving", num_images=8, pixel_noise=0.0, seed=3)
    result = quiet_calibrate(scene.problem)
    assert result.model == "pixel-noise"
    assert "noise-free" in result.error_budget.tests[0].method
    # A telecentric camera's images cannot determine their own plate poses (no depth): no floor to compare with.
    camera = TelecentricDivisionCamera(
        magnification=0.05, kappa=-100.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    scene = make_scene("moving", camera=camera, num_images=12, pixel_noise=0.2, seed=5, max_tilt_deg=30)
    start = dict(scene.truth)
    result = quiet_calibrate(scene.problem, start=start, hold={"cam_H_tool": ["tz"]})
    assert result.model == "pixel-noise" and "telecentric" in result.error_budget.tests[0].method
    with pytest.raises(InputError, match="telecentric"):
        calibrate(scene.problem, start=start, hold={"cam_H_tool": ["tz"]}, model="per-image")


def test_the_commands_models_are_the_librarys():
    from graphcal.cli import build_parser
    from graphcal.model_choice import MODELS

    parser = build_parser()
    calibrate_parser = next(
        a for a in parser._subparsers._group_actions[0].choices.values() if a.prog.endswith("calibrate")
    )
    model = next(a for a in calibrate_parser._actions if a.dest == "model")
    assert tuple(model.choices) == tuple(MODELS)


def test_pose_pairs_have_only_their_pose_noise_model():
    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=4)
    measured = [PoseObservation(c) for c in scene.cam_H_cal]
    problem = HandEyeProblem("moving", None, measured, scene.problem.base_H_tool)
    with pytest.raises(InputError, match="model"):
        calibrate(problem, model="per-image")


def test_the_pixel_covariance_is_the_camera_as_given():
    """With the camera refined, pixel_covariance (HALCON's meaning) is still that of the camera as given."""
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=12)
    params = scene.problem.camera.parameters()
    wrong = scene.problem.camera.with_parameters(focus=params["focus"] * 1.02)
    problem = HandEyeProblem("moving", wrong, scene.problem.observations, scene.problem.base_H_tool)
    refined = quiet_calibrate(problem)
    given = quiet_calibrate(problem, model="pixel-noise")
    assert refined.model.startswith("intrinsics")
    np.testing.assert_allclose(refined.pixel_covariance.tangent, given.covariance.tangent, rtol=1e-9, atol=0)


def test_a_held_parameter_off_its_value_is_named_as_a_cause():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=8)
    start = {name: np.array(pose) for name, pose in scene.truth.items()}
    start["base_H_cal"][2, 3] += 0.003  # the plate's height held 3 mm off
    result = quiet_calibrate(scene.problem, start=start, hold={"base_H_cal": ["tz"]})
    note = next(d for d in result.diagnostics if d.code == "per-image-error")
    assert "held parameter" in note.message


@pytest.mark.parametrize("noisy", [False, True], ids=["pixel noise", "robot noise"])
def test_copies_of_images_are_used_once(noisy):
    """Each image listed three times (the same marks, the same robot pose: `indices: [1, 1, 1, 2, 2, 2, ...]`)
    carries no more information than the images once: the result is that of the images once, and an error
    names the copies (the sigmas are not sqrt(3) too small)."""
    scene = make_scene("moving", num_images=8, pixel_noise=0.3, seed=5)
    once = _noisy_robot(scene.problem, np.random.default_rng(5)) if noisy else scene.problem
    order = np.repeat(np.arange(len(once.observations)), 3)
    thrice = HandEyeProblem(once.setup, once.camera, [once.observations[i] for i in order], once.base_H_tool[order])
    a, b = quiet_calibrate(once), quiet_calibrate(thrice)
    assert b.images == tuple(range(0, 24, 3))
    assert b.dropped_images == tuple(i for i in range(24) if i % 3)
    (found,) = [d for d in b.diagnostics if d.code == "copies-used-once"]
    assert found.severity == "warning" and found.images[:4] == (1, 0, 2, 0)
    assert b.model == a.model
    np.testing.assert_allclose(b.covariance.standard_deviations, a.covariance.standard_deviations, rtol=1e-9)


def test_a_repeated_robot_pose_shares_its_error(monkeypatch):
    """Two images at each robot pose (re-shot: their own pixel noise, one robot error) are one draw of the
    per-image error: the budget judges each pose as one image and the sandwich sums their levers before it
    squares. Against the truth over seeded trials: the mean NEES of the default covariance stays near that of the
    poses shot once (measured 14.2 for these 8 poses, 25 trials: the per-image size is estimated from 8 poses);
    with the images taken as independent draws it is about three times as large (measured 17.2 against 52.5 over
    40 trials)."""
    import graphcal.model_choice as model_choice
    from graphcal.problem import Observation

    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=4)
    p = scene.problem
    order = np.repeat(np.arange(8), 2)
    rng = np.random.default_rng(4)
    problems = []
    for _ in range(25):
        eps = np.c_[rng.normal(0, ROT, (8, 3)), rng.normal(0, TRANS, (8, 3))]
        robot = np.array([_right(t, e) for t, e in zip(p.base_H_tool, eps)])[order]
        obs = [p.observations[i] for i in order]
        obs = [Observation(o.points_cal, o.pixels + rng.normal(0, 0.1, o.pixels.shape)) for o in obs]
        problems.append(HandEyeProblem(p.setup, p.camera, obs, robot))
    shared = [_nees(quiet_calibrate(q), scene.truth) for q in problems]
    monkeypatch.setattr(model_choice, "pose_labels", lambda poses, **_: np.arange(len(poses)))  # each its own draw
    independent = [_nees(quiet_calibrate(q), scene.truth) for q in problems]
    # chi-square(12)'s mean over 25 trials has a standard error of 1.0; the estimated size widens it.
    assert 8.0 < np.mean(shared) < 20.0, np.mean(shared)
    assert np.mean(independent) > 2.0 * np.mean(shared), (np.mean(independent), np.mean(shared))


def test_pose_labels_tell_near_identical_poses_from_distinct_ones():
    """A pose repeated within the repeatability (0.005 deg, 0.01 mm) shares its label; one 1 mm or 0.1 deg away
    does not."""
    from graphcal.repeats import pose_labels

    scene = make_scene("moving", num_images=5, pixel_noise=0.3, seed=2)
    poses = scene.problem.base_H_tool
    near = _right(poses[0], [math.radians(0.005), 0, 0, 1e-5, 0, 0])
    mm = _right(poses[0], [0, 0, 0, 1e-3, 0, 0])
    deg = _right(poses[0], [math.radians(0.1), 0, 0, 0, 0, 0])
    labels = pose_labels(np.array([*poses, near, mm, deg]))
    assert labels.tolist() == [0, 1, 2, 3, 4, 0, 5, 6]
