"""Session 11's faster plate poses (graphcal/planar_pnp.py) against independent references.

* ``planar_pnp.moved_poses``, the Gauss-Newton's retraction (a Cayley rotation, then the shift), against the Cayley
  transform computed as a matrix quotient ``(I - K/2)^-1 (I + K/2)`` and against the SE(3) exponential it replaces:
  orthonormal to rounding, the identity for a zero step, the exponential's to first order (the difference below
  ``|step|^2``, the translation's ``w x v / 2`` term).
* The batched PnP poses against the minimum of the squared ideal-coordinate distances, found independently here by
  Gauss-Newton with the exponential and the plain normal equations (numpy's solve, syrk's J J^T) run to steps of
  1e-14: the batch stops at steps below 1e-8, each step a fraction rho of the last (0.02-0.15 seen), so within
  ``rho / (1 - rho) 1e-8`` of it: bound 3e-9 (rotation entries and metres; measured 6e-11 on the synthetic scenes,
  1.4e-9 on rct_test_set_10x10_eye_in_hand, where main's stopped 1.9e-10 from it; the two 1.2e-9 apart).
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import PinholeCamera
from graphcal.initialize import _ideal_coordinates
from graphcal.planar_pnp import moved_poses, planar_poses
from graphcal.problem import Observation
from graphcal.synthetic import make_scene
from graphcal.transforms import exp_se3

# The PnP poses' distance from the minimum (module docstring)
POSE_BOUND = 3e-9


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def test_the_retraction_is_the_cayley_rotation_then_the_shift():
    rng = np.random.default_rng(11)
    pose = exp_se3(rng.normal(size=(30, 6)))
    for scale in (1.0, 1e-2, 1e-5, 1e-9, 0.0):
        step = rng.normal(size=(30, 6)) * scale
        moved = moved_poses(step, pose)
        for s, h, got in zip(step, pose, moved):
            k = _skew(s[:3])
            cayley = np.linalg.solve(np.eye(3) - k / 2, np.eye(3) + k / 2)
            expected = np.eye(4)
            expected[:3, :3], expected[:3, 3] = cayley, s[3:]
            assert np.abs(got - expected @ h).max() <= 1e-14 * max(1.0, np.abs(h).max())
        rot = moved[:, :3, :3]
        assert np.abs(rot @ rot.transpose(0, 2, 1) - np.eye(3)).max() <= 1e-15
        assert np.array_equal(moved[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (30, 1)))


def test_the_retraction_is_the_exponential_to_first_order():
    rng = np.random.default_rng(12)
    pose = exp_se3(rng.normal(size=(20, 6)))
    assert np.array_equal(moved_poses(np.zeros((20, 6)), pose), pose)
    for scale in (1e-2, 1e-4, 1e-6, 1e-8):
        step = rng.normal(size=(20, 6)) * scale
        size = np.abs(step).max(axis=1)
        gap = np.abs(moved_poses(step, pose) - exp_se3(step) @ pose).max(axis=(1, 2))
        # (second order: |w| |v| / 2 in the translation, times the pose's entries of at most a few; plus rounding)
        assert (gap <= 3.0 * size**2 * np.abs(pose).max() + 1e-15).all(), (scale, (gap / size**2).max())


def _minimum(points: np.ndarray, uv: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The minimum of the squared ideal-coordinate distances of one image by plain Gauss-Newton from ``start``
    (the exponential, numpy's solve), to steps of 1e-14."""
    pose = start.copy()
    for _ in range(60):
        q = points @ pose[:3, :3].T + pose[:3, 3]
        x, y, z = q.T
        u, v = x / z, y / z
        rows = np.zeros((len(q), 2, 6))  # d (u, v) / d [w, t] of a left perturbation: rows [q x a, a]
        rows[:, 0, 3], rows[:, 0, 5] = 1 / z, -u / z
        rows[:, 1, 4], rows[:, 1, 5] = 1 / z, -v / z
        rows[:, :, :3] = np.cross(q[:, None, :], rows[:, :, 3:])
        jac, res = rows.reshape(-1, 6), (uv - np.c_[u, v]).reshape(-1)
        step = np.linalg.solve(jac.T @ jac, jac.T @ res)
        pose = exp_se3(step[None])[0] @ pose
        if np.abs(step).max() < 1e-14:
            break
    return pose


def _cases(data_dir):
    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    pinhole = PinholeCamera(k, np.zeros(5), 1280, 1024)
    for setup, seed in (("moving", 11), ("stationary", 3), ("moving", 5)):
        yield make_scene(setup, camera=pinhole, num_images=20, seed=seed).problem
    yield make_scene("moving", num_images=12, seed=2, max_tilt_deg=3.0).problem  # near face-on (a flat sum)
    for name in ("visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand"):
        yield real_problem(data_dir, name)


def test_the_batched_poses_are_the_minimum_within_the_bound(data_dir):
    for problem in _cases(data_dir):
        obs = [o for o in problem.observations if isinstance(o, Observation)]
        points = [np.asarray(o.points_cal, dtype=float) for o in obs]
        ideal = _ideal_coordinates(problem.camera, [o.pixels for o in obs])
        poses, served = planar_poses(points, ideal)
        assert served.all()
        for p, uv, pose in zip(points, ideal, poses):
            best = _minimum(p, uv, pose)
            assert np.abs(pose - best).max() <= POSE_BOUND, np.abs(pose - best).max()


@pytest.mark.parametrize("scale", [1.0, 1e-3])
def test_a_singular_image_in_the_batch_is_not_served_and_the_others_are(scale):
    """A plate seen edge-on (every point on one line of sight plane) leaves its systems singular: NaN rows from the
    solve (under planar_poses' error state), that image not served, the others as alone."""
    scene = make_scene("moving", num_images=4, seed=7)
    obs = scene.problem.observations
    points = [np.asarray(o.points_cal, dtype=float) * scale for o in obs]
    ideal = _ideal_coordinates(scene.problem.camera, [o.pixels for o in obs])
    ideal[1] = np.zeros_like(ideal[1])  # every mark at one point: no homography
    poses, served = planar_poses(points, ideal)
    assert served.tolist() == [True, False, True, True]
    alone, _ = planar_poses([points[0], points[2], points[3]], [ideal[0], ideal[2], ideal[3]])
    assert np.abs(poses[[0, 2, 3]] - alone).max() <= 1e-15 * max(1.0, scale)


def _exact_planar_poses(points_cal, ideal):
    """planar_pnp.planar_poses with each served pose refined on to the minimum (:func:`_minimum`): the PnP poses
    the batch approximates to its stopping rule."""
    poses, served = planar_poses(points_cal, ideal)
    exact = poses.copy()
    for i in np.flatnonzero(served).tolist():
        exact[i] = _minimum(np.asarray(points_cal[i], dtype=float), np.asarray(ideal[i], dtype=float), poses[i])
    return exact, served


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_calibrate_from_the_exact_minimum_agrees_within_the_bound(monkeypatch, setup):
    """calibrate() from the batch's PnP poses against calibrate() from the exact minimum of each image's distances
    (the PnP poses 1e-10 apart): the model, every diagnostic's code and message (their printed numbers) and the
    test verdicts the same; the final poses within 1e-9 (m, rotation entries), their covariance within 1e-8 of its
    largest entry, the budget's test statistics within 1e-4 relative. Measured here 3e-15, 1.4e-12 and 2e-8; the
    bounds are those of docs/benchmarks.md's s11-screen section, where 24 scenes through main and this branch
    moved by up to 6.9e-10, 2.0e-9 and 1.7e-5 (the solver's own stopping and the rounding-sensitive camera-alone
    test: main itself moves by 4.8e-10, 1.6e-8 and 1e-5 when its PnP translations move by 1e-12 relative)."""
    import graphcal.initialize as initialize
    from graphcal import calibrate

    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    camera = PinholeCamera(k, np.zeros(5), 1280, 1024)
    results = []
    for route in (planar_poses, _exact_planar_poses):
        monkeypatch.setattr(initialize, "planar_poses", route)
        problem = make_scene(setup, camera=camera, num_images=20, seed=11).problem  # (fresh: no cached poses)
        results.append(calibrate(problem))
    fast, exact = results
    assert fast.model == exact.model
    assert [(d.code, d.message()) for d in fast.diagnostics] == [(d.code, d.message()) for d in exact.diagnostics]
    for name in fast.poses:
        assert np.abs(fast.poses[name] - exact.poses[name]).max() <= 1e-9, name
    a, b = fast.covariance.tangent, exact.covariance.tangent
    assert np.abs(a - b).max() <= 1e-8 * np.abs(b).max()
    tests_a, tests_b = fast.error_budget.tests, exact.error_budget.tests
    assert [t.present for t in tests_a] == [t.present for t in tests_b]
    for ta, tb in zip(tests_a, tests_b):
        assert abs(ta.statistic - tb.statistic) <= 1e-4 * max(abs(tb.statistic), 1e-12), (ta.label, ta.statistic)
