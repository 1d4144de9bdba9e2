"""The records and the glue after the solve in fewer numpy calls (issue 17, session 11, branch s11-records): each
new route against the former code it replaced (written out here, or numpy's own function the route skips).

Bit for bit (the same operations on the same numbers):

- ``pose_chain_errors``' translations and degrees without ``np.linalg.norm`` / ``np.degrees`` (their steps);
- ``discrepancy_moments``' three sandwiches ``sum T' W T`` in one product per step (each middle's the product it
  was) and its traces by ``ndarray.trace``;
- the outlier rows of a few hits read off the concatenated test (``flag_points``' comparison) instead of
  ``flag_points`` per image; ``flag_images`` where an image has half its marks beyond the threshold;
- the free poses' tangent covariance reordered instead of multiplied by the permutation (a product with ones and
  zeros adds exact zeros);
- the prediction's chain poses, handed back by the square sum instead of formed again, and the batch's and the
  problem's arrays instead of copies of them when every image is predicted;
- ``RobotChain.subset`` of every image in order is the chain itself (frozen, read-only arrays).

Within a bound (the same sums in another order):

- the prediction's 12 x 12 sum ``sum_i A_i' G_i A_i`` is the fit's marks information permuted (free Pose3
  unknowns, every image predicted) instead of a sum over the Gram matrices: both are ``sum_i J_i' J_i`` of the
  same images at the same poses; ``tr(Cov S)`` then cancels down to about ``n`` times the variance factor, so the
  pooled figure moves by the entries' rounding times ``sum |Cov o S| / tr(Cov S)``: held here to 1e-11 relative
  (PREDICTION_BOUND of tests/test_budget_products.py; measured 5e-13 on 40 synthetic scenes);
- ``base_point_error``'s trace from the Jacobians' entries that are not zero, in Python floats: 1e-12 relative
  (measured 7.7e-15);
- a free pose's parameter map in closed form (``pose.tangent_params_jacobian``) instead of the inverse of the
  parameter Jacobian: 1e-14 of the largest entry (measured 5e-16; the covariances' parameters 6.3e-16);
- the plate centres' sums by einsum: the summation bound (bit for bit on this machine);
- the unseen per-image error's floor test at a certified bound of the critical value: the same record.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenes import noisy_robot, quiet_calibrate

from graphcal import PinholeCamera, budget_result, detectable, prediction, quality
from graphcal import calibration as calibration_module
from graphcal.fitting import _NO_MARKS, _outlier_flags
from graphcal.reml import summed_sandwich
from graphcal.robust import OUTLIER_THRESHOLD, flag_images, flag_points
from graphcal.synthetic import make_scene

PREDICTION_BOUND = 1e-11
# base_point_error's trace summed from the Jacobians' entries that are not zero in Python floats: 27 products in
# another order than the 3 x 6 products' (measured 7.7e-15 relative on 40 synthetic scenes).
BASE_POINT_BOUND = 1e-12

_PINHOLE = PinholeCamera(
    np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]]), np.zeros(5), 1280, 1024
)


SCENES = {
    "moving, pixel noise (bench/job.py)": (lambda: make_scene("moving", camera=_PINHOLE, seed=11).problem, {}),
    "stationary, pixel noise": (lambda: make_scene("stationary", camera=_PINHOLE, seed=3).problem, {}),
    "moving, per-image error": (
        lambda: noisy_robot(make_scene("moving", num_images=15, seed=6).problem), {"model": "per-image"}
    ),
    "stationary, per-image error": (
        lambda: noisy_robot(make_scene("stationary", num_images=14, seed=8).problem), {"model": "per-image"}
    ),
    "moving, declared sigma": (lambda: make_scene("moving", num_images=12, seed=2).problem, {"pixel_sigma": 0.2}),
}  # fmt: skip


def _captured(monkeypatch, name) -> dict:
    """The arguments of calibrate()'s with_budget on a scene, and the record it returned."""
    build, options = SCENES[name]
    captured = {}
    with_budget = calibration_module.with_budget

    def capture(sub, images, result, solved, b, pixel_covariance):
        out = with_budget(sub, images, result, solved, b, pixel_covariance)
        captured.update(sub=sub, solved=solved, fit=b.fit, result=out)
        return out

    monkeypatch.setattr(calibration_module, "with_budget", capture)
    quiet_calibrate(build(), **options)
    return captured


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.mark.parametrize("name", list(SCENES))
def test_the_prediction_s_sum_from_the_marks_information_is_the_gram_matrices_within_the_bound(monkeypatch, name):
    c = _captured(monkeypatch, name)
    sub, solved, fit, result = c["sub"], c["solved"], c["fit"], c["result"]
    grams = budget_result._prediction_grams(solved, fit)
    information = budget_result._prediction_information(solved.solution, fit)
    assert grams is not None and information is not None  # (free poses, weights one: the shortcut applies)
    points, counts = solved.marks.batch.points, solved.marks.batch.counts
    middles, robot = sub.chain_middles, sub.base_H_tool
    new, chain = prediction._expected_square_sum(result, points, counts, middles, robot, grams, None, information)
    assert chain is None  # (no chain poses formed on this route: the caller forms them)
    old, formed = prediction._expected_square_sum(result, points, counts, middles, robot, grams)
    assert _rel(new, old) <= PREDICTION_BOUND, (new, old)
    assert np.array_equal(formed, result.camera_pose @ middles @ result.plate_pose)  # (the former chain, bit for bit)
    # The whole prediction with every shortcut against the one that forms everything itself.
    fast = prediction.image_set_predictions(sub, result, grams, (points, counts), information)
    slow = prediction.image_set_predictions(sub, result)
    assert fast["plate_distance"] == slow["plate_distance"]
    assert fast["base_point_error"] == slow["base_point_error"]  # (the same route at the same distance)
    assert _rel(fast["new_image_rms"], slow["new_image_rms"]) <= PREDICTION_BOUND


def test_no_marks_information_where_a_pose_is_held_or_the_camera_refined(monkeypatch):
    """The shortcut needs the covariance's tangent to be the variables' (free Pose3 unknowns, no camera
    parameters): a held parameter or a refined camera leaves the prediction to form its own sum."""
    captured = {}
    with_budget = calibration_module.with_budget

    def capture(sub, images, result, solved, b, pixel_covariance):
        captured["info"] = budget_result._prediction_information(solved.solution, b.fit)
        return with_budget(sub, images, result, solved, b, pixel_covariance)

    monkeypatch.setattr(calibration_module, "with_budget", capture)
    scene = make_scene("moving", camera=_PINHOLE, num_images=12, seed=4)
    quiet_calibrate(scene.problem, start=scene.truth, hold={"base_H_cal": ["tz"]})
    assert captured["info"] is None
    quiet_calibrate(make_scene("moving", num_images=12, seed=7).problem, refine_intrinsics=True)
    assert captured["info"] is None


def _former_base_point_error(result, distance):
    """graphcal.prediction.base_point_error as it was (the 3 x 6 products, the robot term added also when its
    variances are zero)."""
    x = result.poses[result.unknown_names[0]]
    x_inv = np.eye(4)
    x_inv[:3, :3] = x[:3, :3].T
    x_inv[:3, 3] = -x[:3, :3].T @ x[:3, 3]
    p = x_inv @ np.array([0.0, 0.0, float(distance), 1.0])
    skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    j_x = np.empty((3, 6))
    j_x[:, :3] = skew
    j_x[:, 3:] = -np.eye(3)
    cov = j_x @ result.covariance.tangent[6:12, 6:12] @ j_x.T
    if result.setup == "moving":
        _, d = prediction._budget_terms(result)
        j_eps = np.empty((3, 6))
        j_eps[:, :3] = -skew
        j_eps[:, 3:] = np.eye(3)
        cov = cov + j_eps @ np.diag(d) @ j_eps.T
    return math.sqrt(max(float(np.trace(cov)), 0.0))


@pytest.mark.parametrize("name", list(SCENES))
def test_the_base_point_error_is_the_former_float(monkeypatch, name):
    result = _captured(monkeypatch, name)["result"]
    for distance in (0.1, 0.37, 2.0):
        new, former = prediction.base_point_error(result, distance), _former_base_point_error(result, distance)
        assert abs(new - former) <= BASE_POINT_BOUND * former, (new, former)


def _former_moments(systems, rot_var, trans_var):
    robot_map = systems.robot_map
    v = (robot_map * np.array([rot_var] * 3 + [trans_var] * 3)) @ robot_map.transpose(0, 2, 1)
    t, n = systems.T, systems.N
    nv = n @ v
    nvnv = nv @ nv
    inverse = detectable._spd_pinv(summed_sandwich(t, n))
    bgb = inverse @ summed_sandwich(t, nv @ n)
    bggb = inverse @ summed_sandwich(t, nvnv @ n)
    first = float(np.einsum("mii->", nv)) - float(np.trace(bgb))
    second = float(np.einsum("mii->", nvnv)) - 2.0 * float(np.trace(bggb)) + float(np.trace(bgb @ bgb))
    return first, second


@pytest.mark.parametrize("name", list(SCENES))
def test_the_discrepancy_moments_are_the_former_floats(monkeypatch, name):
    systems = _captured(monkeypatch, name)["fit"].systems
    for rot_var, trans_var in ((1.0, 0.09), (1.0, 0.25), (3e-6, 1e-7), (1.0, 0.0)):
        assert detectable.discrepancy_moments(systems, rot_var, trans_var) == _former_moments(systems, rot_var,
                                                                                              trans_var)  # fmt: skip


def _random_rotations(rng, m):
    import gtsam

    out = np.zeros((m, 4, 4))
    for i in range(m):
        out[i] = gtsam.Pose3.Expmap(rng.normal(size=6) * rng.choice([1e-6, 1e-3, 0.3, 3.0])).matrix()
    return out


def test_the_pose_chain_errors_are_the_former_arrays():
    rng = np.random.default_rng(5)
    for m in (1, 3, 20, 200):
        chain, plates = _random_rotations(rng, m), _random_rotations(rng, m)
        new = quality.pose_chain_errors(chain, plates)
        trans = np.linalg.norm(chain[:, :3, 3] - plates[:, :3, 3], axis=1)
        d = np.matmul(chain[:, :3, :3].transpose(0, 2, 1), plates[:, :3, :3]).reshape(-1, 9).tolist()
        rot = np.degrees(np.array([quality._angle_of(e) for e in d]))
        assert new.translation.tobytes() == trans.tobytes()
        assert new.rotation_deg.tobytes() == rot.tobytes()


@pytest.mark.parametrize("hits", [0, 1, 2, 7, 31, 32, 33, 150])
def test_the_outlier_rows_of_a_few_hits_are_flag_points_rows(hits):
    rng = np.random.default_rng(hits)
    sizes = [49, 0, 12, 49, 3, 49, 1, 30]
    mark_images = [0, 2, 3, 4, 5, 6, 7, 8]  # (image 1 a pose observation: no marks)
    scale = 0.7
    limit = OUTLIER_THRESHOLD * scale
    flat = rng.uniform(0.0, 0.99 * limit, size=sum(sizes))
    picks = rng.choice(len(flat), size=hits, replace=False)
    flat[picks] = limit * rng.uniform(1.01, 5.0, size=hits)
    offsets = np.cumsum([0] + sizes)
    mark_norms = [flat[offsets[k] : offsets[k + 1]] for k in range(len(sizes))]
    norms = [np.zeros(0)] * 9
    for k, i in enumerate(mark_images):
        norms[i] = mark_norms[k]
    for robust in (False, True):
        points, images = _outlier_flags(norms, mark_norms, mark_images, flat, scale, robust)
        former_points, former_images = tuple(flag_points(norms, scale)), flag_images(mark_norms, scale, robust)
        assert len(points) == len(former_points)
        for p, q in zip(points, former_points):
            assert p.dtype == q.dtype == np.intp and p.tolist() == q.tolist()
        if any(2 * len(p) >= len(n) for p, n in zip(points, norms) if len(p)):
            assert images == former_images
        else:  # (flag_images flags an image more than half of whose marks are beyond: none here)
            assert images == [] == former_images
        assert sum(len(p) for p in points) == hits
    assert all(p is _NO_MARKS for p in points if not len(p))
    assert not _NO_MARKS.flags.writeable


@pytest.mark.parametrize("name", ["moving, pixel noise (bench/job.py)", "stationary, pixel noise"])
def test_the_free_poses_tangent_covariance_is_the_product_with_the_permutation(monkeypatch, name):
    solution = _captured(monkeypatch, name)["solved"].solution
    unknowns, values = solution.unknowns, (solution.x_value, solution.z_value)
    rng = np.random.default_rng(1)
    a = rng.normal(size=(12, 12))
    cov = a @ a.T
    record = quality.covariance_of_variables(unknowns, values, cov, "declared", 1.0, 1.0)
    tangent_map, param_map = quality.output_maps(unknowns, values)
    assert np.array_equal(record.tangent, tangent_map @ cov @ tangent_map.T)
    assert record.parameters.tobytes() == (param_map @ cov @ param_map.T).tobytes()
    x, z = unknowns
    assert record.parameter_names == tuple(f"{n}.{p}" for n in (z.name, x.name) for p in quality.PARAMETER_NAMES)


def test_a_chain_of_every_image_in_order_is_the_chain_itself():
    problem = make_scene("moving", camera=_PINHOLE, num_images=6, seed=1).problem
    chain = problem.chain
    assert chain.subset(range(6)) is chain
    assert chain.subset([0, 1, 2, 3, 4, 5]) is chain
    for images in ([5, 4, 3, 2, 1, 0], [0, 1, 2], [2, 2, 3]):
        sub = chain.subset(images)
        assert sub is not chain
        assert sub.base_H_tool.tobytes() == chain.base_H_tool[images].tobytes()
        assert sub.middles.tobytes() == chain.middles[images].tobytes()
        assert not sub.base_H_tool.flags.writeable and not sub.middles.flags.writeable


def test_the_plate_centres_einsum_adds_the_points_as_the_reduction_did():
    """The prediction's plate centres: ``np.einsum('mnk->mk')`` for ``points.sum(axis=1)`` (the same sums; this
    machine's numpy gives the same bits in 1800 random layouts, views of wider arrays among them; held to the
    summation bound of N terms elsewhere)."""
    rng = np.random.default_rng(3)
    for m, n in ((1, 4), (7, 49), (20, 49), (30, 88), (5, 140)):
        for wide in (0, 5):
            p = (rng.normal(size=(m, n + wide, 3)) * 1e-2 + 0.1)[:, :n]
            new, old = np.einsum("mnk->mk", p), p.sum(axis=1)
            assert np.all(np.abs(new - old) <= n * np.finfo(float).eps * np.abs(p).sum(axis=1))


def test_the_critical_bound_is_at_or_above_the_critical_value():
    """The unseen per-image error's floor test reads the power at a certified upper bound of the F test's critical
    value (its tail at most alpha) before the critical value's Newton iteration: the bound must never be below it."""
    from graphcal._distributions import f_isf

    found = 0
    for m in (3, 4, 5, 8, 10, 20, 40, 100, 200, 1000):
        for n in (4, 9, 20, 49, 88, 200):
            d1, d2 = 6 * m - 12, 2 * n * m - 6 * m
            if d1 <= 0 or d2 <= 0:
                continue
            for alpha in (0.001, 0.01, 0.05):
                bound = detectable._critical_bound(alpha, d1, d2)
                if bound is not None:
                    found += 1
                    assert bound >= f_isf(alpha, d1, d2), (m, n, alpha)
    assert found > 100  # (the bound serves the tests' usual degrees of freedom; tiny problems fall back)


@pytest.mark.parametrize("name", list(SCENES))
def test_the_unseen_per_image_error_is_the_former_record(monkeypatch, name):
    """The same record as the former route (the critical value first), which the bound's None forces."""
    c = _captured(monkeypatch, name)
    fit, result = c["fit"], c["result"]
    from graphcal.model_choice import assess

    assessment = assess(fit.systems, False, "no", pose_group=fit.pose_group)  # (the component absent)
    distance = result.error_budget.plate_distance
    for below in (False, True):
        new = detectable.unseen_per_image(fit, assessment, distance, size_below_floor=below)
        with monkeypatch.context() as m:
            m.setattr(detectable, "_critical_bound", lambda *args: None)
            old = detectable.unseen_per_image(fit, assessment, distance, size_below_floor=below)
        assert repr(new) == repr(old)


@pytest.mark.parametrize("code", [0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13])
def test_the_parameter_map_written_out_is_the_inverse_of_the_parameter_jacobian(code):
    """pose.tangent_params_jacobian: inv(pose_params_jacobian) in closed form for the Rx Ry Rz Euler types with the
    translation T (both views), None for the others and near gimbal lock; within 1e-14 of the largest entry
    (measured 5e-16 on 600 random poses: the 6 x 6 inverse's rounding against the closed form's)."""
    from graphcal.pose import PoseType, pose_params_jacobian, tangent_params_jacobian

    pt = PoseType.from_code(code)
    served = pt.order_of_rotation == "gba" and pt.order_of_transform == "Rp+T"
    rng = np.random.default_rng(code)
    for k in range(200):
        params = np.r_[rng.normal(size=3), rng.uniform(0.0, 360.0, size=3)]
        if k % 10 == 0:
            params[3:] = rng.choice([0.0, 90.0, 180.0, 270.0, 359.99], size=3)
        if k % 10 == 1:
            params[4] = 90.0 + rng.choice([-1.0, 1.0]) * 1e-4  # (within 0.06 deg of gimbal lock: left to the inverse)
        written = tangent_params_jacobian(params, pt)
        locked = abs(math.cos(math.radians(params[4]))) < 1e-3  # (the grid's 90 and 270 deg among them)
        if not served or locked:
            assert written is None
            continue
        assert written is not None
        inverse = np.linalg.inv(pose_params_jacobian(params, pt))
        assert np.abs(written - inverse).max() <= 1e-14 * np.abs(inverse).max(), (code, params)


@pytest.mark.parametrize("name", ["moving, pixel noise (bench/job.py)", "stationary, pixel noise"])
def test_the_output_maps_parameter_blocks_are_the_unknowns_jacobians_within_the_bound(monkeypatch, name):
    solution = _captured(monkeypatch, name)["solved"].solution
    x, z = solution.unknowns
    tangent_map, param_map = quality._output_maps(solution.unknowns, (solution.x_value, solution.z_value), ())
    former_z, former_x = z.params_jacobian(solution.z_value), x.params_jacobian(solution.x_value)
    assert np.array_equal(tangent_map[:6, 6:], z.tangent_jacobian(solution.z_value))
    assert np.array_equal(tangent_map[6:, :6], x.tangent_jacobian(solution.x_value))
    for block, former in ((param_map[:6, 6:], former_z), (param_map[6:, :6], former_x)):
        assert np.abs(block - former).max() <= 1e-14 * np.abs(former).max()
    assert not param_map[:6, :6].any() and not param_map[6:, 6:].any()
