"""The plate pose of many images of a planar target at once: one batch of small numpy computations.

Per image, from its marks' ideal image coordinates (the lines of sight's ``x / z, y / z``) and the plate's points
(all in one plane ``z = const`` of the plate frame), the pose ``cam_H_cal`` that minimises the squared distances
in ideal coordinates, as OpenCV's ``solvePnP`` (IPPE) and ``solvePnPRefineLM`` compute it one image at a time:

1. **Homography**: the normalised DLT (Hartley: both point sets centred and scaled to a mean distance of
   sqrt(2)) with ``H[2, 2] = 1`` (the centred plate's centroid maps to a finite point), one batched 8 x 8 solve.
2. **Two poses** by IPPE (Collins & Bartoli, "Infinitesimal Plane-based Pose Estimation", IJCV 2014, algorithm 1):
   the two rotations consistent with the homography's Jacobian at the plate's centroid (a planar target seen in
   perspective has a mirror-image tilt about the line of sight), each with its translation by linear least squares.
3. **Refinement**: of the two, the pose whose start projects the marks closer (IPPE's choice, as OpenCV makes it),
   refined by Gauss-Newton on the squared ideal-coordinate distances (the sum OpenCV's ``solvePnPRefineLM``
   minimises), all images' (M, 6, 6) normal equations in one stack, each image until its step is below
   ``STEP_TOLERANCE`` (an image leaves the stack when it converges); each step moves the pose by a Cayley
   retraction (:func:`moved_poses`: the exponential's first order, so the same minimum, in half its numpy calls).

The images are solved in groups of equal mark counts (one stack per count, no padding), so that an image's pose is
bit for bit the same whichever other images share its batch. An image the batch cannot serve (fewer than
``MIN_POINTS`` marks, points not in one plane, a degenerate homography, a fit that does not converge or puts a
point behind the camera) is reported as not served: the caller solves it another way (OpenCV's PnP).
"""

from __future__ import annotations

import numpy as np

from graphcal import _linalg
from graphcal.transforms import _SKEW_MAP, _c_einsum

__all__ = ["MIN_POINTS", "STEP_TOLERANCE", "moved_poses", "planar_poses"]

#: Images with fewer marks are not served (a homography needs 4; 6 leave the pose's 6 unknowns some redundancy).
MIN_POINTS = 6
#: Gauss-Newton stops when every image's step is below this (rad, and the plate points' length unit): at the
#: convergence rates seen (each step 0.02-0.05 times the one before) within about 1e-9 of the minimum, where OpenCV's
#: solvePnPRefineLM stops up to 1e-6 short of it (tests/test_planar_pnp.py).
STEP_TOLERANCE = 1e-8
# Gauss-Newton steps at most (from IPPE's pose an image converges in 4-6).
_MAX_STEPS = 30
# np.all, np.any, np.max, np.min and np.sum (and the array methods), as the ufuncs' reductions they call: the same
# values, without the wrappers (a wrapper costs as much as a reduction of these small arrays)
_all, _any, _largest, _smallest, _sum = (np.logical_and.reduce, np.logical_or.reduce, np.maximum.reduce,
                                         np.minimum.reduce, np.add.reduce)  # fmt: skip


def planar_poses(points_cal, ideal) -> tuple[np.ndarray, np.ndarray]:
    """Plate poses of M images of a planar target, all at once (module docstring).

    Parameters
    ----------
    points_cal : sequence of (N_i, 3) float
        Plate points per image, plate frame (any length unit).
    ideal : sequence of (N_i, 2) float
        Their marks' ideal image coordinates (``x / z, y / z`` of the lines of sight, no unit).

    Returns
    -------
    poses : (M, 4, 4) float
        ``cam_H_cal`` per image (the plate points' length unit); the identity where not served.
    served : (M,) bool
        Whether the image's pose was found here (False: solve it another way).
    """
    m = len(points_cal)
    poses = np.zeros((m, 4, 4))
    poses[:, 0, 0] = poses[:, 1, 1] = poses[:, 2, 2] = poses[:, 3, 3] = 1.0
    served = np.zeros(m, dtype=bool)
    counts = np.array([len(p) for p in points_cal], dtype=int)
    same = m > 0 and _smallest(counts) == _largest(counts)  # (as a rule: one group of all images, stacked as they come)
    groups = ([int(counts[0])] if counts[0] >= MIN_POINTS else []) if same else counts[counts >= MIN_POINTS]
    for n in np.unique(groups).tolist() if not same else groups:
        rows = np.arange(m) if same else np.flatnonzero(counts == n)
        pts = np.array(points_cal if same else [points_cal[i] for i in rows], dtype=float)
        uv = np.array(ideal if same else [ideal[i] for i in rows], dtype=float)
        # One plane z = const of the plate frame (initialize's test for IPPE)
        z = pts[:, :, 2]
        extent = np.maximum(1.0, _largest(pts, axis=(1, 2)) - _smallest(pts, axis=(1, 2)))
        planar = _largest(z, axis=1) - _smallest(z, axis=1) < 1e-12 * extent
        with np.errstate(all="ignore"):  # (a degenerate image gives NaN and is not served)
            found, ok = _solve(pts, uv)
        good = planar & ok
        poses[rows[good]] = found[good]
        served[rows[good]] = True
    return poses, served


def _solve(pts: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 4, 4) refined poses and (M,) whether each is usable, of M images of N marks each: plate points (M, N,
    3) and ideal coordinates (M, N, 2)."""
    m, n = pts.shape[:2]
    # The plate points' coordinates as planes (3, M, N): the centroid a sum over a contiguous axis (np.mean's
    # arithmetic on them; 4 us against 14 over the points' axis of the (M, N, 3) array)
    planes = np.ascontiguousarray(pts.transpose(2, 0, 1))
    mean = _sum(planes, axis=2) / n  # (3, M)
    centroid = mean.T
    px, py = planes[0] - mean[0][:, None], planes[1] - mean[1][:, None]  # the plate's own plane, centred
    u, v = uv[:, :, 0], uv[:, :, 1]
    two = _ippe_rotations(_homographies(px, py, u, v))  # (2, M, 3, 3)
    # Both rotations' translations and squared distances in one pass
    t, cost = _translations(two, px, py, u, v)
    # IPPE's choice (as OpenCV's): of the two, the pose whose start projects the marks closer
    cost = np.where(np.isfinite(cost), cost, np.inf)
    pick = cost[1] < cost[0]
    chosen = np.zeros((m, 4, 4))
    chosen[:, 3, 3] = 1.0
    chosen[:, :3, :3] = np.where(pick[:, None, None], two[1], two[0])
    # The centred plate's pose to the plate frame's: q = R (p - c) + t
    t_pick = np.where(pick[:, None], t[1], t[0])
    chosen[:, :3, 3] = t_pick - (chosen[:, :3, :3] @ centroid[:, :, None])[:, :, 0]
    best, converged, in_front = _refine(chosen, pts, uv)
    ok = np.isfinite(np.minimum(cost[0], cost[1])) & converged & in_front & _all(np.isfinite(best), axis=(1, 2))
    return best, ok


def _homographies(px, py, u, v) -> np.ndarray:
    """(M, 3, 3) homographies ``H [px, py, 1] ~ [u, v, 1]`` by the normalised DLT, scaled to ``H[2, 2] = 1``.

    Both point sets are centred, so the plate's centroid (in front of the camera) maps to a finite point near the
    image points' centroid: the normalised homography's ``H[2, 2]`` is near 1, never 0, and fixing it at 1 leaves
    an 8-unknown linear least-squares problem (one batched 8 x 8 solve instead of a null vector per image).
    """
    m, n = px.shape
    # (Means as sums over the count: np.mean's arithmetic.)
    s_p = np.sqrt(2.0) / (_sum(np.sqrt(px * px + py * py), axis=1) / n)
    cu, cv = _sum(u, axis=1) / n, _sum(v, axis=1) / n
    du, dv = u - cu[:, None], v - cv[:, None]
    s_i = np.sqrt(2.0) / (_sum(np.sqrt(du * du + dv * dv), axis=1) / n)
    x1, y1 = px * s_p[:, None], py * s_p[:, None]
    x2, y2 = du * s_i[:, None], dv * s_i[:, None]
    # Rows [x1, y1, 1, 0, 0, 0, -x2 x1, -x2 y1] h = x2 and [0, 0, 0, x1, y1, 1, -y2 x1, -y2 y1] h = y2, laid out
    # (M, 8, 2, N): each unknown's coefficients one contiguous block (u's rows, then v's); the right-hand sides
    # (x2, y2) as a ninth row, so that the normal matrix and the right-hand side are one product (a gemm: [A; b] A^T)
    a = np.zeros((m, 9, 2, n))
    a[:, 0, 0], a[:, 1, 0], a[:, 2, 0] = x1, y1, 1.0
    a[:, 3, 1], a[:, 4, 1], a[:, 5, 1] = x1, y1, 1.0
    nx2, ny2 = -x2, -y2  # (each negated once: (-x2) x1 as written before)
    a[:, 6, 0], a[:, 7, 0] = nx2 * x1, nx2 * y1
    a[:, 6, 1], a[:, 7, 1] = ny2 * x1, ny2 * y1
    a[:, 8, 0], a[:, 8, 1] = x2, y2
    a = a.reshape(m, 9, 2 * n)
    both = a @ a[:, :8].transpose(0, 2, 1)  # (M, 9, 8): A A^T above, b^T A^T below
    hn = np.ones((m, 9))
    hn[:, :8] = _solve_or_nan(both[:, :8], both[:, 8])
    hn = hn.reshape(m, 3, 3)
    # Undo the normalisations: H = T_image^-1 Hn T_plate, T_plate = diag(s_p, s_p, 1)
    h = hn * np.stack([s_p, s_p, np.ones(m)], axis=1)[:, None, :]
    inv_s = 1.0 / s_i
    out = np.empty((m, 3, 3))
    out[:, 0] = h[:, 0] * inv_s[:, None] + cu[:, None] * h[:, 2]
    out[:, 1] = h[:, 1] * inv_s[:, None] + cv[:, None] * h[:, 2]
    out[:, 2] = h[:, 2]
    return out / out[:, 2:3, 2:3]


def _ippe_rotations(h: np.ndarray) -> np.ndarray:
    """The two rotations of IPPE (its algorithm 1), (2, M, 3, 3), from homographies of centred plate points
    (``H[2, 2] = 1``): from the Jacobian ``J`` of the homography at the centroid and the centroid's image
    ``(p, q)``."""
    p, q = h[:, 0, 2], h[:, 1, 2]
    # (Entry by entry j_ik = h_ik - h_2k (p, q)_i, all four in one product and one difference.)
    jac = h[:, :2, :2] - h[:, 2:3, :2] * h[:, :2, 2:3]
    j00, j01, j10, j11 = jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1]
    # Rv: the rotation taking the optical axis to the centroid's line of sight (p, q, 1)
    norm = np.sqrt(p * p + q * q + 1.0)
    ax, ay, az = p / norm, q / norm, 1.0 / norm
    d = 1.0 / (1.0 + az)
    rv = np.empty((len(h), 3, 3))
    rv[:, 0, 0], rv[:, 0, 1], rv[:, 0, 2] = 1.0 - ax * ax * d, -ax * ay * d, ax
    rv[:, 1, 0], rv[:, 1, 1], rv[:, 1, 2] = -ax * ay * d, 1.0 - ay * ay * d, ay
    rv[:, 2, 0], rv[:, 2, 1], rv[:, 2, 2] = -ax, -ay, 1.0 - (ax * ax + ay * ay) * d
    # B = [I | -(p, q)] Rv[:, :2]; A = B^-1 J, whose larger singular value is the inverse depth
    # (b_ik = Rv_ik - (p, q)_i Rv_2k, the four in one product and one difference)
    bmat = rv[:, :2, :2] - h[:, :2, 2:3] * rv[:, 2:3, :2]
    b00, b01, b10, b11 = bmat[:, 0, 0], bmat[:, 0, 1], bmat[:, 1, 0], bmat[:, 1, 1]
    det = b00 * b11 - b01 * b10
    a00, a01 = (b11 * j00 - b01 * j10) / det, (b11 * j01 - b01 * j11) / det
    a10, a11 = (b00 * j10 - b10 * j00) / det, (b00 * j11 - b10 * j01) / det
    s00, s01, s11 = a00 * a00 + a01 * a01, a00 * a10 + a01 * a11, a10 * a10 + a11 * a11
    gamma = np.sqrt(0.5 * (s00 + s11 + np.sqrt((s00 - s11) ** 2 + 4.0 * s01 * s01)))
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    # The 2 x 2 block's columns completed to unit length (rounding can leave 1 - |c|^2 a hair below 0: a plate seen
    # face-on), their third components of opposite signs where the block's columns have a positive dot product.
    b0 = np.sqrt(np.maximum(1.0 - r00 * r00 - r10 * r10, 0.0))
    b1 = np.sqrt(np.maximum(1.0 - r01 * r01 - r11 * r11, 0.0))
    b1 = np.where(-r00 * r01 - r10 * r11 < 0.0, -b1, b1)
    # Columns c1 = (r00, r10, +-b0), c2 = (r01, r11, +-b1) and c1 x c2, in Rv's frame; the second pose flips the
    # third components (its third column's first two entries change sign, its last does not)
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


def _translations(r, px, py, u, v) -> tuple[np.ndarray, np.ndarray]:
    """(2, M, 3) translations of the centred plate for IPPE's two rotations ``r`` (2, M, 3, 3) of M images (plate
    points ``px, py`` and ideal coordinates ``u, v``, each (M, N)), by linear least squares of ``u (q_z + t_z) =
    q_x + t_x``, ``v (q_z + t_z) = q_y + t_y`` with ``q = R [px, py, 0]``, and (2, M) the sums of squared
    ideal-coordinate distances at those poses."""
    qx = r[..., 0, 0:1] * px + r[..., 0, 1:2] * py  # (2, M, N)
    qy = r[..., 1, 0:1] * px + r[..., 1, 1:2] * py
    qz = r[..., 2, 0:1] * px + r[..., 2, 1:2] * py
    # Rows (-1, 0, u) and (0, -1, v), right-hand sides qx - u qz and qy - v qz
    bx, by = qx - u * qz, qy - v * qz
    m = len(u)
    normal = np.zeros((2, m, 3, 3))  # (the same for both rotations)
    normal[..., 0, 0] = normal[..., 1, 1] = px.shape[1]
    normal[..., 0, 2] = normal[..., 2, 0] = -_sum(u, axis=1)
    normal[..., 1, 2] = normal[..., 2, 1] = -_sum(v, axis=1)
    normal[..., 2, 2] = _sum(u * u + v * v, axis=1)
    rhs = np.stack([-_sum(bx, axis=2), -_sum(by, axis=2), _sum(u * bx + v * by, axis=2)], axis=2)
    t = _solve_or_nan(normal.reshape(2 * m, 3, 3), rhs.reshape(2 * m, 3)).reshape(2, m, 3)
    z = qz + t[..., 2:3]
    du, dv = u - (qx + t[..., 0:1]) / z, v - (qy + t[..., 1:2]) / z
    return t, _sum(du * du + dv * dv, axis=2)


def _solve_or_nan(normal: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(M, K) solutions of (M, K, K) systems; NaN rows where a system is singular (the image is not served).

    Called under :func:`planar_poses`' ``np.errstate(all="ignore")``: numpy.linalg's gufunc itself fills a singular
    system's row with NaN and only flags it as invalid (which ``numpy.linalg.solve`` turns into a LinAlgError), so
    that it is called here as it is (the same bits as numpy's solve), without an error state of its own per call."""
    if _linalg._umath_linalg is not None:
        return _linalg._umath_linalg.solve1(normal, rhs, signature="dd->d")
    try:  # pragma: no cover (a numpy release without the gufunc module)
        return _linalg.solve(normal, rhs)
    except np.linalg.LinAlgError:  # pragma: no cover
        out = np.full(rhs.shape, np.nan)
        for i in range(len(rhs)):
            try:
                out[i] = _linalg.solve(normal[i], rhs[i])
            except np.linalg.LinAlgError:
                pass
        return out


def _refine(pose, pts, uv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Newton on the squared ideal-coordinate distances of (M,) poses (M, 4, 4) from their starts, each image
    until its step is below ``STEP_TOLERANCE``: (poses, (M,) whether each converged, (M,) whether every point lies
    in front of the camera)."""
    pose = pose.copy()
    m, n = uv.shape[:2]
    points = np.ones((m, 4, n))  # homogeneous (M, 4, N): a point's camera coordinates are one product
    points[:, :3] = pts.transpose(0, 2, 1)
    # Coordinate planes ((2, M, N), (3, M, N)): each coordinate of every image's marks one contiguous array, so that
    # each elementwise operation below is one flat pass (numpy's ufuncs take several times as long on strided
    # slices of these sizes, 3 us against 0.5; an assignment into a strided slice does not).
    measured = np.ascontiguousarray(uv.transpose(2, 0, 1))
    planes = np.empty((3, m, n))
    converged, broken = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    # d (x/z, y/z) / d [rot, trans] of a camera-frame perturbation: rows [q x a, a], a = d ideal / d q; laid out
    # (M, 6, 2, N) so that each entry is one contiguous block (u's rows, then v's), the residuals a seventh row, so
    # that the normal matrix and the gradient are one product ([J; r] J^T, a gemm: two products before, the first
    # of them BLAS's slower syrk for J J^T). One buffer for every step (the images still moving in its first rows),
    # its two zero entries written once.
    jac = np.empty((m, 7, 2, n))
    jac[:, 4, 0] = jac[:, 3, 1] = 0.0
    rows = np.arange(m)  # the images still moving, and their poses, points and marks (gathered when one stops)
    at, at_points, at_measured = pose, points, measured
    for _ in range(_MAX_STEPS):
        k = len(rows)
        x, y, z = np.matmul(at[:, :3], at_points, out=planes[:, :k].transpose(1, 0, 2)).transpose(1, 0, 2)
        iz = 1.0 / z
        pu, pv = x * iz, y * iz
        j = jac[:k]
        # (The same products, sums and negations as the rows were computed in place before: bit for bit.)
        pu_pv = pu * pv
        j[:, 0, 0] = -pu_pv
        j[:, 1, 1] = pu_pv
        j[:, 1, 0] = pu * pu + 1.0
        j[:, 0, 1] = -1.0 - pv * pv
        j[:, 2, 0] = -pv
        j[:, 2, 1] = pu
        j[:, 3, 0] = j[:, 4, 1] = iz
        j[:, 5, 0] = -(pu * iz)
        j[:, 5, 1] = -(pv * iz)
        j[:, 6, 0] = at_measured[0] - pu
        j[:, 6, 1] = at_measured[1] - pv
        a = j.reshape(k, 7, 2 * n)
        both = a @ a[:, :6].transpose(0, 2, 1)  # (k, 7, 6): J J^T above, (J r)^T below
        step = _solve_or_nan(both[:, :6], both[:, 6])
        finite = np.isfinite(step)
        bad = None if _all(finite, axis=None) else ~_all(finite, axis=1)  # (a singular system: not served)
        if bad is not None:
            step[bad] = 0.0
            broken[rows[bad]] = True
        at = moved_poses(step, at)
        stop = _largest(np.abs(step), axis=1) < STEP_TOLERANCE
        if bad is not None:
            stop |= bad
        if _any(stop):
            pose[rows] = at
            converged[rows[stop if bad is None else stop & ~bad]] = True
            if _all(stop):
                break
            keep = ~stop
            rows, at, at_points, at_measured = rows[keep], at[keep], at_points[keep], at_measured[:, keep]
    else:
        pose[rows] = at
    z = (pose[:, 2:3, :3] @ pts.transpose(0, 2, 1))[:, 0] + pose[:, 2, 3:]
    in_front = _all(z > 0.0, axis=1)
    return pose, converged & ~broken, in_front


def moved_poses(step: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(M, 4, 4) poses ``pose`` (M, 4, 4) moved by Gauss-Newton steps ``step`` (M, 6) [w, v] of a camera-frame
    (left) perturbation: rotated by the Cayley rotation of ``w``, ``C = I + (K + K^2 / 2) / (1 + |w|^2 / 4)``
    (``K`` the skew matrix of ``w``; orthonormal to rounding), then shifted by ``v``.

    A retraction, as ``Exp([w, v]) @ pose``: a point moves by ``w x q + v`` to first order, so a Gauss-Newton
    iteration stops at the same minimum (where the gradient vanishes) whichever it takes; it differs from the
    exponential at the second order of the step (``Exp`` also shifts by ``w x v / 2``; its rotation differs at the
    third), 1e-16 for the last steps of a fit (below 1e-8), and costs half the numpy calls of
    :func:`graphcal.transforms.exp_se3`.
    """
    w = step[:, :3]
    m = len(step)
    skew = (w @ _SKEW_MAP).reshape(m, 3, 3)
    move = np.empty((m, 4, 4))
    rot = move[:, :3, :3]
    np.multiply(skew @ skew, 0.5, out=rot)
    rot += skew
    rot /= (1.0 + 0.25 * _c_einsum("mi,mi->m", w, w))[:, None, None]
    rot += _EYE3
    move[:, :3, 3] = step[:, 3:]
    move[:, 3] = _LAST_ROW
    return move @ pose


_EYE3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
for _constant in (_EYE3, _LAST_ROW):
    _constant.flags.writeable = False
