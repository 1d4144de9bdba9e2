"""Trust: covariance honesty, HALCON quality outputs, robust estimation, degenerate motion."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _scenes import perturb, pose_errors, tangent_error

from graphcal.calibration import calibrate
from graphcal.errors import DegenerateMotionError, GraphcalWarning
from graphcal.pose import matrix_to_pose_params
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import make_scene
from graphcal.testing import scara_scene


def _plate_first_error(result, scene):
    x_name, z_name = scene.problem.unknown_names
    return np.r_[
        tangent_error(result.poses[z_name], scene.truth[z_name]),
        tangent_error(result.poses[x_name], scene.truth[x_name]),
    ]


@pytest.mark.parametrize("sigma", [0.2, 1.0])
def test_covariance_is_honest_over_30_trials(sigma):
    """NEES of the joint 12-dof error has mean 12; each sigma matches the spread of the estimates."""
    base = make_scene("moving", num_images=12, pixel_noise=0.0, seed=100)
    nees, errors, sigmas = [], [], []
    for trial in range(30):
        # Same geometry, new noise each trial.
        rng = np.random.default_rng(1000 + trial)
        obs = [
            Observation(o.points_cal, o.pixels + rng.normal(0, sigma, o.pixels.shape))
            for o in base.problem.observations
        ]
        problem = HandEyeProblem("moving", base.problem.camera, obs, base.problem.base_H_tool)
        result = calibrate(problem, start=base.truth, pixel_sigma=sigma)
        e = _plate_first_error(result, base)
        nees.append(float(e @ np.linalg.solve(result.covariance.tangent, e)))
        errors.append(e)
        sigmas.append(result.covariance.tangent_standard_deviations)
    assert 8.5 <= np.mean(nees) <= 15.5, np.mean(nees)
    ratio = np.std(np.array(errors), axis=0) / np.mean(np.array(sigmas), axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.4), ratio


def test_a_posteriori_scale_estimates_the_noise():
    scene = make_scene("stationary", num_images=15, pixel_noise=0.5, seed=3)
    declared = calibrate(scene.problem, pixel_sigma=0.5)
    estimated = calibrate(scene.problem)
    assert declared.covariance.scale == "declared" and estimated.covariance.scale == "a-posteriori"
    assert abs(estimated.covariance.pixel_sigma - 0.5) < 0.05
    ratio = estimated.covariance.standard_deviations / declared.covariance.standard_deviations
    np.testing.assert_allclose(ratio, estimated.covariance.pixel_sigma / 0.5, rtol=1e-6)


def test_parameter_covariance_matches_finite_differences_of_the_parameters():
    """Sigma_params = J Sigma_tangent J^T with J from finite differences of the type-0 parameters (independent)."""
    scene = make_scene("moving", num_images=10, pixel_noise=0.3, seed=4)
    result = calibrate(scene.problem, pixel_sigma=0.3)
    cov = result.covariance
    jac = np.zeros((12, 12))
    h = 1e-7
    from graphcal.pose import from_pose3, to_pose3

    for block, name in enumerate(cov.names):
        pose = to_pose3(result.poses[name])
        for k in range(6):
            d = np.zeros(6)
            d[k] = h
            plus = matrix_to_pose_params(from_pose3(pose.retract(d)), 0)
            minus = matrix_to_pose_params(from_pose3(pose.retract(-d)), 0)
            diff = plus - minus
            diff[3:] = (diff[3:] + 180.0) % 360.0 - 180.0
            jac[6 * block : 6 * block + 6, 6 * block + k] = diff / (2 * h)
    expected = jac @ cov.tangent @ jac.T
    np.testing.assert_allclose(cov.parameters, expected, rtol=1e-4, atol=1e-20)
    assert cov.parameter_names[2] == f"{cov.names[0]}.tz" and cov.halcon_names[6] == "camTx"


def test_halcon_quality_outputs_and_held_parameters_have_zero_variance():
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=5)
    result = calibrate(
        scene.problem, start=scene.truth, hold={"base_H_cal": ["tz"], "cam_H_tool": ["rx"]}, pixel_sigma=0.2
    )
    sd = result.halcon_quality("standard_deviation")
    cov = result.halcon_quality("covariance")
    err = result.halcon_quality("error_pose")
    assert len(sd) == 12 and len(cov) == 144 and len(err) == 4
    assert sd[2] == 0.0 and sd[9] == 0.0  # baseTz, camRa
    assert all(v > 0 for i, v in enumerate(sd) if i not in (2, 9))
    c = np.array(cov).reshape(12, 12)
    assert np.all(c[2] == 0) and np.all(c[:, 9] == 0)
    # error_pose against an independent per-image comparison with the true plate poses' noise level: small.
    assert err[0] < 1e-3 and err[1] < 0.1 and err[2] >= err[0] and err[3] >= err[1]
    table = result.image_table()
    assert len(table) == 10 and {"image", "points", "rms_px", "max_px", "rms_sight", "downweighted"} <= set(table[0])


def _displace(scene, fraction, rng, shifts=(5, 50)):
    """Move a fraction of the marks by ``shifts`` px (default 5-50) in a random direction; return the problem and the
    moved mask."""
    obs, moved = [], []
    for o in scene.problem.observations:
        bad = rng.random(o.num_points) < fraction
        shift = rng.uniform(*shifts, o.num_points)[:, None] * _unit(rng.normal(size=(o.num_points, 2)))
        obs.append(Observation(o.points_cal, o.pixels + np.where(bad[:, None], shift, 0.0)))
        moved.append(bad)
    return HandEyeProblem(scene.problem.setup, scene.problem.camera, obs, scene.problem.base_H_tool), moved


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_robust_mode_rejects_displaced_marks(loss):
    rng = np.random.default_rng(7)
    scene = make_scene("moving", num_images=15, pixel_noise=0.2, seed=8)
    clean = calibrate(scene.problem, pixel_sigma=0.2)
    dirty, moved = _displace(scene, 0.10, rng)
    with pytest.warns(GraphcalWarning, match="down-weighted"):
        robust = calibrate(dirty, robust=loss, pixel_sigma=0.2)
    with pytest.warns(GraphcalWarning, match="robust='huber'"):
        plain = calibrate(dirty, pixel_sigma=0.2)
    for name in scene.truth:
        r_clean = pose_errors(clean.poses[name], scene.truth[name])
        r_robust = pose_errors(robust.poses[name], scene.truth[name])
        r_plain = pose_errors(plain.poses[name], scene.truth[name])
        assert r_robust[1] < 2.0 * r_clean[1] + 2e-5, (name, r_robust, r_clean)
        # 5-50 px at 0.2 px noise are gross marks (25-250 sigma): the screen leaves them out of the plain fit too.
        assert r_plain[1] < 2.0 * r_clean[1] + 2e-5, (name, r_plain, r_clean)
    flagged = [np.isin(np.arange(len(m)), p) for m, p in zip(moved, robust.outlier_points)]
    moved_all, flagged_all = np.concatenate(moved), np.concatenate(flagged)
    assert flagged_all[moved_all].mean() >= 0.95
    assert flagged_all[~moved_all].mean() <= 0.02
    # 1-3 px (5-15 sigma) stay below the screen's 20 sigma: there the robust loss does what the plain fit cannot
    # (measured: the camera's translation error 2e-5 m robust, 1.3e-4 m plain, 5e-6 m clean).
    moderate, _ = _displace(scene, 0.10, np.random.default_rng(7), shifts=(1, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        robust, plain = calibrate(moderate, robust=loss, pixel_sigma=0.2), calibrate(moderate, pixel_sigma=0.2)
    assert not [d for d in plain.diagnostics if d.code == "gross-mark"]
    for name in scene.truth:
        assert (
            pose_errors(robust.poses[name], scene.truth[name])[1] < pose_errors(plain.poses[name], scene.truth[name])[1]
        )


def test_image_with_a_wrong_robot_pose_is_flagged_and_dropped():
    scene = make_scene("stationary", num_images=12, pixel_noise=0.2, seed=9)
    robot = scene.problem.base_H_tool.copy()
    robot[[3, 7]] = robot[[7, 3]]  # two images paired with each other's robot pose
    problem = HandEyeProblem("stationary", scene.problem.camera, scene.problem.observations, robot)
    with pytest.warns(GraphcalWarning):
        flagged = calibrate(problem, robust="huber")
    assert {f.image for f in flagged.outlier_images} == {3, 7}
    with pytest.warns(GraphcalWarning, match="Dropped images 3"):
        dropped = calibrate(problem, robust="huber", drop_outlier_images=True)
    assert dropped.dropped_images == (3, 7) and 3 not in dropped.images and len(dropped.images) == 10
    for name in scene.truth:
        rot, trans = pose_errors(dropped.poses[name], scene.truth[name])
        assert np.degrees(rot) < 0.05 and trans < 0.5e-3, (name, rot, trans)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_scara_motion_holds_the_plate_offset_along_the_axis(setup):
    scene = scara_scene(setup)
    x_name, z_name = scene.problem.unknown_names
    start = {
        x_name: perturb(scene.truth[x_name], 3.0, 10.0, np.random.default_rng(2)),
        z_name: perturb(scene.truth[z_name], 3.0, 10.0, np.random.default_rng(3)),
    }
    start[z_name][2, 3] = scene.truth[z_name][2, 3]  # the true offset along the axis (base z / tool z)
    with pytest.warns(GraphcalWarning, match="baseTz"):
        result = calibrate(scene.problem, start=start)
    assert result.poses[z_name][2, 3] == start[z_name][2, 3]
    assert result.held[z_name] == ("tz",)
    for name in scene.truth:
        rot, trans = pose_errors(result.poses[name], scene.truth[name])
        assert np.degrees(rot) < 0.05 and trans < 0.5e-3, (name, np.degrees(rot), trans)
    assert result.covariance.standard_deviations[2] == 0.0


def test_scara_motion_with_closed_form_start_is_right_apart_from_the_held_direction():
    scene = scara_scene("moving")
    with pytest.warns(GraphcalWarning, match="baseTz"):
        result = calibrate(scene.problem)
    # Off along base z (plate) and the matching camera offset only: compare the rest.
    z_err = result.poses["base_H_cal"][:3, 3] - scene.truth["base_H_cal"][:3, 3]
    assert np.linalg.norm(z_err[:2]) < 0.5e-3
    rot, _ = pose_errors(result.poses["cam_H_tool"], scene.truth["cam_H_tool"])
    assert np.degrees(rot) < 0.05


def test_scara_hold_at_graphcals_own_start_is_an_error_and_at_the_users_a_warning():
    # The closed-form start along the axis is arbitrary: the camera's translation along it is off by as much,
    # outside its sigmas (the covariance leaves the held direction out), so the result must not be trusted.
    scene = scara_scene("moving")
    with pytest.warns(GraphcalWarning, match="closed-form guess"):
        own = calibrate(scene.problem)
    (held,) = [d for d in own.diagnostics if d.code == "held-single-axis"]
    assert held.severity == "error" and not own.trusted
    # The camera's translation error against its sigmas (parameters in HALCON order: tx ty tz rx ry rz per pose).
    names, sd = own.covariance.names, own.covariance.standard_deviations
    cam = 6 * names.index("cam_H_tool")
    _, cam_off = pose_errors(own.poses["cam_H_tool"], scene.truth["cam_H_tool"])
    assert cam_off > 10 * np.linalg.norm(sd[cam : cam + 3])
    given = calibrate(scene.problem, start={"base_H_cal": scene.truth["base_H_cal"]})
    (held,) = [d for d in given.diagnostics if d.code == "held-single-axis"]
    assert held.severity == "warning" and given.trusted
    assert "closed-form guess" not in held.message


def test_pure_translations_raise_unless_held():
    scene = scara_scene("moving", rotate=False)
    with pytest.raises(DegenerateMotionError, match="not observable"):
        calibrate(scene.problem, start=scene.truth)
    held = calibrate(scene.problem, start=scene.truth, hold={"base_H_cal": ["tx", "ty", "tz"]})
    for name in scene.truth:
        rot, trans = pose_errors(held.poses[name], scene.truth[name])
        assert np.degrees(rot) < 0.05 and trans < 0.5e-3


def test_healthy_data_raise_no_warning():
    import warnings

    for setup in ("moving", "stationary"):
        for seed in range(3):
            scene = make_scene(setup, num_images=20, pixel_noise=0.2, seed=seed)
            with warnings.catch_warnings():
                warnings.simplefilter("error", GraphcalWarning)
                result = calibrate(scene.problem)
            assert result.warnings == ()


def test_scara_motion_is_recognised_through_robot_pose_noise():
    from _scenes import exp_so3

    scene = scara_scene("moving", seed=4)
    rng = np.random.default_rng(5)
    robot = scene.problem.base_H_tool.copy()
    for h in robot:
        h[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0, np.radians(0.1), 3))
        h[:3, 3] += rng.normal(0, 0.0002, 3)
    problem = HandEyeProblem("moving", scene.problem.camera, scene.problem.observations, robot)
    start = dict(scene.truth)
    with pytest.warns(GraphcalWarning, match="baseTz"):
        result = calibrate(problem, start=start)
    assert result.motion.kind == "single_axis"
    assert result.poses["base_H_cal"][2, 3] == start["base_H_cal"][2, 3]
    assert np.linalg.norm(result.poses["base_H_cal"][:2, 3] - scene.truth["base_H_cal"][:2, 3]) < 2e-3
