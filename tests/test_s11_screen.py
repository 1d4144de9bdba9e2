"""Session 11's plate poses (graphcal/planar_pnp.py) on flat arrays, against the former code and the minimum.

* The refinement's passes on coordinate planes against the former code (``_former_refine``, main at 21a3e93): bit
  for bit, on synthetic scenes with and without noise, from perturbed starts.
* The batched PnP poses against the minimum of the squared ideal-coordinate distances, found independently here by
  Gauss-Newton with the exponential and the plain normal equations (numpy's solve, syrk's J J^T) run to steps of
  1e-14: the batch stops at steps below 1e-8, each step a fraction rho of the last (0.02-0.15 seen), so within
  ``rho / (1 - rho) 1e-8`` of it: bound 3e-9 (rotation entries and metres; measured 6e-11 on the synthetic scenes,
  1.9e-10 on rct_test_set_10x10_eye_in_hand). calibrate() from those exact minima agrees with calibrate() from the
  batch's poses within the solver's own stopping (the test's docstring).
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import PinholeCamera
from graphcal.initialize import _ideal_coordinates
from graphcal.planar_pnp import _refine, _solve_or_nan, planar_poses
from graphcal.problem import Observation
from graphcal.synthetic import make_scene
from graphcal.transforms import exp_se3

# The PnP poses' distance from the minimum (module docstring)
POSE_BOUND = 3e-9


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


def _former_refine(pose, pts, uv):
    """planar_pnp._refine as it was at 21a3e93 (the Jacobian's rows written into strided slices in place)."""
    from graphcal.transforms import exp_se3 as exp

    _all, _any, _largest = np.logical_and.reduce, np.logical_or.reduce, np.maximum.reduce
    pose = pose.copy()
    m, n = uv.shape[:2]
    points = np.ones((m, 4, n))
    points[:, :3] = pts.transpose(0, 2, 1)
    measured = np.ascontiguousarray(uv.transpose(0, 2, 1))
    converged, broken = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    jac = np.empty((m, 6, 2, n))
    jac[:, 4, 0] = jac[:, 3, 1] = 0.0
    res = np.empty((m, 2, n))
    rows = np.arange(m)
    at, at_points, at_measured = pose, points, measured
    for _ in range(30):
        k = len(rows)
        q = at[:, :3] @ at_points
        iz = 1.0 / q[:, 2]
        projected = q[:, :2] * iz[:, None]
        pu, pv = projected[:, 0], projected[:, 1]
        j = jac[:k]
        np.multiply(pu, pv, out=j[:, 1, 1])
        np.negative(j[:, 1, 1], out=j[:, 0, 0])
        np.multiply(pu, pu, out=j[:, 1, 0])
        j[:, 1, 0] += 1.0
        np.multiply(pv, pv, out=j[:, 0, 1])
        np.subtract(-1.0, j[:, 0, 1], out=j[:, 0, 1])
        np.negative(pv, out=j[:, 2, 0])
        j[:, 2, 1] = pu
        j[:, 3, 0] = j[:, 4, 1] = iz
        np.multiply(projected, iz[:, None], out=j[:, 5])
        np.negative(j[:, 5], out=j[:, 5])
        r = res[:k]
        np.subtract(at_measured, projected, out=r)
        a = j.reshape(k, 6, 2 * n)
        step = _solve_or_nan(a @ a.transpose(0, 2, 1), (a @ r.reshape(k, 2 * n, 1))[:, :, 0])
        finite = np.isfinite(step)
        bad = None if _all(finite, axis=None) else ~_all(finite, axis=1)
        if bad is not None:
            step[bad] = 0.0
            broken[rows[bad]] = True
        at = exp(step) @ at
        stop = _largest(np.abs(step), axis=1) < 1e-8
        if bad is not None:
            stop |= bad
        if _any(stop):
            pose[rows] = at
            converged[rows[stop if bad is None else stop & ~bad]] = True
            if _all(stop):
                break
            keep = ~stop
            rows, at, at_points, at_measured = rows[keep], at[keep], at_points[keep], at_measured[keep]
    else:
        pose[rows] = at
    z = (pose[:, 2:3, :3] @ pts.transpose(0, 2, 1))[:, 0] + pose[:, 2, 3:]
    return pose, converged & ~broken, _all(z > 0.0, axis=1)


@pytest.mark.parametrize("noise", [0.0, 0.6])
def test_the_refinement_on_planes_is_the_former_one_bit_for_bit(noise):
    rng = np.random.default_rng(21)
    for seed, setup in ((1, "moving"), (2, "stationary"), (3, "moving")):
        scene = make_scene(setup, num_images=12, seed=seed, pixel_noise=max(noise, 1e-12))
        obs = scene.problem.observations
        pts = np.array([o.points_cal for o in obs], dtype=float)
        uv = np.array(_ideal_coordinates(scene.problem.camera, [o.pixels for o in obs]))
        start = exp_se3(rng.normal(size=(len(pts), 6)) * 1e-3) @ planar_poses(list(pts), list(uv))[0]
        with np.errstate(all="ignore"):
            got = _refine(start, pts, uv)
            former = _former_refine(start, pts, uv)
        for a, b in zip(got, former):
            assert a.tobytes() == b.tobytes()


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
    largest entry, the budget's test statistics within 1e-4 relative (measured here 3e-15, 1.4e-12 and 2e-8). How
    far a calibration moves with its PnP poses' last digits: the solver's own stopping (docs/benchmarks.md,
    s11-screen: main moves by up to 4.8e-10, 1.6e-8 and 1e-5 on 24 scenes when its PnP translations move by 1e-12
    relative)."""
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
