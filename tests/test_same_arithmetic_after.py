"""What calibrate() does after the solve keeps its bits where session 10's round 2 gave it a cheaper route.

- numpy.linalg's wrappers -> :mod:`graphcal._linalg` (the same gufuncs): the two routines added there
  (``solve_matrices``: a stack of right-hand sides; ``lstsq`` of a square matrix) give numpy's bytes;
- :func:`graphcal.pose.pose_params_jacobian` of an Euler type builds the rotation and its Jacobian at once
  (``_euler_rotation_and_jacobian``): the former two functions' bytes, on random and on special angles (0, 90,
  180, 270 degrees, where the products' zeros are signed) of every Euler type code;
- :func:`graphcal.prediction.base_point_error` without ``np.hstack`` / ``np.eye``: the former code's float;
- :func:`graphcal.robust.robust_scale` by np.median's own partition without its wrappers: numpy's float;
- ``np.linalg.norm`` by its own steps (``detectable._spd_pinv``'s condition bound, the prediction's plate
  distances): numpy's bytes.

Every comparison is of bytes (the former code kept here, or numpy's own function called beside).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from graphcal import _linalg, pose, prediction
from graphcal.pose import PoseType, pose_params_jacobian
from graphcal.synthetic import make_scene
from graphcal.transforms import _skew


def test_linalg_solve_matrices_and_square_lstsq_are_numpys_bytes():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(20, 6, 6))
    a = a @ a.transpose(0, 2, 1) + 6 * np.eye(6)
    lower = np.linalg.cholesky(a)
    b = rng.normal(size=(20, 6, 9))
    assert _linalg.solve_matrices(lower, b).tobytes() == np.linalg.solve(lower, b).tobytes()
    assert _linalg.solve_matrices(a, b[:, :, 3:]).tobytes() == np.linalg.solve(a, b[:, :, 3:]).tobytes()
    with pytest.raises(np.linalg.LinAlgError):
        _linalg.solve_matrices(np.zeros((2, 3, 3)), np.ones((2, 3, 2)))
    for k in (1, 4, 9):
        h = rng.normal(size=(k, k))
        h = h @ h.T
        h[-1] = h[0]  # (singular too: the minimum-norm solution)
        g = rng.normal(size=k)
        assert _linalg.lstsq(h, g).tobytes() == np.linalg.lstsq(h, g, rcond=None)[0].tobytes()


def _former_rotation_jacobian(r, pt):
    sign = -1.0 if pt.view_of_transform == "coordinate_system" else 1.0
    v = sign * np.asarray(r, dtype=float)
    a, b, g = v * (math.pi / 180.0)
    ex, ey, ez = np.eye(3)
    if pt.order_of_rotation == "gba":
        rz = pose.rotation_z(g)
        cols = [(pose.rotation_y(b) @ rz).T @ ex, rz.T @ ey, ez]
    else:
        rx = pose.rotation_x(a)
        cols = [ex, rx.T @ ey, (pose.rotation_y(b) @ rx).T @ ez]
    return sign * (math.pi / 180.0) * np.column_stack(cols)


def _former_pose_params_jacobian(params, code):
    pt = PoseType.from_code(code)
    p = np.asarray(params, dtype=float)
    rot = pose._rotation_from_values(p[3:], pt)
    jr = _former_rotation_jacobian(p[3:], pt) if pt.order_of_rotation != "rodriguez" else None
    if jr is None:
        return None
    out = np.zeros((6, 6))
    out[:3, 3:] = jr
    if pt.order_of_transform == "Rp+T":
        out[3:, :3] = rot.T
    else:
        out[3:, :3] = -np.eye(3)
        out[3:, 3:] = _skew(p[:3]) @ jr
    return out


def test_euler_pose_params_jacobian_is_the_former_bytes():
    rng = np.random.default_rng(5)
    special = [0.0, 90.0, 180.0, 270.0, 359.999999, 1e-300, 45.0]
    compared = 0
    for code in pose.VALID_TYPE_CODES:
        pt = PoseType.from_code(code)
        if pt.order_of_rotation == "rodriguez":
            continue
        angles = [rng.uniform(0.0, 360.0, 3) for _ in range(300)] + [
            np.array(v) for v in itertools.product(special, repeat=3)
        ]
        for r in angles:
            rot, jr = pose._euler_rotation_and_jacobian(r, pt)
            assert rot.tobytes() == pose._rotation_from_values(r, pt).tobytes()
            assert jr.tobytes() == _former_rotation_jacobian(r, pt).tobytes()
            params = np.concatenate([rng.normal(size=3), r])
            assert pose_params_jacobian(params, code).tobytes() == _former_pose_params_jacobian(params, code).tobytes()
            compared += 1
    assert compared == 8 * (300 + len(special) ** 3)


def _former_base_point_error(result, distance):
    x = result.poses[result.unknown_names[0]]
    x_inv = np.eye(4)
    x_inv[:3, :3] = x[:3, :3].T
    x_inv[:3, 3] = -x[:3, :3].T @ x[:3, 3]
    p = x_inv @ np.array([0.0, 0.0, float(distance), 1.0])
    skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    j_x = np.hstack([skew, -np.eye(3)])
    cov = j_x @ result.covariance.tangent[6:12, 6:12] @ j_x.T
    if result.setup == "moving":
        _, d = prediction._budget_terms(result)
        j_eps = np.hstack([-skew, np.eye(3)])
        cov = cov + j_eps @ np.diag(d) @ j_eps.T
    return math.sqrt(max(float(np.trace(cov)), 0.0))


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_base_point_error_is_the_former_float(setup):
    """Since session 11 (s11-records) the trace of the point's covariance is summed in Python floats from the
    Jacobians' entries that are not zero (27 products) instead of the 3 x 6 matrix products: the same sum in
    another order, within 1e-12 relative (36 terms per diagonal entry, a covariance's rounding; measured 7.7e-15
    on 40 synthetic scenes), where it was bit for bit before."""
    import warnings

    from graphcal import calibrate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(make_scene(setup, num_images=8, seed=21).problem, model="per-image")
    for distance in (0.0, 0.3, 1.7):
        new = prediction.base_point_error(result, distance)
        former = _former_base_point_error(result, distance)
        assert abs(new - former) <= 1e-12 * former, (new, former)


def test_robust_scale_median_is_numpys():
    from graphcal import robust

    rng = np.random.default_rng(8)
    for n in list(range(1, 40)) + [979, 980]:
        for _ in range(20):
            norms = np.abs(rng.normal(size=n)) * rng.uniform(0.01, 5.0)
            if n > 3:
                norms[: n // 3] = np.round(norms[: n // 3], 1)  # (ties)
            former = max(float(np.median(norms) / robust._RAYLEIGH_MEDIAN), robust.MIN_SCALE_PX)
            assert robust.robust_scale(norms).hex() == former.hex()
    with_nan = np.array([0.3, np.nan, 0.2, 0.5])
    assert math.isnan(robust.robust_scale(with_nan)) and math.isnan(float(np.median(with_nan)))


def test_norms_written_out_are_numpys():
    from graphcal import detectable

    rng = np.random.default_rng(4)
    for _ in range(200):
        a = rng.normal(size=(12, 12)) * 10 ** rng.uniform(-8, 8)
        assert detectable._frobenius(a).hex() == float(np.linalg.norm(a)).hex()
        offsets = rng.normal(size=(20, 3))  # (graphcal.prediction's plate distances)
        by_steps = np.sqrt(np.add.reduce(offsets * offsets, axis=1))
        assert by_steps.tobytes() == np.linalg.norm(offsets, axis=1).tobytes()
