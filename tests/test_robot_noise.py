"""Noisy robot poses (errors in variables) and the estimate of the robot's noise."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import exp_so3, pose_errors

from graphcal.calibration import calibrate
from graphcal.errors import GraphcalWarning, InputError
from graphcal.problem import HandEyeProblem
from graphcal.synthetic import make_scene


def _noisy_robot(scene, rot_sigma, trans_sigma, rng):
    robot = scene.problem.base_H_tool.copy()
    for h in robot:
        h[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0, rot_sigma, 3))
        h[:3, 3] += rng.normal(0, trans_sigma, 3)
    return HandEyeProblem(scene.problem.setup, scene.problem.camera, scene.problem.observations, robot)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_noisy_robot_model_beats_exact_model_and_estimates_the_noise(setup):
    rot_sigma, trans_sigma = np.radians(0.1), 0.001
    exact_err, noisy_err, estimates = [], [], []
    for trial in range(6):
        scene = make_scene(setup, num_images=20, pixel_noise=0.2, seed=200 + trial)
        problem = _noisy_robot(scene, rot_sigma, trans_sigma, np.random.default_rng(trial))
        with pytest.warns(GraphcalWarning, match="does not fit the data"):
            exact = calibrate(problem, pixel_sigma=0.2)
        noisy = calibrate(problem, pixel_sigma=0.2, robot_noise=(rot_sigma, trans_sigma), estimate_robot_noise=True)
        exact_err.append(sum(pose_errors(exact.poses[n], scene.truth[n])[1] for n in scene.truth))
        noisy_err.append(sum(pose_errors(noisy.poses[n], scene.truth[n])[1] for n in scene.truth))
        estimates.append((noisy.robot_noise.rotation_sigma, noisy.robot_noise.translation_sigma))
        assert noisy.robot_noise.estimated and noisy.robot_noise.corrections.shape == (20, 6)
    assert np.median(noisy_err) < np.median(exact_err)
    est = np.median(np.array(estimates), axis=0)
    assert abs(est[0] / rot_sigma - 1) < 0.3 and abs(est[1] / trans_sigma - 1) < 0.3, est


def test_exact_robot_poses_with_the_noisy_model_agree_with_the_exact_model():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=5)
    exact = calibrate(scene.problem, pixel_sigma=0.2)
    # A very accurate robot: the priors pin the robot poses and the answer is the exact-robot one.
    tight = calibrate(scene.problem, pixel_sigma=0.2, robot_noise=(1e-7, 1e-7))
    for name in scene.truth:
        rot, trans = pose_errors(tight.poses[name], exact.poses[name])
        assert rot < 1e-6 and trans < 1e-6


def test_bad_robot_noise():
    scene = make_scene("moving", num_images=4, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match="robot_noise"):
        calibrate(scene.problem, robot_noise=(0.0, 0.001))


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_robot_factor_cache_serves_only_rows_whose_own_robot_pose_matches(setup):
    # A factor's callback compares X, Z and its own robot pose only: after one robot pose changes, the other
    # factors are served from the cache, the changed one re-evaluates; every error equals a fresh batch's.
    import gtsam

    from graphcal.engine import X_KEY, Z_KEY, PoseUnknown
    from graphcal.engine.keys import robot_key
    from graphcal.engine.terms.robot_marks import RobotChainBatch, robot_image_factors
    from graphcal.pose import PoseType

    scene = make_scene(setup, num_images=5, pixel_noise=0.2, seed=4)
    p = scene.problem
    x_name, z_name = p.unknown_names
    x = PoseUnknown(x_name, scene.truth[x_name], PoseType.from_code(0))
    z = PoseUnknown(z_name, scene.truth[z_name], PoseType.from_code(0))
    keys = [robot_key(i) for i in range(5)]
    points = [o.points_cal for o in p.observations]
    marks = [o.pixels for o in p.observations]

    def batch_and_factors():
        b = RobotChainBatch(p.camera, p.chain, points, marks, x, z, 0.2, keys)
        return b, robot_image_factors(b, X_KEY, Z_KEY)

    values = gtsam.Values()
    x.values_insert(values, X_KEY, x.initial_value())
    z.values_insert(values, Z_KEY, z.initial_value())
    for k, t in zip(keys, p.base_H_tool):
        values.insert(k, gtsam.Pose3(t))
    batch, factors = batch_and_factors()
    before = [f.error(values) for f in factors]
    moved = gtsam.Values(values)
    moved.update(keys[2], values.atPose3(keys[2]).retract(np.array([1e-3, 0, 0, 0, 2e-3, 0])))
    after = [f.error(moved) for f in factors]  # factor 0 is served from the cache, factor 2 re-evaluates
    fresh = [f.error(moved) for f in batch_and_factors()[1]]
    np.testing.assert_allclose(after, fresh, rtol=1e-13)
    assert after[2] != pytest.approx(before[2], rel=1e-6)
    np.testing.assert_allclose([after[i] for i in (0, 1, 3, 4)], [before[i] for i in (0, 1, 3, 4)], rtol=1e-13)
    # The whole-batch check (no image) sees the change too.
    batch.ensure_values(values, X_KEY, Z_KEY, jacobians=False)
    np.testing.assert_allclose(np.sqrt(batch.sq_norms), np.sqrt(2 * np.array(before)), rtol=1e-12)
