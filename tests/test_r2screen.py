"""The plate pose work's fewer numpy calls (issue 17, session 10 round 2, branch s10-r2screen) against the code they
replace.

* ``graphcal._linalg.solve`` of stacks (the gufunc broadcasts): ``numpy.linalg.solve(a, b[..., None])[..., 0]``
  bit for bit, the same LinAlgError for a singular matrix; the PnP's ``_solve_or_nan`` keeps its NaN rows.
* The screen's normal matrices ``A^T A`` with a copy of ``A`` as the second factor (numpy's matmul then calls BLAS's
  gemm, not syrk): the same sums; measured bit for bit on this machine's OpenBLAS, asserted within 1e-14 of the
  largest entry (the summation order two BLAS kernels may take elsewhere).
* ``PinholeCamera.project_planes``: its Jacobian rows written in place, ``-(f/z x)`` for ``(-f/z) x`` (negation is
  exact): bit for bit the former expressions, without and with distortion.
* IPPE's Jacobian and B matrix (``planar_pnp._ippe_rotations``) entry by entry in one product each: bit for bit
  the former code, kept here.
* ``ChainBatch.own_fits`` without the chain when every image starts from its own pose: the chain does not enter.
* ``plate_poses`` and the screen read the cache's arrays: the poses the cache holds, ``plate_poses``'s a copy.
"""

from __future__ import annotations

import numpy as np
import pytest

from graphcal import PinholeCamera, _linalg
from graphcal.gross_marks import _ImageFits
from graphcal.initialize import _PNP_POSES, plate_pose_of, plate_poses
from graphcal.planar_pnp import _ippe_rotations, _solve_or_nan, planar_poses
from graphcal.synthetic import make_scene


def _former_ippe_rotations(h: np.ndarray) -> np.ndarray:
    """graphcal.planar_pnp._ippe_rotations as it was at 5de87aa."""
    p, q = h[:, 0, 2], h[:, 1, 2]
    j00, j01 = h[:, 0, 0] - h[:, 2, 0] * p, h[:, 0, 1] - h[:, 2, 1] * p
    j10, j11 = h[:, 1, 0] - h[:, 2, 0] * q, h[:, 1, 1] - h[:, 2, 1] * q
    norm = np.sqrt(p * p + q * q + 1.0)
    ax, ay, az = p / norm, q / norm, 1.0 / norm
    d = 1.0 / (1.0 + az)
    rv = np.empty((len(h), 3, 3))
    rv[:, 0, 0], rv[:, 0, 1], rv[:, 0, 2] = 1.0 - ax * ax * d, -ax * ay * d, ax
    rv[:, 1, 0], rv[:, 1, 1], rv[:, 1, 2] = -ax * ay * d, 1.0 - ay * ay * d, ay
    rv[:, 2, 0], rv[:, 2, 1], rv[:, 2, 2] = -ax, -ay, 1.0 - (ax * ax + ay * ay) * d
    b00, b01 = rv[:, 0, 0] - p * rv[:, 2, 0], rv[:, 0, 1] - p * rv[:, 2, 1]
    b10, b11 = rv[:, 1, 0] - q * rv[:, 2, 0], rv[:, 1, 1] - q * rv[:, 2, 1]
    det = b00 * b11 - b01 * b10
    a00, a01 = (b11 * j00 - b01 * j10) / det, (b11 * j01 - b01 * j11) / det
    a10, a11 = (b00 * j10 - b10 * j00) / det, (b00 * j11 - b10 * j01) / det
    s00, s01, s11 = a00 * a00 + a01 * a01, a00 * a10 + a01 * a11, a10 * a10 + a11 * a11
    gamma = np.sqrt(0.5 * (s00 + s11 + np.sqrt((s00 - s11) ** 2 + 4.0 * s01 * s01)))
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    b0 = np.sqrt(np.maximum(1.0 - r00 * r00 - r10 * r10, 0.0))
    b1 = np.sqrt(np.maximum(1.0 - r01 * r01 - r11 * r11, 0.0))
    b1 = np.where(-r00 * r01 - r10 * r11 < 0.0, -b1, b1)
    local = np.empty((2, len(h), 3, 3))
    local[:, :, 0, 0], local[:, :, 0, 1] = r00, r01
    local[:, :, 1, 0], local[:, :, 1, 1] = r10, r11
    local[0, :, 2, 0], local[0, :, 2, 1] = b0, b1
    local[1, :, 2, 0], local[1, :, 2, 1] = -b0, -b1
    cross0, cross1 = r10 * b1 - b0 * r11, b0 * r01 - r00 * b1
    local[0, :, 0, 2], local[0, :, 1, 2] = cross0, cross1
    local[1, :, 0, 2], local[1, :, 1, 2] = -cross0, -cross1
    local[:, :, 2, 2] = r00 * r11 - r01 * r10
    return rv @ local


def _former_project_jacobian(camera: PinholeCamera, x, y, z) -> np.ndarray:
    """The (6, K) Jacobian rows of ``PinholeCamera.project_planes`` as it formed them at 5de87aa."""
    from graphcal.cameras.pinhole import brown

    iz = 1.0 / z
    xn, yn = x * iz, y * iz
    fx, fy = camera.fx, camera.fy
    jac = np.empty((6, xn.size))
    if camera._zero:
        fz, gz = fx * iz, fy * iz
        jac[0], jac[1], jac[2] = fz, 0.0, -fz * xn
        jac[3], jac[4], jac[5] = 0.0, gz, -gz * yn
    else:
        _, _, j11, j12, j22 = brown(xn, yn, *camera._coeffs)
        a, b, c, d = fx * j11 * iz, fx * j12 * iz, fy * j12 * iz, fy * j22 * iz
        jac[0], jac[1], jac[2] = a, b, -(a * xn + b * yn)
        jac[3], jac[4], jac[5] = c, d, -(c * xn + d * yn)
    return jac


def _camera(distorted: bool) -> PinholeCamera:
    k = np.array([[1200.0, 0.0, 650.0], [0.0, 1180.0, 500.0], [0.0, 0.0, 1.0]])
    dist = np.array([-0.12, 0.05, 0.001, -0.0015, 0.01]) if distorted else np.zeros(5)
    return PinholeCamera(k, dist, 1280, 1024)


def test_stacked_solve_is_numpys_bit_for_bit_and_raises_as_it_does():
    rng = np.random.default_rng(3)
    for _ in range(200):
        m, k = int(rng.integers(1, 30)), int(rng.choice([3, 6, 8]))
        a = rng.normal(size=(m, k, 3 * k)) * 10.0 ** rng.uniform(-4, 4)
        normal, rhs = a @ a.transpose(0, 2, 1), rng.normal(size=(m, k))
        assert np.array_equal(_linalg.solve(normal, rhs), np.linalg.solve(normal, rhs[:, :, None])[:, :, 0])
    singular = np.stack([np.eye(3), np.zeros((3, 3)), 2.0 * np.eye(3)])
    with pytest.raises(np.linalg.LinAlgError):
        _linalg.solve(singular, np.ones((3, 3)))
    # The PnP's solve (under planar_poses' error state): the singular system's row NaN, the others the same values
    with np.errstate(all="ignore"):
        out = _solve_or_nan(singular, np.ones((3, 3)))
    assert np.isnan(out[1]).all()
    assert np.array_equal(out[[0, 2]], np.array([[1.0, 1.0, 1.0], [0.5, 0.5, 0.5]]))


def test_normal_matrices_by_gemm_are_the_syrk_ones():
    """``A^T A`` with a copy of A (gemm) against ``A^T A`` of one array (syrk), the screen's shapes and others:
    within 1e-14 of the largest entry (bit for bit as measured here)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        m, n = int(rng.integers(1, 40)), int(rng.integers(6, 300))
        a = rng.normal(size=(m, n, 6)) * 10.0 ** rng.uniform(-3, 3, size=(1, 1, 6))
        syrk, gemm = a.transpose(0, 2, 1) @ a, a.transpose(0, 2, 1) @ a.copy()
        assert np.max(np.abs(gemm - syrk)) <= 1e-14 * np.max(np.abs(syrk))


@pytest.mark.parametrize("distorted", [False, True])
def test_project_planes_jacobian_is_the_former_bit_for_bit(distorted):
    camera = _camera(distorted)
    rng = np.random.default_rng(7)
    x, y = rng.uniform(-0.2, 0.2, (2, 500))
    z = rng.uniform(0.2, 1.0, 500)
    _, jac, _ = camera.project_planes(x, y, z, True)
    assert np.array_equal(jac, _former_project_jacobian(camera, x, y, z))


def test_ippe_rotations_are_the_former_code_bit_for_bit():
    rng = np.random.default_rng(11)
    h = np.eye(3) + rng.normal(scale=0.3, size=(400, 3, 3))
    h[:, 2, 2] = 1.0
    h[:3, 2, :2] = 0.0  # (face-on views among them)
    assert np.array_equal(_ippe_rotations(h), _former_ippe_rotations(h), equal_nan=True)


def test_planar_poses_serve_and_leave_as_before():
    """A batch with a degenerate image (all marks in one row): the others' poses are those each gets alone, the
    degenerate one not served."""
    scene = make_scene("moving", camera=_camera(False), num_images=6, seed=4)
    obs = scene.problem.observations
    pts = [np.array(o.points_cal) for o in obs]
    uv = [(o.pixels - [650.0, 500.0]) / [1200.0, 1180.0] for o in obs]
    pts[2], uv[2] = pts[2][:7], uv[2][:7]  # (the plate's first row)
    poses, served = planar_poses(pts, uv)
    assert not served[2] and served[[0, 1, 3, 4, 5]].all()
    for i in (0, 1, 3, 4, 5):
        alone, ok = planar_poses([pts[i]], [uv[i]])
        assert ok[0] and np.array_equal(alone[0], poses[i])


def test_own_fits_from_given_starts_do_not_use_the_chain():
    """Every image from its own start: the fits (from the screen's poses, as the budget gives them) do not depend on
    the chain; one image without a start starts from the chain's pose, the others' fits as before."""
    from graphcal.engine import PoseUnknown
    from graphcal.engine.chain_batch import ChainBatch
    from graphcal.gross_marks import screen_problem
    from graphcal.pose import PoseType

    scene = make_scene("moving", camera=_camera(False), num_images=8, seed=2)
    p = scene.problem
    x_name, z_name = "cam_H_tool", "base_H_cal"
    x = PoseUnknown(x_name, scene.truth[x_name], PoseType.from_code(0))
    z = PoseUnknown(z_name, scene.truth[z_name], PoseType.from_code(0))
    batch = ChainBatch(p.camera, p.chain_middles, [o.points_cal for o in p.observations],
                       [o.pixels for o in p.observations], x, z, 0.5)  # fmt: skip
    screen = screen_problem(p)
    start = np.array([screen.poses[i] for i in range(p.num_images)])
    x0, z0 = x.initial_value(), z.initial_value()
    own, floor = batch.own_fits(x0, z0, start=start)
    moved = PoseUnknown(x_name, scene.truth[x_name] @ _shift(0.01, -0.02, 0.03), PoseType.from_code(0))
    own2, floor2 = batch.own_fits(moved.initial_value(), z0, start=start)  # (another chain: the same fits)
    assert np.array_equal(own, own2) and np.array_equal(floor, floor2)
    partial = start.copy()
    partial[3] = np.nan
    own3, _ = batch.own_fits(x0, z0, start=partial)
    assert np.allclose(own3[3], own[3], atol=1e-9)  # (from the true chain: the same minimum)
    keep = [0, 1, 2, 4, 5, 6, 7]
    assert np.allclose(own3[keep], own[keep], atol=1e-12)


def _shift(*t) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = t
    return out


def test_plate_poses_are_copies_of_the_cached_ones():
    scene = make_scene("stationary", camera=_camera(True), num_images=5, seed=9)
    problem = scene.problem
    poses = plate_poses(problem)
    assert poses.flags.writeable
    for i, obs in enumerate(problem.observations):
        entry = _PNP_POSES[id(obs)]
        assert not entry[2].flags.writeable
        assert np.array_equal(entry[2], poses[i]) and np.array_equal(plate_pose_of(problem.camera, obs), poses[i])
        assert not np.shares_memory(entry[2], poses)


def test_the_screen_fits_start_from_the_cached_poses():
    """The screen's fits of a problem (the cache's arrays as their starts) are those of the same starts given as
    copies."""
    from graphcal.gross_marks import screen_problem

    scene = make_scene("moving", camera=_camera(True), num_images=6, seed=12)
    problem = scene.problem
    screen = screen_problem(problem)
    obs = problem.observations
    starts = np.array([plate_pose_of(problem.camera, o) for o in obs])
    fits = _ImageFits(problem.camera, [o.points_cal for o in obs], [o.pixels for o in obs], starts)
    for i in screen.tested:
        assert np.array_equal(screen.poses[i], fits.pose[i])
