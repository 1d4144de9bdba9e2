"""Rigid transforms and rotations: validated (4, 4) matrices, elementary rotations, quaternions, the nearest
rotation, gtsam conversions and the angle between two rotations.

Frames are named in variables: ``cam_H_tool`` is a (4, 4) homogeneous matrix that maps tool coordinates into
the camera frame (``p_cam = cam_H_tool @ p_tool``). Transforms compose by matching inner names
(``cam_H_cal = cam_H_tool @ tool_H_cal``). Angles are in radians; lengths in whatever unit the caller uses
(graphcal uses metres inside). HALCON's 7-value poses are built on these in :mod:`graphcal.pose`, which also
re-exports every name here.

All arrays returned are float64.
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from graphcal.errors import InputError

if TYPE_CHECKING:
    import gtsam


def _is_gtsam(value: Any, kind: str) -> bool:
    """Whether ``value`` is a ``gtsam.<kind>``, without importing gtsam: no value can be one before it is imported
    (so that the command line's ``convert`` never loads the solver)."""
    module = sys.modules.get("gtsam")
    return module is not None and isinstance(value, getattr(module, kind))


__all__ = [
    "ORTHONORMAL_TOL",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "rotation_about_axis",
    "quaternion_wxyz_to_rotation",
    "rotation_to_quaternion_wxyz",
    "project_to_rotation",
    "as_transform",
    "as_transforms",
    "to_pose3",
    "from_pose3",
    "invert",
    "rotation_angle",
    "skew_matrices",
    "adjoints",
    "exp_se3",
]

# A rotation matrix must be orthonormal to this (max abs entry of R^T R - I) to count as a rotation.
ORTHONORMAL_TOL = 1e-4  # rotations printed with 6 significant digits are off by ~1e-6: accept and clean them


# ----------------------------------------------------------------------------------------------------------
# Validation helpers
# ----------------------------------------------------------------------------------------------------------


def _float_vector(x: Any, n: int, name: str) -> np.ndarray:
    """x as a finite float (n,) vector or InputError naming ``name``."""
    if isinstance(x, (str, bytes)):
        raise InputError(name, f"must be {n} numbers, got a string {x!r}")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"must be {n} numbers, got {x!r}") from None
    if arr.ndim != 1 or arr.shape[0] != n:
        raise InputError(name, f"must be {n} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(name, f"must be finite, got {arr.tolist()}")
    return arr.copy()


# ----------------------------------------------------------------------------------------------------------
# Elementary rotations
# ----------------------------------------------------------------------------------------------------------


def rotation_x(angle: float) -> np.ndarray:
    """(3, 3) right-handed rotation about x by ``angle`` RADIANS."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle: float) -> np.ndarray:
    """(3, 3) right-handed rotation about y by ``angle`` RADIANS."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle: float) -> np.ndarray:
    """(3, 3) right-handed rotation about z by ``angle`` RADIANS."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_about_axis(axis: Any, angle: float, name: str = "axis") -> np.ndarray:
    """(3, 3) right-handed rotation by ``angle`` RADIANS about the direction ``axis`` (3-vector, any length > 0)."""
    a = _float_vector(axis, 3, name)
    norm = float(np.linalg.norm(a))
    if norm < 1e-12:
        raise InputError(name, f"rotation axis must be a non-zero 3-vector, got {a.tolist()}")
    n = a / norm
    K = _skew(n)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def quaternion_wxyz_to_rotation(q: Any, name: str = "quaternion") -> np.ndarray:
    """(3, 3) rotation of a unit quaternion given scalar first ``[w, x, y, z]`` (normalised here).

    Raises InputError if the quaternion is not 4 finite numbers or has (near) zero norm.
    """
    q = _float_vector(q, 4, name)
    n = float(np.linalg.norm(q))
    if n < 1e-12:
        raise InputError(name, "quaternion must have a non-zero norm")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` (w >= 0) of a (3, 3) rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    # Pick the largest of the four candidates for numerical stability.
    cands = [tr, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        s = math.sqrt(max(tr + 1.0, 0.0)) * 2.0
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif k == 1:
        s = math.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0)) * 2.0
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif k == 2:
        s = math.sqrt(max(1.0 + R[1, 1] - R[0, 0] - R[2, 2], 0.0)) * 2.0
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(max(1.0 + R[2, 2] - R[0, 0] - R[1, 1], 0.0)) * 2.0
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def project_to_rotation(m: Any) -> np.ndarray:
    """The rotation matrix nearest to a (3, 3) matrix, in the Frobenius norm (SVD, determinant +1).

    Parameters
    ----------
    m : (3, 3) array_like of float
        A matrix close to a rotation (e.g. a sum or an average of rotations, or a rotation printed with few
        digits); frames and units are those of the rotation it stands for.

    Returns
    -------
    (3, 3) float ndarray
        ``U diag(1, 1, d) V^T`` for ``m = U S V^T`` with ``d = sign(det(U V^T))``: orthonormal with determinant
        +1, the orthogonal polar factor of ``m`` when ``det(m) > 0``.

    Raises
    ------
    InputError
        If ``m`` is not a (3, 3) array of finite numbers.
    """
    try:
        a = np.asarray(m, dtype=float)
    except (TypeError, ValueError):
        raise InputError("m", f"must be a 3x3 matrix of numbers, got {type(m).__name__}") from None
    if a.shape != (3, 3):
        raise InputError("m", f"must be a 3x3 matrix, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError("m", "must be finite, got NaN or inf entries")
    u, _, vt = np.linalg.svd(a)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


# ----------------------------------------------------------------------------------------------------------
# Validated 4x4 transforms and gtsam
# ----------------------------------------------------------------------------------------------------------


_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def _transposed_hint(M: np.ndarray) -> str:
    """' (transposed? ...)' when the translation sits in the last row and the last column is (0, 0, 0, 1): a
    row-major matrix read as column-major (or written from a library that stores the transpose)."""
    if np.abs(M[:, 3] - _LAST_ROW).max() <= 1e-9:
        return " (transposed? the translation belongs in the last column; pass the matrix's transpose)"
    return ""


def as_transform(x: Any, name: str = "transform") -> np.ndarray:
    """Validate a rigid transform and return a clean float64 (4, 4) copy.

    Parameters
    ----------
    x : (4, 4) array-like or gtsam.Pose3
        Homogeneous rigid transform ``[[R, t], [0, 0, 0, 1]]`` (any length unit).
    name : str
        Parameter name used in error messages.

    Returns
    -------
    (4, 4) float ndarray
        The transform with R re-orthonormalised by SVD (if it was off by more than rounding, up to 1e-4) and the
        last row exactly (0, 0, 0, 1).

    Raises
    ------
    InputError
        Wrong shape, non-finite values, last row not (0, 0, 0, 1) (to 1e-9), R not orthonormal to 1e-4
        (max abs entry of R^T R - I), or det(R) < 0 (a reflection).
    """
    if _is_gtsam(x, "Pose3"):
        return x.matrix().astype(float)
    if isinstance(x, (str, bytes)):
        raise InputError(name, f"must be a 4x4 rigid transform, got a string {x!r}")
    try:
        M = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"must be a 4x4 rigid transform, got {type(x).__name__}") from None
    if M.shape != (4, 4):
        raise InputError(name, f"must be a 4x4 rigid transform, got shape {M.shape}")
    # (Array methods and Python floats: this runs for every pose the API takes, numpy's wrappers cost 10x more.)
    if not np.isfinite(M).all():
        raise InputError(name, "must be finite, got NaN or inf entries")
    if np.abs(M[3] - _LAST_ROW).max() > 1e-9:
        raise InputError(name, f"last row must be [0, 0, 0, 1], got {M[3].tolist()}{_transposed_hint(M)}")
    R = M[:3, :3]
    err = float(np.abs(R.T @ R - _EYE3).max())
    if err > ORTHONORMAL_TOL:
        raise InputError(
            name, f"rotation part is not orthonormal (max |R^T R - I| = {err:.3g} > {ORTHONORMAL_TOL:g}): not rigid"
        )
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        raise InputError(name, "rotation part has det -1 (a reflection), not a rotation")
    if err > 1e-13:  # already orthonormal to rounding (the usual case): keep it as it is, bit for bit
        U, _, Vt = np.linalg.svd(R)
        M[:3, :3] = U @ Vt
    M[3] = [0.0, 0.0, 0.0, 1.0]
    return M


def as_transforms(xs: Any, name: str = "transforms") -> np.ndarray:
    """Validate a sequence of rigid transforms (each as in :func:`as_transform`).

    Parameters
    ----------
    xs : (N, 4, 4) array-like, or a sequence of (4, 4) arrays / gtsam.Pose3
    name : str
        Messages name the element as ``name[i]``.

    Returns
    -------
    (N, 4, 4) float ndarray
    """
    if _is_gtsam(xs, "Pose3") or isinstance(xs, (str, bytes)):
        raise InputError(name, "must be a sequence of 4x4 rigid transforms")
    if isinstance(xs, np.ndarray):
        if xs.ndim != 3:
            raise InputError(name, f"must be an (N, 4, 4) array, got shape {xs.shape}")
        fast = _clean_transforms(xs)
        if fast is not None:
            return fast
        items = list(xs)
    else:
        try:
            items = list(xs)
        except TypeError:
            raise InputError(name, f"must be a sequence of 4x4 rigid transforms, got {type(xs).__name__}") from None
    if not items:
        return np.zeros((0, 4, 4))
    return np.stack([as_transform(item, f"{name}[{i}]") for i, item in enumerate(items)])


def _clean_transforms(xs: np.ndarray) -> np.ndarray | None:
    """:func:`as_transforms` of an (N, 4, 4) array all at once when every transform is rigid and orthonormal to
    rounding (the usual case: what :func:`as_transform` returns bit for bit, each kept as it is); None otherwise, for
    the one-at-a-time check that names the first bad one or re-orthonormalises."""
    if xs.shape[1:] != (4, 4) or not len(xs) or xs.dtype.kind not in "fiu":
        return None
    m = xs.astype(float)  # (a copy)
    if not np.isfinite(m).all() or np.abs(m[:, 3] - _LAST_ROW).max() > 1e-9:
        return None
    r = m[:, :3, :3]
    # Below as_transform's 1e-13 by more than the rounding of a different summation order (a few 1e-16).
    if np.abs(np.swapaxes(r, 1, 2) @ r - _EYE3).max() > 1e-13 - 1e-15 or (np.linalg.det(r) < 0).any():
        return None
    m[:, 3] = _LAST_ROW
    return m


def to_pose3(H: Any) -> gtsam.Pose3:
    """gtsam.Pose3 of a rigid (4, 4) transform (validated by :func:`as_transform`)."""
    import gtsam

    M = as_transform(H, "H")
    return gtsam.Pose3(gtsam.Rot3(M[:3, :3]), M[:3, 3].copy())


def from_pose3(p: Any) -> np.ndarray:
    """(4, 4) float ndarray of a gtsam.Pose3."""
    if not _is_gtsam(p, "Pose3"):
        raise InputError("p", f"must be a gtsam.Pose3, got {type(p).__name__}")
    return np.array(p.matrix(), dtype=float)


def invert(H: Any) -> np.ndarray:
    """Rigid inverse of a (4, 4) transform: ``a_H_b -> b_H_a = [[R^T, -R^T t], [0, 1]]``."""
    M = as_transform(H, "H")
    R, t = M[:3, :3], M[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def _rotation_part(R: Any, name: str) -> np.ndarray:
    if _is_gtsam(R, "Rot3"):
        return R.matrix()
    if _is_gtsam(R, "Pose3"):
        return R.rotation().matrix()
    try:
        M = np.asarray(R, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"must be a 3x3 rotation or 4x4 transform, got {type(R).__name__}") from None
    if M.shape == (4, 4):
        return as_transform(M, name)[:3, :3]
    if M.shape != (3, 3):
        raise InputError(name, f"must be a 3x3 rotation or 4x4 transform, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InputError(name, "must be finite")
    return M


def rotation_angle(R_a: Any, R_b: Any) -> float:
    """Geodesic angle in RADIANS (in [0, pi]) between two rotations.

    Parameters
    ----------
    R_a, R_b : (3, 3) rotation, (4, 4) transform, gtsam.Rot3 or gtsam.Pose3
        Only the rotation parts are compared.
    """
    return angle_between(_rotation_part(R_a, "R_a"), _rotation_part(R_b, "R_b"))


def angle_between(A: np.ndarray, B: np.ndarray) -> float:
    """:func:`rotation_angle` of two (3, 3) rotation matrices the caller built (not checked), radians."""
    D = A.T @ B
    # atan2 of (sin, cos) is accurate for small and for near-pi angles, unlike arccos.
    s = 0.5 * math.sqrt((D[2, 1] - D[1, 2]) ** 2 + (D[0, 2] - D[2, 0]) ** 2 + (D[1, 0] - D[0, 1]) ** 2)
    c = 0.5 * (D[0, 0] + D[1, 1] + D[2, 2] - 1.0)
    return float(math.atan2(s, c))


def skew_matrices(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices ``[v]x`` of (..., 3) vectors (``[v]x w = v x w``)."""
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2] = -v[..., 2], v[..., 1]
    s[..., 1, 0], s[..., 1, 2] = v[..., 2], -v[..., 0]
    s[..., 2, 0], s[..., 2, 1] = -v[..., 1], v[..., 0]
    return s


def adjoints(h: np.ndarray) -> np.ndarray:
    """(M, 6, 6) adjoints of (M, 4, 4) rigid transforms in gtsam's tangent order [rot, trans]: [[R, 0], [[t]x R, R]].

    ``Ad(H) xi`` moves a right-perturbation tangent of something to the left of ``H`` (``H Exp(xi) = Exp(Ad(H) xi) H``),
    as ``gtsam.Pose3.AdjointMap`` does for one pose.
    """
    r, t = h[:, :3, :3], h[:, :3, 3]
    ad = np.zeros((len(h), 6, 6))
    ad[:, :3, :3] = r
    ad[:, 3:, 3:] = r
    ad[:, 3:, :3] = np.matmul(skew_matrices(t), r)
    return ad


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """(M, 4, 4) ``Exp(xi)`` of (M, 6) twists [rot, trans] (gtsam's Pose3.Expmap, within rounding): the rotation
    by Rodrigues' formula, the translation ``V v``; Taylor series of the coefficients for tiny angles."""
    w, v = xi[:, :3], xi[:, 3:]
    m = len(xi)
    th2 = _c_einsum("mi,mi->m", w, w)
    small = th2 < 1e-10
    # Each coefficient by its series where the angle is tiny and its closed form elsewhere, elementwise (only the
    # branches some twist needs are computed: a Gauss-Newton's last steps are all tiny). The three in one array
    # (a, b, c), so that a K + b K^2 and b K + c K^2 are one product each (laid out (3, M, 1, 1) for them).
    coef_planes = np.empty((3, m, 1, 1))
    coef = coef_planes.reshape(3, m)
    any_small = bool(np.logical_or.reduce(small))  # (small.any()'s reduction without the method's wrapper)
    if any_small and bool(np.logical_and.reduce(small)):
        np.subtract(_SERIES_FIRST, th2 / _SERIES_DIVISORS, out=coef)
    else:
        th2_safe = np.where(small, 1.0, th2) if any_small else th2
        th = np.sqrt(th2_safe)
        sin = np.sin(th)
        np.divide(sin, th, out=coef[0])
        np.divide(1.0 - np.cos(th), th2_safe, out=coef[1])
        np.divide(th - sin, th2_safe * th, out=coef[2])
        if any_small:
            np.copyto(coef, _SERIES_FIRST - th2 / _SERIES_DIVISORS, where=small)
    # [[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]]: each entry one component (times +-1, plus zeros: exact)
    skew = (w @ _SKEW_MAP).reshape(m, 3, 3)
    skew2 = skew @ skew
    # (I + a K + b K^2, I + b K + c K^2), each sum in the order written
    both = (_EYE3 + coef_planes[:2] * skew) + coef_planes[1:] * skew2
    out = np.zeros((m, 4, 4))
    out[:, :3, :3] = both[0]
    np.matmul(both[1], v[:, :, None], out=out[:, :3, 3:])
    out[:, 3, 3] = 1.0
    return out


# np.einsum without its Python wrapper (np.einsum calls it so when not optimising: the same arithmetic)
try:
    from numpy._core.multiarray import c_einsum as _c_einsum
except ImportError:  # pragma: no cover (a numpy release that moves it)
    _c_einsum = np.einsum

# The series' constant terms and the divisors of th^2 (a = 1 - th^2 / 6, b = 1/2 - th^2 / 24, c = 1/6 - th^2 / 120)
_SERIES_FIRST = np.array([[1.0], [0.5], [1.0 / 6.0]])
_SERIES_DIVISORS = np.array([[6.0], [24.0], [120.0]])
# w @ _SKEW_MAP is the skew matrix of w, flattened: [[0, -w2, w1], [w2, 0, -w0], [-w1, w0, 0]]
_SKEW_MAP = np.zeros((3, 9))
_SKEW_MAP[[2, 1, 2, 0, 1, 0], [1, 2, 3, 5, 6, 7]] = [-1.0, 1.0, 1.0, -1.0, -1.0, 1.0]
for _constant in (_SERIES_FIRST, _SERIES_DIVISORS, _SKEW_MAP):
    _constant.flags.writeable = False

_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def log_se3(h: np.ndarray) -> np.ndarray:
    """(M, 6) twists [rot, trans] of (M, 4, 4) rigid transforms, ``Exp(log_se3(h)) = h`` (gtsam's Pose3.Logmap's
    formulas, within rounding): the rotation vector from the trace and the skew part, a Taylor series next to the
    identity; rotations within 1e-3 of the trace's -1 (half a turn) by gtsam itself."""
    r, t = h[:, :3, :3], h[:, :3, 3]
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    tr_3 = tr - 3.0
    normal = tr_3 < -1e-6
    # (Where every rotation takes one branch, that branch alone: the same values as the selection of both.)
    taylor = None if normal.all() else 0.5 - tr_3 / 12.0 + tr_3**2 / 60.0
    if taylor is None or normal.any():
        theta = np.arccos(np.clip(np.where(normal, (tr - 1.0) / 2.0, 0.0), -1.0, 1.0))
        exact = theta / (2.0 * np.sin(np.where(normal, theta, 1.0)))
        magnitude = exact if taylor is None else np.where(normal, exact, taylor)
    else:  # (all next to the identity: the discrepancies of a fit's images, say)
        magnitude = taylor
    w = magnitude[:, None] * np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], 1)
    angle = np.sqrt(np.einsum("mi,mi->m", w, w))
    big = angle >= 1e-10
    every = big.all()
    safe = angle if every else np.where(big, angle, 1.0)
    axis = w / safe[:, None]
    wt = _cross(axis, t)
    factor = 1.0 - safe / (2.0 * np.tan(0.5 * safe))
    u = t - (0.5 * angle)[:, None] * wt + factor[:, None] * _cross(axis, wt)
    out = np.concatenate([w, u if every else np.where(big[:, None], u, t)], axis=1)
    half_turn = tr + 1.0 < 1e-3
    if half_turn.any():  # gtsam's special case (imported here: this module is imported without the solver)
        import gtsam

        for i in np.flatnonzero(half_turn).tolist():
            out[i] = gtsam.Pose3.Logmap(gtsam.Pose3(h[i]))
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (M, 3) rows, the same products and differences without its axis handling."""
    out = np.empty_like(a)
    np.subtract(a[:, 1] * b[:, 2], a[:, 2] * b[:, 1], out=out[:, 0])
    np.subtract(a[:, 2] * b[:, 0], a[:, 0] * b[:, 2], out=out[:, 1])
    np.subtract(a[:, 0] * b[:, 1], a[:, 1] * b[:, 0], out=out[:, 2])
    return out


def left_perturbation_rows(x: np.ndarray, y: np.ndarray, z: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """(2, 6, K) per pixel coordinate k, d pixel_k / d [w, v] of a camera-frame (left) perturbation of the pose
    that put K points at ``(x, y, z)`` (each (K,)): a point moves by ``w x p + v``, so a row ``a`` of d pixel /
    d p gives ``[p x a, a]``. ``jacobian`` (6, K): d pixel_k / d p_i in row 3 k + i (as
    :meth:`graphcal.cameras.CameraModel.project_planes` returns it)."""
    out = np.empty((2, 6, x.size))
    rows = jacobian.reshape(2, 3, -1)  # (both coordinates' rows in each product)
    a0, a1, a2 = rows[:, 0], rows[:, 1], rows[:, 2]
    np.subtract(y * a2, z * a1, out=out[:, 0])
    np.subtract(z * a0, x * a2, out=out[:, 1])
    np.subtract(x * a1, y * a0, out=out[:, 2])
    out[:, 3:] = rows
    return out
