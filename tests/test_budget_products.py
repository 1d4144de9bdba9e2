"""The error budget's products formed once (issue 17, session 9) against the former formulas, kept here.

What changed, and the bound each is held to (relative to the largest entry of the quantity compared; measured on
the scenes below and on the ten real sets against the former code, in docs/benchmarks.md's last section):

* The sandwich's bread and meat from products formed once per fit (:class:`graphcal.sandwich.SandwichParts`:
  the marks' information as one product of the stacked rows, the levers' squares per component) instead of
  einsums per call: the same sums in another order. Covariances within 1e-9, the covariance shares within 1e-9
  (measured: 2e-10 of the largest entry on the real sets, where the bread's condition number amplifies the
  rounding of the marks' information).
* The camera-in-chain score statistic reads those products: within 1e-6, its former bound
  (tests/test_computed_once.py; measured 1.3e-8).
* A new image's expected mark error from 6 x 6 Gram matrices of the marks' perturbation rows instead of the
  (M, 2N, 12) Jacobians, and for the budget's pooled figure the traces summed over the images first: within
  1e-11 (measured 3e-13).
* The unseen per-image error's size (:func:`graphcal.detectable._half_power_variance`): the root bracketed next to
  a median approximation and found to 1e-12 in the power, where the former search stopped at 1e-9: within 1e-8
  relative (measured 1.6e-9: the former root's own tolerance).
* ``f_isf``'s Newton iteration from the Wilson-Hilferty quantile instead of the exact chi-square one: within
  1e-12 (both converge to the same root).
* ``pose_labels`` without ``find_repeats``' record, and the camera tests' batch sharing the solve's arrays of the
  marks: the same values exactly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import gtsam
import numpy as np
import pytest
from _scenes import noisy_robot, quiet_calibrate

from graphcal import PinholeCamera, _distributions, budget_result, detectable, model_choice, prediction
from graphcal import calibration as calibration_module
from graphcal.repeats import find_repeats, pose_labels
from graphcal.sandwich import sandwich
from graphcal.synthetic import make_scene

COVARIANCE_BOUND = 1e-9
CHAIN_TEST_BOUND = 1e-6
PREDICTION_BOUND = 1e-11
UNSEEN_BOUND = 1e-8


# ------------------------------------------------------------------------------------------ the former code
def _former_sandwich(pose, params, robot_map, rot_var, trans_var, pixel_var, other_info=None, pose_group=None):
    h_marks = np.einsum("mki,mkj->ij", params, params)
    cross = np.einsum("mki,mkj->mij", pose, params)
    other = 0.0 if other_info is None else other_info
    lever = np.einsum("mji,mjk->mik", robot_map, cross)
    if pose_group is not None:
        grouped = np.zeros((int(pose_group.max()) + 1,) + lever.shape[1:])
        np.add.at(grouped, pose_group, lever)
        lever = grouped
    d = np.array([rot_var] * 3 + [trans_var] * 3)
    s = np.einsum("mki,k,mkj->ij", lever, d, lever)
    return h_marks + other, pixel_var * h_marks + other + s


def _former_half_power_variance(a, b, pixel_var, d1, d2, alpha, critical=None):
    critical = _former_f_isf(alpha, d1, d2)  # (the caller's critical value ignored: the former quantile's own)

    def power(var):
        mean = pixel_var * d1 + var * a
        spread = 2.0 * (pixel_var**2 * d1 + 2.0 * pixel_var * var * a + var**2 * b)
        return _distributions.f_sf(critical * pixel_var * d1 / mean, 2.0 * mean**2 / spread, d2)

    lo, hi = math.log(1e-6 * pixel_var * d1 / a), math.log(1e6 * pixel_var * d1 / a)
    f_lo, f_hi = power(math.exp(lo)) - 0.5, power(math.exp(hi)) - 0.5
    if f_lo >= 0.0 or f_hi <= 0.0:
        return math.exp(lo if f_lo >= 0.0 else hi)
    side = 0
    for _ in range(60):
        u = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_u = power(math.exp(u)) - 0.5
        if abs(f_u) < 1e-9 or hi - lo < 1e-9:
            return math.exp(u)
        if f_u > 0.0:
            hi, f_hi = u, f_u
            f_lo = 0.5 * f_lo if side == -1 else f_lo
            side = -1
        else:
            lo, f_lo = u, f_u
            f_hi = 0.5 * f_hi if side == 1 else f_hi
            side = 1
    return math.exp(u)


def _former_f_isf(q, dfn, dfd):
    if q > 0.5:
        return 1.0 / _former_f_isf(1.0 - q, dfd, dfn)
    upper = q < 0.5
    target = math.log(q if upper else 1.0 - q)
    u = math.log(max(_distributions.chi2_isf(q, dfn) / dfn, 1e-300))
    for _ in range(200):
        x = math.exp(u)
        tail = _distributions.f_sf(x, dfn, dfd)
        tail = tail if upper else 1.0 - tail
        if tail <= 0.0:
            u += -1.0 if upper else 1.0
            continue
        density = _distributions._f_log_density(x, dfn, dfd)
        slope = math.exp(math.log(x) + density - math.log(tail)) * (-1.0 if upper else 1.0)
        step = max(min((math.log(tail) - target) / slope, 2.0), -2.0)
        u -= step
        if abs(step) <= 1e-14:
            break
    return math.exp(u)


def _former_pose_labels(base_H_tool):
    first = np.arange(len(base_H_tool))
    for g in find_repeats(base_H_tool).poses:
        first[list(g)] = min(g)
    return np.unique(first, return_inverse=True)[1].astype(int).reshape(-1)


# ------------------------------------------------------------------------------------------ scenes
def _pinhole(n, seed, setup="moving"):
    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    return make_scene(setup, camera=PinholeCamera(k, np.zeros(5), 1280, 1024), num_images=n, seed=seed).problem


def _repeated(problem):
    """Images 0 and 1 re-shot at one robot pose (their marks differ: not copies)."""
    robot = problem.base_H_tool.copy()
    robot[1] = robot[0]
    return replace(problem, base_H_tool=robot)


SCENES = {
    "pinhole, pixel noise (bench/job.py)": (lambda: _pinhole(20, 11), {}),
    "division camera, stationary": (lambda: make_scene("stationary", num_images=12, seed=3).problem, {}),
    "per-image error, stationary": (lambda: noisy_robot(make_scene("stationary", num_images=14, seed=8).problem), {}),
    "robot noise": (
        lambda: noisy_robot(make_scene("moving", num_images=12, seed=6).problem),
        {"estimate_robot_noise": True},
    ),  # fmt: skip
    "refined camera": (lambda: make_scene("moving", num_images=12, seed=7).problem, {"refine_intrinsics": True}),
    "huber": (lambda: make_scene("moving", num_images=15, seed=2).problem, {"robust": "huber"}),
    "per-image model forced": (lambda: make_scene("moving", num_images=12, seed=6).problem, {"model": "per-image"}),
    "four images (per-image-unseen)": (lambda: make_scene("moving", num_images=4, pixel_noise=4.0, seed=4).problem, {}),
}


def _former_paths(m):
    """calibrate() with the former formulas in place of the new ones."""

    def former_parts(cross, h_marks, robot_map, pose_group=None):
        lever = np.einsum("mji,mjk->mik", robot_map, cross)
        if pose_group is not None:
            grouped = np.zeros((int(pose_group.max()) + 1,) + lever.shape[1:])
            np.add.at(grouped, pose_group, lever)
            lever = grouped
        rot = np.einsum("mki,mkj->ij", lever[:, :3], lever[:, :3])
        trans = np.einsum("mki,mkj->ij", lever[:, 3:], lever[:, 3:])
        return model_choice.SandwichParts(h_marks, rot, trans)

    m.setattr(model_choice, "marks_gram", lambda params: np.einsum("mki,mkj->ij", params, params))
    m.setattr(model_choice, "sandwich_parts", former_parts)
    m.setattr(prediction, "_expected_mark_errors", prediction._expected_from_jacobians)
    m.setattr(prediction, "_expected_square_sum", _former_square_sum)
    m.setattr(detectable, "_half_power_variance", _former_half_power_variance)


def _former_square_sum(result, points, counts, middles, base_H_tool, grams=None, terms=None, information=None):
    """The former sum from the marks' Jacobians, with the chain poses the prediction forms when none is handed
    back (None)."""
    errors = np.array(prediction._expected_from_jacobians(result, points, counts, base_H_tool))
    return float(np.sum(errors**2 * counts)), None


def _close(a, b, bound):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.abs(b).max()), 1e-300) if b.size else 1.0
    return bool(np.all(np.abs(a - b) <= bound * scale) or np.array_equal(a, b, equal_nan=True))


@pytest.mark.parametrize("name", list(SCENES))
def test_calibrate_matches_the_former_formulas_within_the_bounds(monkeypatch, name):
    build, options = SCENES[name]
    problem = build()
    new = quiet_calibrate(problem, **options)
    with monkeypatch.context() as m:
        _former_paths(m)
        old = quiet_calibrate(problem, **options)
    assert new.model == old.model
    for pose in new.unknown_names:
        assert np.array_equal(new.poses[pose], old.poses[pose]), pose
    assert [d.message for d in new.diagnostics] == [d.message for d in old.diagnostics]
    for field in ("covariance", "pixel_covariance"):
        a, b = getattr(new, field), getattr(old, field)
        if b is not None:
            assert _close(a.tangent, b.tangent, COVARIANCE_BOUND), field
    budget_new, budget_old = new.error_budget, old.error_budget
    if budget_old is None:
        return
    for f in dataclasses.fields(budget_old):
        a, b = getattr(budget_new, f.name), getattr(budget_old, f.name)
        if f.name == "tests":
            for x, y in zip(a, b):
                assert (x.label, x.present, x.dof, x.left_out) == (y.label, y.present, y.dof, y.left_out)
                bound = CHAIN_TEST_BOUND if x.label == "camera in chain" else COVARIANCE_BOUND
                assert _close(x.statistic, y.statistic, bound), (x.label, x.statistic, y.statistic)
                assert _close(x.p_value, y.p_value, bound), (x.label, x.p_value, y.p_value)
        elif isinstance(b, float):
            assert _close(a, b, COVARIANCE_BOUND), f.name
        elif hasattr(b, "keys"):
            assert set(a) == set(b) and all(_close(a[k], b[k], COVARIANCE_BOUND) for k in b), f.name
        else:
            assert a == b, f.name
    for d_new, d_old in zip(new.diagnostics, old.diagnostics):
        for key, value in d_old.parameters.items():
            if isinstance(value, float):
                assert _close(d_new.parameters[key], value, UNSEEN_BOUND), (d_old.code, key)


def test_the_sandwich_parts_are_the_former_sandwich():
    rng = np.random.default_rng(1)
    m, n = 9, 12
    pose, params = rng.normal(size=(m, 7, 6)), rng.normal(size=(m, 7, n))
    robot_map, other = rng.normal(size=(m, 6, 6)), rng.normal(size=(n, n))
    for group in (None, np.arange(m), np.array([0, 1, 1, 2, 3, 3, 3, 4, 5])):
        for rot, trans in ((0.0, 0.0), (2e-6, 0.0), (3e-7, 4e-6)):
            h, meat = sandwich(pose, params, robot_map, rot, trans, 0.7, other, group)
            h_old, meat_old = _former_sandwich(pose, params, robot_map, rot, trans, 0.7, other, group)
            assert _close(h, h_old, 1e-14) and _close(meat, meat_old, 1e-14)


def test_the_gram_form_of_the_expected_mark_errors_is_the_jacobians():
    # Pixel noise alone, a per-image error, a stationary camera, and images with different numbers of marks.
    for problem, options in (
        (_pinhole(15, 4), {}),
        (noisy_robot(make_scene("moving", num_images=12, seed=6).problem), {"model": "per-image"}),
        (noisy_robot(make_scene("stationary", num_images=14, seed=8).problem), {"model": "per-image"}),
    ):
        result = quiet_calibrate(problem, **options)
        points = [o.points_cal[: 49 - 3 * (i % 4)] for i, o in enumerate(problem.observations)]
        padded, counts = prediction._padded(points)
        robot = problem.base_H_tool
        new = prediction._expected_mark_errors(result, padded, counts, robot)
        old = prediction._expected_from_jacobians(result, padded, counts, robot)
        assert _close(new, old, PREDICTION_BOUND), (np.max(np.abs(np.subtract(new, old))), problem.setup)
        pooled, chain = prediction._expected_square_sum(result, padded, counts, problem.chain_middles, robot)
        assert _close(pooled, _former_square_sum(result, padded, counts, None, robot)[0], PREDICTION_BOUND)
        # The chain poses it hands back are the prediction's former (X @ A_i) @ Z, bit for bit.
        assert np.array_equal(chain, result.camera_pose @ problem.chain_middles @ result.plate_pose)


def test_the_unseen_error_s_root_is_the_former_one():
    rng = np.random.default_rng(2)
    for m in (4, 5, 10, 20, 200, 1000):
        d1, d2 = 6 * m - 12, 2 * 49 * m - 6 * m
        for pixel_var in (1.0, 0.04, 2.3):
            a = rng.uniform(1e2, 1e6) * m
            b = a * a / m * rng.uniform(0.2, 3.0)
            new = detectable._half_power_variance(a, b, pixel_var, d1, d2, 0.01)
            old = _former_half_power_variance(a, b, pixel_var, d1, d2, 0.01)
            assert abs(new - old) <= UNSEEN_BOUND * old, (m, pixel_var, new, old)


def test_the_f_quantile_from_its_new_start_is_the_former_one():
    for q in (1e-8, 1e-4, 0.01, 0.3, 0.5, 0.7, 0.99):
        for dfn, dfd in ((1, 1), (2, 5), (9, 1840), (108, 1840), (1188, 18400), (5988, 92000), (20000, 3)):
            new, old = _distributions.f_isf(q, dfn, dfd), _former_f_isf(q, dfn, dfd)
            assert abs(new - old) <= 1e-12 * old, (q, dfn, dfd, new, old)


def test_pose_labels_are_the_former_ones():
    problem = make_scene("moving", num_images=12, seed=3).problem
    robot = problem.base_H_tool.copy()
    assert np.array_equal(pose_labels(robot), np.arange(12))
    robot[4], robot[9], robot[10] = robot[1], robot[3], robot[1]
    expected = _former_pose_labels(robot)
    assert np.array_equal(pose_labels(robot), expected)
    assert np.array_equal(pose_labels(robot, checked=True), expected)
    assert len(np.unique(expected)) == 9


def test_the_camera_tests_batch_shares_the_solve_s_marks_and_leaves_them_as_they_were(monkeypatch):
    """The camera tests on the solve's shared marks against a batch built from the term, as before. The built
    route also forms the camera-alone Gram matrix at the own fits' poses, as before, where the shared one reads
    the own fits' last rows (session 11, branch s11-after): that statistic and p-value within 1e-8 relative
    (measured 1.3e-11 at most, tests/test_after_routes.py), the camera-in-chain test the same bits."""
    problem = _pinhole(12, 5)
    captured = {}
    tests = model_choice.intrinsics_tests

    def capture(marks, solution, fit, assessment):
        captured["batch"] = marks.batch
        captured["before"] = {k: v.copy() for k, v in vars(marks.batch).items() if isinstance(v, np.ndarray)}
        out = tests(marks, solution, fit, assessment)
        with monkeypatch.context() as m:  # the batch built from the term, as before
            m.setattr(model_choice.IntrinsicsChainBatch, "sharing", None)
            m.setattr(model_choice, "_camera_batch", _built_camera_batch)
            m.setattr(model_choice, "_own_gram", lambda batch, systems, model: batch.gram_at_poses(systems.own))
            captured["built"] = tests(marks, solution, fit, assessment)
        return out

    monkeypatch.setattr(calibration_module, "intrinsics_tests", capture)
    shared = quiet_calibrate(problem).error_budget.tests[1:3]
    batch = captured["batch"]
    for key, value in captured["before"].items():
        assert np.array_equal(getattr(batch, key), value, equal_nan=True), key
    for a, b in zip(captured["built"], shared):
        if a.label == "camera alone":
            assert abs(a.statistic - b.statistic) <= 1e-8 * abs(b.statistic), (a.statistic, b.statistic)
            assert abs(a.p_value - b.p_value) <= 1e-8 * abs(b.p_value), (a.p_value, b.p_value)
        else:
            assert (a.statistic, a.p_value) == (b.statistic, b.p_value)


def _built_camera_batch(marks, solution, model):
    term = model_choice.IntrinsicsMarksTerm(model, marks.middles, marks.points_cal, marks.pixels, marks.pixel_sigma,
                                            marks.point_weights)  # fmt: skip
    term.bind(solution.unknowns)
    return term.batch


def _former_log_se3(h):
    r, t = h[:, :3, :3], h[:, :3, 3]
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    tr_3 = tr - 3.0
    normal = tr_3 < -1e-6
    theta = np.arccos(np.clip(np.where(normal, (tr - 1.0) / 2.0, 0.0), -1.0, 1.0))
    magnitude = np.where(
        normal, theta / (2.0 * np.sin(np.where(normal, theta, 1.0))), 0.5 - tr_3 / 12.0 + tr_3**2 / 60.0
    )
    w = magnitude[:, None] * np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1)
    angle = np.sqrt(np.einsum("mi,mi->m", w, w))
    big = angle >= 1e-10
    safe = np.where(big, angle, 1.0)
    axis = w / safe[:, None]
    wt = np.cross(axis, t)
    factor = np.where(big, 1.0 - safe / (2.0 * np.tan(0.5 * safe)), 0.0)
    u = np.where(big[:, None], t - (0.5 * angle)[:, None] * wt + factor[:, None] * np.cross(axis, wt), t)
    out = np.concatenate([w, u], axis=1)
    for i in np.flatnonzero(tr + 1.0 < 1e-3).tolist():
        out[i] = gtsam.Pose3.Logmap(gtsam.Pose3(h[i]))
    return out


def test_the_batched_logarithm_is_the_former_code_bit_for_bit():
    """graphcal.transforms.log_se3 takes one branch where every rotation takes it and np.cross's products
    written out: the same operations on the same values, so the same bytes (no tolerance)."""
    from graphcal.transforms import exp_se3, log_se3

    rng = np.random.default_rng(0)
    for scale in (1e-12, 1e-8, 1e-4, 1e-2, 0.5, 2.0, 3.1):  # the identity's Taylor branch to half turns
        h = exp_se3(rng.normal(size=(300, 6)) * scale)
        assert np.array_equal(log_se3(h), _former_log_se3(h)), scale
    mixed = exp_se3(rng.normal(size=(400, 6)) * rng.choice([1e-12, 1e-6, 1e-4, 1e-2, 1.0, 3.1], size=(400, 1)))
    assert np.array_equal(log_se3(mixed), _former_log_se3(mixed))


def _former_intrinsics_tests(marks, solution, fit, assessment):
    """graphcal.model_choice.intrinsics_tests as it was (a term built anew, per-image normals, the fit's own
    bread inverted again)."""
    from graphcal.budget import camera_fit_test, intrinsics_test

    model = model_choice.IntrinsicsModel(marks.camera, model_choice._all_parameters(marks.camera))
    batch = _built_camera_batch(marks, solution, model)
    n, k = fit.params.shape[2], model.dim
    keep = np.ones(batch.num_images, dtype=bool)
    keep[list(assessment.screened)] = False
    gram = batch.gram_at_poses(batch.chain_matrices(solution.x_value, solution.z_value))
    maps = batch.variable_maps(solution.x_value, solution.z_value)
    maps_t = maps.transpose(0, 2, 1)
    g_pp, g_pk, g_pr = gram[:, :6, :6], gram[:, :6, 6 : 6 + k], gram[:, :6, -1]
    pp_maps = g_pp @ maps
    cross_all = np.concatenate([pp_maps, g_pk], axis=2)
    normal_all = np.empty((len(gram), n + k, n + k))
    normal_all[:, :n, :n] = maps_t @ pp_maps
    normal_all[:, :n, n:] = maps_t @ g_pk
    normal_all[:, n:, :n] = normal_all[:, :n, n:].transpose(0, 2, 1)
    normal_all[:, n:, n:] = gram[:, 6 : 6 + k, 6 : 6 + k]
    pull = np.concatenate([(maps_t @ g_pr[:, :, None])[:, :, 0], gram[:, 6 : 6 + k, -1]], axis=1)
    gradient = pull[keep].sum(axis=0)
    gradient[:n] -= pull.sum(axis=0)[:n]
    other = np.zeros((n + k, n + k))
    other[:n, :n] = fit.information - np.einsum("mki,mkj->ij", fit.params, fit.params)
    labels = np.unique(fit.pose_group[keep], return_inverse=True)[1].astype(int).reshape(-1)
    h, meat = _former_sandwich_of_normals(cross_all[keep], normal_all[keep].sum(axis=0), fit.systems.robot_map[keep],
                                          assessment.rot_var, assessment.trans_var, assessment.pixel_var, other,
                                          labels)  # fmt: skip
    chain = intrinsics_test(gradient, h, meat, k)
    h_kk, g_k, floor_sq = model_choice._camera_normals(batch.gram_at_poses(fit.systems.own)[keep])
    return camera_fit_test(h_kk, g_k, floor_sq, batch.counts[keep]), chain


def _former_sandwich_of_normals(cross, h_marks, robot_map, rot_var, trans_var, pixel_var, other, pose_group):
    lever = np.einsum("mji,mjk->mik", robot_map, cross)
    grouped = np.zeros((int(pose_group.max()) + 1,) + lever.shape[1:])
    np.add.at(grouped, pose_group, lever)
    d = np.array([rot_var] * 3 + [trans_var] * 3)
    return h_marks + other, pixel_var * h_marks + other + np.einsum("mki,k,mkj->ij", grouped, d, grouped)


@pytest.mark.parametrize("screened", [(), (2,), (0, 5)])
@pytest.mark.parametrize("per_image", [False, True])
def test_the_camera_tests_are_the_former_ones(monkeypatch, screened, per_image):
    """The two camera tests with the kept images' sums over the stacked images, the fit's variable maps and
    bread inverse, with and without screened images and a per-image error: the camera alone as before to
    rounding (1e-9), the camera in chain within its bound."""
    problem = noisy_robot(make_scene("moving", num_images=12, seed=6).problem, sigma=5e-4)
    captured = {}
    tests = model_choice.intrinsics_tests

    def capture(marks, solution, fit, assessment):
        captured.setdefault("args", (marks, solution, fit, assessment))
        return tests(marks, solution, fit, assessment)

    monkeypatch.setattr(calibration_module, "intrinsics_tests", capture)
    quiet_calibrate(problem)
    marks, solution, fit, assessment = captured["args"]
    sizes = (4e-7, 2e-7) if per_image else (0.0, 0.0)
    assessment = replace(assessment, rot_var=sizes[0], trans_var=sizes[1], screened=screened)
    new = tests(marks, solution, dataclasses.replace(fit), assessment)
    old = _former_intrinsics_tests(marks, solution, fit, assessment)
    for a, b, bound in zip(new, old, (COVARIANCE_BOUND, CHAIN_TEST_BOUND)):
        assert (a.label, a.dof, a.present) == (b.label, b.dof, b.present)
        assert _close(a.statistic, b.statistic, bound), (a.label, a.statistic, b.statistic)
        assert _close(a.p_value, b.p_value, bound), (a.label, a.p_value, b.p_value)


@pytest.mark.parametrize(
    "name, options, shared",
    [
        ("pinhole, pixel noise (bench/job.py)", {}, True),
        ("division camera, stationary", {"pixel_sigma": 0.2}, True),
        ("per-image error, stationary", {}, True),
        ("huber", {"robust": "huber"}, False),  # (robust weights: the prediction forms its own)
        ("refined camera", {"refine_intrinsics": True}, False),
    ],
)
def test_the_prediction_reads_the_budget_s_information_matrices_where_they_are_its_own(monkeypatch, name, options,
                                                                                       shared):  # fmt: skip
    """Where every mark has weight one, the budget's N_i times the squared pixel sigma are the prediction's Gram
    matrices of the same images at the same poses (within 1e-12 of their largest entry)."""
    build, _ = SCENES[name]
    captured = {}
    with_budget = calibration_module.with_budget

    def capture(sub, images, result, solved, b, pixel_covariance):
        out = with_budget(sub, images, result, solved, b, pixel_covariance)
        captured.update(sub=sub, result=out, grams=budget_result._prediction_grams(solved, b.fit))
        return out

    monkeypatch.setattr(calibration_module, "with_budget", capture)
    quiet_calibrate(build(), **options)
    grams, sub, result = captured["grams"], captured["sub"], captured["result"]
    assert (grams is not None) == shared
    if grams is None:
        return
    images = list(sub.mark_images)
    points, counts = prediction._padded([sub.observations[i].points_cal for i in images])
    formed, *_ = prediction._perturbation_grams(result, points, counts, sub.chain_middles[images])
    assert _close(grams, formed, 1e-12)
