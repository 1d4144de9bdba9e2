"""HALCON's pose and HomMat3D operators, by their HALCON names and with HALCON's argument order.

A thin translation layer over :mod:`graphcal.pose` and :mod:`graphcal.io.pose_files`. Poses are 7-value lists
``[Tx, Ty, Tz, R1, R2, R3, Type]`` (Euler angles in DEGREES), HomMat3D values are 12-value lists (row-major
3x4, the row (0, 0, 0, 1) implied), and lengths stay in the caller's unit, as in HALCON. Outputs are returned
(HALCON's output control parameters); an operator with several outputs returns a tuple in HALCON's order.

Differences from HALCON, on purpose (docs/conventions.md): HomMat3D inputs must be RIGID (HALCON also handles
scaling and shear); a non-rigid matrix raises InputError.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from graphcal import pose as _pose
from graphcal.errors import InputError
from graphcal.io.pose_files import read_halcon_pose_file, write_halcon_pose_file

__all__ = [
    "create_pose",
    "get_pose_type",
    "convert_pose_type",
    "pose_to_hom_mat3d",
    "hom_mat3d_to_pose",
    "pose_invert",
    "pose_compose",
    "hom_mat3d_identity",
    "hom_mat3d_rotate",
    "hom_mat3d_rotate_local",
    "hom_mat3d_translate",
    "hom_mat3d_translate_local",
    "hom_mat3d_compose",
    "hom_mat3d_invert",
    "affine_trans_point_3d",
    "read_pose",
    "write_pose",
]


# ----------------------------------------------------------------------------------------------------------
# Argument checks shared by the operators
# ----------------------------------------------------------------------------------------------------------


def _number(x: Any, name: str) -> float:
    if isinstance(x, (list, tuple, np.ndarray)) and np.size(x) == 1:
        x = np.asarray(x).reshape(-1)[0]  # HALCON passes single values as 1-tuples
    if isinstance(x, bool) or not isinstance(x, (numbers.Real, np.floating, np.integer)):
        raise InputError(name, f"must be a number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {v}")
    return v


def _hom_mat3d(x: Any, name: str) -> np.ndarray:
    """A 12-value HomMat3D as a validated rigid (4, 4) matrix."""
    if isinstance(x, (str, bytes)):
        raise InputError(name, f"must be a HomMat3D of 12 numbers, got a string {x!r}")
    try:
        arr = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(name, f"must be a HomMat3D of 12 numbers, got {x!r}") from None
    if arr.size != 12:
        raise InputError(name, f"a HomMat3D has 12 values (row-major 3x4), got {arr.size}")
    M = np.eye(4)
    M[:3, :] = arr.reshape(3, 4)
    try:
        return _pose.as_transform(M, name)
    except InputError as exc:
        raise InputError(name, f"{exc.problem} (graphcal's hom_mat3d operators handle rigid transforms only)") from None


def _to_hom_mat3d(M: np.ndarray) -> list:
    return [float(v) for v in M[:3, :].reshape(-1)]


def _type_from_strings(order_of_transform: Any, order_of_rotation: Any, view_of_transform: Any) -> _pose.PoseType:
    return _pose.PoseType(order_of_transform, order_of_rotation, view_of_transform)


# ----------------------------------------------------------------------------------------------------------
# Poses
# ----------------------------------------------------------------------------------------------------------


def create_pose(
    tx: float,
    ty: float,
    tz: float,
    rx: float,
    ry: float,
    rz: float,
    order_of_transform: str = "Rp+T",
    order_of_rotation: str = "gba",
    view_of_transform: str = "point",
) -> list:
    """Create a 3D pose (HALCON ``create_pose``).

    Parameters
    ----------
    tx, ty, tz : float
        Translation, in the caller's unit (HALCON documents metres).
    rx, ry, rz : float
        Rotation: Euler angles in DEGREES ('gba', 'abg') or Rodriguez (Gibbs) vector components.
    order_of_transform : {'Rp+T', 'R(p-T)'}
    order_of_rotation : {'gba', 'abg', 'rodriguez'}
    view_of_transform : {'point', 'coordinate_system'}

    Returns
    -------
    list
        ``[tx, ty, tz, rx, ry, rz, code]``: the six values as given (no wrapping) and the int type code.
    """
    pt = _type_from_strings(order_of_transform, order_of_rotation, view_of_transform)
    values = [_number(v, n) for v, n in zip((tx, ty, tz, rx, ry, rz), ("tx", "ty", "tz", "rx", "ry", "rz"))]
    return values + [pt.code]


def get_pose_type(pose: Any) -> tuple[str, str, str]:
    """The representation of a pose (HALCON ``get_pose_type``).

    Returns
    -------
    (order_of_transform, order_of_rotation, view_of_transform) : tuple of str
    """
    p = _pose.check_halcon_pose(pose, "pose")
    pt = _pose.PoseType.from_code(p[6], "pose")
    return pt.order_of_transform, pt.order_of_rotation, pt.view_of_transform


def convert_pose_type(pose: Any, order_of_transform: str, order_of_rotation: str, view_of_transform: str) -> list:
    """The same rigid transform in another representation type (HALCON ``convert_pose_type``).

    Parameters
    ----------
    pose : 7-value pose, any type
    order_of_transform, order_of_rotation, view_of_transform : str
        The target type (see :func:`create_pose`).

    Returns
    -------
    list
        7-value pose of the target type; Euler angles wrapped to [0, 360).
    """
    pt = _type_from_strings(order_of_transform, order_of_rotation, view_of_transform)
    H = _pose.halcon_pose_to_matrix(pose)
    return _pose.matrix_to_halcon_pose(H, pt)


def pose_to_hom_mat3d(pose: Any) -> list:
    """HomMat3D of a pose (HALCON ``pose_to_hom_mat3d``).

    Parameters
    ----------
    pose : 7-value pose
        Transforms points from cs1 to cs2 (p2 = H p1).

    Returns
    -------
    list of 12 float
        Row-major 3x4 ``[r11, r12, r13, tx, r21, r22, r23, ty, r31, r32, r33, tz]``.
    """
    return _to_hom_mat3d(_pose.halcon_pose_to_matrix(pose))


def hom_mat3d_to_pose(hom_mat3d: Any) -> list:
    """Pose of a rigid HomMat3D (HALCON ``hom_mat3d_to_pose``), always of type 0 ('Rp+T', 'gba', 'point').

    Angles are wrapped to [0, 360) with Ry from [-90, 90] before wrapping; at gimbal lock Rz = 0. A nearly
    rigid matrix (orthonormal to 1e-6) is projected to the closest rotation first.
    """
    return _pose.matrix_to_halcon_pose(_hom_mat3d(hom_mat3d, "hom_mat3d"), 0)


def pose_invert(pose: Any) -> list:
    """Invert each pose of a tuple of poses (HALCON ``pose_invert``).

    Parameters
    ----------
    pose : 7*n values
        One or several concatenated poses.

    Returns
    -------
    list
        7*n values; each inverse keeps the type of its input pose (HALCON: "The returned poses have the same
        types as the original poses").
    """
    poses = _pose.check_halcon_poses(pose, "pose")
    out: list = []
    for p in poses:
        out += _pose.matrix_to_halcon_pose(_pose.invert(_pose.halcon_pose_to_matrix(p)), int(p[6]))
    return out


def pose_compose(pose_left: Any, pose_right: Any) -> list:
    """Compose poses (HALCON ``pose_compose``): the pose of H(left) @ H(right).

    Parameters
    ----------
    pose_left, pose_right : 7*n values
        Equal numbers of poses (composed pairwise), or one side holds a single pose (used with every pose of
        the other side).

    Returns
    -------
    list
        7*n values. Each result keeps the type of its inputs when both have the same type, else it is type 0
        (as HALCON documents).
    """
    left = _pose.check_halcon_poses(pose_left, "pose_left")
    right = _pose.check_halcon_poses(pose_right, "pose_right")
    if len(left) != len(right) and len(left) != 1 and len(right) != 1:
        raise InputError(
            "pose_right",
            f"holds {len(right)} poses but pose_left holds {len(left)}; they must match or one must hold one pose",
        )
    n = max(len(left), len(right))
    out: list = []
    for i in range(n):
        pl = left[0 if len(left) == 1 else i]
        pr = right[0 if len(right) == 1 else i]
        H = _pose.halcon_pose_to_matrix(pl) @ _pose.halcon_pose_to_matrix(pr)
        code = int(pl[6]) if int(pl[6]) == int(pr[6]) else 0
        out += _pose.matrix_to_halcon_pose(H, code)
    return out


# ----------------------------------------------------------------------------------------------------------
# HomMat3D
# ----------------------------------------------------------------------------------------------------------


def hom_mat3d_identity() -> list:
    """The identity HomMat3D (HALCON ``hom_mat3d_identity``): 12 values."""
    return _to_hom_mat3d(np.eye(4))


def _axis_rotation(phi: Any, axis: Any) -> np.ndarray:
    angle = _number(phi, "phi")
    if isinstance(axis, str):
        if axis not in ("x", "y", "z"):
            raise InputError("axis", f"must be 'x', 'y', 'z' or a 3-vector, got {axis!r}")
        return {"x": _pose.rotation_x, "y": _pose.rotation_y, "z": _pose.rotation_z}[axis](angle)
    if isinstance(axis, (list, tuple)) and len(axis) == 1 and isinstance(axis[0], str):
        return _axis_rotation(phi, axis[0])
    return _pose.rotation_about_axis(axis, angle, "axis")


def hom_mat3d_rotate(hom_mat3d: Any, phi: Any, axis: Any, px: Any, py: Any, pz: Any) -> list:
    """Add a rotation about a fixed point, in the global frame (HALCON ``hom_mat3d_rotate``).

    ``result = T(p) @ R @ T(-p) @ H``: the rotation is applied AFTER ``hom_mat3d``.

    Parameters
    ----------
    hom_mat3d : 12 values
        Input rigid transform.
    phi : float
        Rotation angle in RADIANS (right-handed).
    axis : {'x', 'y', 'z'} or 3-vector
        Rotation axis direction (a vector need not be unit length).
    px, py, pz : float
        The fixed point of the rotation (caller's length unit).

    Returns
    -------
    list of 12 float
    """
    H = _hom_mat3d(hom_mat3d, "hom_mat3d")
    R = _axis_rotation(phi, axis)
    p = np.array([_number(px, "px"), _number(py, "py"), _number(pz, "pz")])
    A = np.eye(4)
    A[:3, :3] = R
    A[:3, 3] = p - R @ p  # T(p) R T(-p)
    return _to_hom_mat3d(A @ H)


def hom_mat3d_rotate_local(hom_mat3d: Any, phi: Any, axis: Any) -> list:
    """Add a rotation about an axis of the LOCAL frame (HALCON ``hom_mat3d_rotate_local``): ``H @ R``.

    ``phi`` in RADIANS; ``axis`` as in :func:`hom_mat3d_rotate`.
    """
    H = _hom_mat3d(hom_mat3d, "hom_mat3d")
    A = np.eye(4)
    A[:3, :3] = _axis_rotation(phi, axis)
    return _to_hom_mat3d(H @ A)


def hom_mat3d_translate(hom_mat3d: Any, tx: Any, ty: Any, tz: Any) -> list:
    """Add a translation in the global frame (HALCON ``hom_mat3d_translate``): ``result = T @ H``."""
    H = _hom_mat3d(hom_mat3d, "hom_mat3d")
    T = np.eye(4)
    T[:3, 3] = [_number(tx, "tx"), _number(ty, "ty"), _number(tz, "tz")]
    return _to_hom_mat3d(T @ H)


def hom_mat3d_translate_local(hom_mat3d: Any, tx: Any, ty: Any, tz: Any) -> list:
    """Add a translation along the LOCAL axes (HALCON ``hom_mat3d_translate_local``): ``result = H @ T``."""
    H = _hom_mat3d(hom_mat3d, "hom_mat3d")
    T = np.eye(4)
    T[:3, 3] = [_number(tx, "tx"), _number(ty, "ty"), _number(tz, "tz")]
    return _to_hom_mat3d(H @ T)


def hom_mat3d_compose(hom_mat3d_left: Any, hom_mat3d_right: Any) -> list:
    """Product ``left @ right`` of two HomMat3D (HALCON ``hom_mat3d_compose``); ``a_H_c = a_H_b @ b_H_c``."""
    L = _hom_mat3d(hom_mat3d_left, "hom_mat3d_left")
    R = _hom_mat3d(hom_mat3d_right, "hom_mat3d_right")
    return _to_hom_mat3d(L @ R)


def hom_mat3d_invert(hom_mat3d: Any) -> list:
    """Inverse of a rigid HomMat3D (HALCON ``hom_mat3d_invert``): ``a_H_b -> b_H_a``."""
    return _to_hom_mat3d(_pose.invert(_hom_mat3d(hom_mat3d, "hom_mat3d")))


def affine_trans_point_3d(hom_mat3d: Any, px: Any, py: Any, pz: Any) -> tuple:
    """Transform 3D points (HALCON ``affine_trans_point_3d``): ``q = H @ p``.

    Parameters
    ----------
    hom_mat3d : 12 values
        Rigid transform from the points' frame (cs1) to the output frame (cs2).
    px, py, pz : float or sequences of equal length
        Point coordinates in cs1 (caller's unit).

    Returns
    -------
    (qx, qy, qz)
        Floats for scalar input, lists of floats for sequence input.
    """
    H = _hom_mat3d(hom_mat3d, "hom_mat3d")
    scalar = all(np.ndim(v) == 0 for v in (px, py, pz))
    cols = []
    for v, name in ((px, "px"), (py, "py"), (pz, "pz")):
        if isinstance(v, (str, bytes)):
            raise InputError(name, f"must be numbers, got a string {v!r}")
        try:
            a = np.asarray(v, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(name, f"must be numbers, got {v!r}") from None
        if not np.all(np.isfinite(a)):
            raise InputError(name, "must be finite")
        cols.append(a)
    if not (len(cols[0]) == len(cols[1]) == len(cols[2])):
        raise InputError(
            "py" if len(cols[1]) != len(cols[0]) else "pz",
            f"px, py, pz must have the same length, got {[len(c) for c in cols]}",
        )
    P = np.vstack(cols)
    Q = H[:3, :3] @ P + H[:3, 3:4]
    if scalar:
        return float(Q[0, 0]), float(Q[1, 0]), float(Q[2, 0])
    return [float(v) for v in Q[0]], [float(v) for v in Q[1]], [float(v) for v in Q[2]]


# ----------------------------------------------------------------------------------------------------------
# Files
# ----------------------------------------------------------------------------------------------------------


def read_pose(file_name: Any) -> list:
    """Read a pose file (HALCON ``read_pose``); values as stored, no unit conversion."""
    return read_halcon_pose_file(file_name)


def write_pose(pose: Any, file_name: Any, *, halcon_version_line: str | None = None) -> None:
    """Write a pose file in HALCON's layout (HALCON ``write_pose``).

    Like HALCON's operator this REPLACES an existing file (scripts ported from HDevelop rerun it), but the
    write is atomic. The Pythonic :func:`graphcal.io.pose_files.write_halcon_pose_file` refuses to overwrite
    unless asked.

    Parameters
    ----------
    pose : 7-value pose
    file_name : str or os.PathLike
    halcon_version_line : str, optional
        graphcal extension: the version/date comment line (default ``# graphcal <version> --  <date>``).
    """
    write_halcon_pose_file(pose, file_name, overwrite=True, halcon_version_line=halcon_version_line)
