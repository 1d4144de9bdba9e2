"""HALCON's 3D pose representations, and the pose utilities' one import place.

Frames are named in variables: ``cam_H_tool`` is a (4, 4) homogeneous matrix that maps tool coordinates into
the camera frame (``p_cam = cam_H_tool @ p_tool``). Transforms compose by matching inner names
(``cam_H_cal = cam_H_tool @ tool_H_cal``). The rigid transforms and rotations themselves (``as_transform``,
``invert``, ``rotation_x``, ``project_to_rotation``, ...) live in :mod:`graphcal.transforms` and are importable
from here as well.

A HALCON pose is a 7-value tuple ``[Tx, Ty, Tz, R1, R2, R3, Type]``: a translation (in whatever length unit the
caller uses; graphcal uses metres inside), three rotation values (Euler angles in DEGREES, or the three
components of a Rodriguez/Gibbs vector, unitless) and an integer type code that says how to read the six
numbers. All 12 type codes are supported; :class:`PoseType` decodes them. docs/conventions.md gives the formula
of every type and the reasons behind each inferred choice.

All arrays returned are float64.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from graphcal.errors import InputError
from graphcal.transforms import ORTHONORMAL_TOL as ORTHONORMAL_TOL
from graphcal.transforms import (
    _float_vector,
    _is_gtsam,
    _skew,
    adjoints,
    as_transform,
    as_transforms,
    exp_se3,
    from_pose3,
    invert,
    project_to_rotation,
    quaternion_wxyz_to_rotation,
    rotation_about_axis,
    rotation_angle,
    rotation_to_quaternion_wxyz,
    rotation_x,
    rotation_y,
    rotation_z,
    skew_matrices,
    to_pose3,
)

if TYPE_CHECKING:
    import gtsam

__all__ = [
    "PoseType",
    "ORDER_OF_TRANSFORM",
    "ORDER_OF_ROTATION",
    "VIEW_OF_TRANSFORM",
    "VALID_TYPE_CODES",
    "check_halcon_pose",
    "check_halcon_poses",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "rotation_about_axis",
    "pose_params_to_matrix",
    "matrix_to_pose_params",
    "pose_params_jacobian",
    "tangent_params_jacobian",
    "halcon_pose_to_matrix",
    "matrix_to_halcon_pose",
    "halcon_pose_to_pose3",
    "pose3_to_halcon_pose",
    "as_transform",
    "as_transforms",
    "to_pose3",
    "from_pose3",
    "invert",
    "rotation_angle",
    "skew_matrices",
    "adjoints",
    "exp_se3",
    "quaternion_wxyz_to_rotation",
    "rotation_to_quaternion_wxyz",
    "project_to_rotation",
]

ORDER_OF_TRANSFORM = ("Rp+T", "R(p-T)")
ORDER_OF_ROTATION = ("gba", "abg", "rodriguez")
VIEW_OF_TRANSFORM = ("point", "coordinate_system")
VALID_TYPE_CODES = (0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13)

# Below this value of cos(beta) an Euler decomposition is treated as gimbal-locked (see _euler_from_matrix).
_GIMBAL_TOL = 1e-12
_DEG = math.pi / 180.0


# ----------------------------------------------------------------------------------------------------------
# Pose types
# ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseType:
    """A HALCON pose representation type (the 7th value of a pose tuple).

    Parameters
    ----------
    order_of_transform : {'Rp+T', 'R(p-T)'}
        ``'Rp+T'``: p2 = R p1 + T. ``'R(p-T)'``: p2 = R (p1 - T) (translate first, then rotate).
    order_of_rotation : {'gba', 'abg', 'rodriguez'}
        ``'gba'``: R = Rx(a) Ry(b) Rz(g); ``'abg'``: R = Rz(g) Ry(b) Rx(a) (a, b, g in degrees);
        ``'rodriguez'``: the three values are the Gibbs vector r = tan(theta/2) n.
    view_of_transform : {'point', 'coordinate_system'}
        ``'coordinate_system'`` negates the three rotation values before R is built (the product order is
        kept), see docs/conventions.md.

    Notes
    -----
    ``code = 1*[R(p-T)] + 2*[abg] + 4*[rodriguez] + 8*[coordinate_system]``; valid codes are 0-5 and 8-13.
    """

    order_of_transform: str = "Rp+T"
    order_of_rotation: str = "gba"
    view_of_transform: str = "point"

    def __post_init__(self) -> None:
        for field, value, allowed in (
            ("order_of_transform", self.order_of_transform, ORDER_OF_TRANSFORM),
            ("order_of_rotation", self.order_of_rotation, ORDER_OF_ROTATION),
            ("view_of_transform", self.view_of_transform, VIEW_OF_TRANSFORM),
        ):
            if not isinstance(value, str) or value not in allowed:
                raise InputError(field, f"must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}")

    @property
    def code(self) -> int:
        """The integer type code HALCON stores as the 7th pose value."""
        return (
            1 * (self.order_of_transform == "R(p-T)")
            + 2 * (self.order_of_rotation == "abg")
            + 4 * (self.order_of_rotation == "rodriguez")
            + 8 * (self.view_of_transform == "coordinate_system")
        )

    @property
    def is_euler(self) -> bool:
        """True for the Euler-angle types (angles in degrees), False for Rodriguez types."""
        return self.order_of_rotation != "rodriguez"

    @classmethod
    def from_code(cls, code: Any, name: str = "type_code") -> PoseType:
        """Decode an integer type code (0-5 or 8-13).

        Parameters
        ----------
        code : int
            The type code; an integral float (``2.0``, as read from a numeric tuple) is accepted.
        name : str
            Parameter name used in the error message.

        Raises
        ------
        InputError
            If ``code`` is not one of the 12 valid codes.
        """
        c = _as_type_code(code, name)
        return cls(
            order_of_transform="R(p-T)" if c & 1 else "Rp+T",
            order_of_rotation="rodriguez" if c & 4 else ("abg" if c & 2 else "gba"),
            view_of_transform="coordinate_system" if c & 8 else "point",
        )


def _as_type_code(code: Any, name: str) -> int:
    if isinstance(code, bool) or not isinstance(code, (numbers.Integral, numbers.Real)):
        raise InputError(name, f"type code must be an integer, got {code!r}")
    value = float(code)
    if not math.isfinite(value) or value != int(value):
        raise InputError(name, f"type code must be an integer, got {code!r}")
    c = int(value)
    if c not in VALID_TYPE_CODES:
        raise InputError(name, f"unknown pose type code {c} (valid codes: 0-5 and 8-13)")
    return c


def _pose_type(pose_type: Any, name: str = "pose_type") -> PoseType:
    """Accept a PoseType or an integer code."""
    if isinstance(pose_type, PoseType):
        return pose_type
    return PoseType.from_code(pose_type, name)


# ----------------------------------------------------------------------------------------------------------
# Validated 7-value poses
# ----------------------------------------------------------------------------------------------------------


def check_halcon_pose(pose: Any, name: str = "pose") -> np.ndarray:
    """Validate a 7-value HALCON pose.

    Parameters
    ----------
    pose : sequence of 7 numbers
        ``[Tx, Ty, Tz, R1, R2, R3, Type]``; lengths in the caller's unit, angles in degrees (Euler types).
    name : str
        Parameter name used in error messages.

    Returns
    -------
    (7,) float ndarray
        A copy of the pose; the type code is a float with an integral value.

    Raises
    ------
    InputError
        Wrong length, non-numbers, NaN/inf, or a type code that is not an integer in 0-5, 8-13.
    """
    if isinstance(pose, (str, bytes)):
        raise InputError(name, f"must be a 7-value pose, got a string {pose!r}")
    try:
        values = list(pose)
    except TypeError:
        raise InputError(name, f"must be a 7-value pose, got {pose!r}") from None
    if len(values) != 7:
        raise InputError(name, f"a pose has 7 values [Tx, Ty, Tz, Rx, Ry, Rz, Type], got {len(values)}")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (numbers.Real, np.floating, np.integer)):
            raise InputError(name, f"value {i} must be a number, got {v!r}")
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(name, f"must be finite, got {arr.tolist()}")
    _as_type_code(arr[6], name)
    return arr


def check_halcon_poses(poses: Any, name: str = "poses") -> np.ndarray:
    """Validate a flat tuple of n concatenated HALCON poses (7*n values).

    Returns
    -------
    (n, 7) float ndarray
    """
    if isinstance(poses, (str, bytes)):
        raise InputError(name, f"must be a tuple of 7*n pose values, got a string {poses!r}")
    try:
        values = list(poses)
    except TypeError:
        raise InputError(name, f"must be a tuple of 7*n pose values, got {poses!r}") from None
    if len(values) == 0 or len(values) % 7 != 0:
        raise InputError(name, f"must hold 7*n values (n poses of 7 values), got {len(values)}")
    return np.stack([check_halcon_pose(values[7 * i : 7 * i + 7], f"{name}[{i}]") for i in range(len(values) // 7)])


def _pose_list(arr: np.ndarray) -> list:
    """A (7,) pose as a Python list: 6 floats then an int code."""
    return [float(v) for v in arr[:6]] + [int(arr[6])]


# ----------------------------------------------------------------------------------------------------------
# Rotation part of each representation
# ----------------------------------------------------------------------------------------------------------


def _rotation_sign(pt: PoseType) -> float:
    # 'coordinate_system' negates the three rotation values (product order kept).
    return -1.0 if pt.view_of_transform == "coordinate_system" else 1.0


def _rotation_from_values(r: np.ndarray, pt: PoseType) -> np.ndarray:
    """R of the three rotation values r (degrees or Gibbs components), for the type pt."""
    v = _rotation_sign(pt) * np.asarray(r, dtype=float)
    if pt.order_of_rotation == "rodriguez":
        rr = float(v @ v)
        return ((1.0 - rr) * np.eye(3) + 2.0 * np.outer(v, v) + 2.0 * _skew(v)) / (1.0 + rr)
    a, b, g = v * _DEG
    if pt.order_of_rotation == "gba":
        return rotation_x(a) @ rotation_y(b) @ rotation_z(g)
    return rotation_z(g) @ rotation_y(b) @ rotation_x(a)


def _wrap_degrees(angle_deg: float) -> float:
    """Wrap to [0, 360) as HALCON writes Euler angles."""
    w = math.fmod(angle_deg, 360.0)
    if w < 0.0:
        w += 360.0
    if w >= 360.0:  # -1e-20 + 360 rounds to 360
        w -= 360.0
    return w + 0.0  # turn -0.0 into 0.0


def _euler_from_matrix(R: np.ndarray, order: str) -> tuple[float, float, float]:
    """(a, b, g) in radians with R = Rx(a)Ry(b)Rz(g) ('gba') or Rz(g)Ry(b)Rx(a) ('abg').

    b is in [-90, 90] degrees. The first angle is computed from the large entries and the others from the
    matrix with it removed, which stays accurate next to gimbal lock. At gimbal lock (cos b < 1e-12) g = 0.
    """
    if order == "gba":
        # gamma from the first row: r11 = cb cg, r12 = -cb sg.
        cb_abs = math.hypot(R[0, 0], R[0, 1])
        if cb_abs < _GIMBAL_TOL:
            g = 0.0
            b = math.copysign(math.pi / 2, R[0, 2])
        else:
            g = math.atan2(-R[0, 1], R[0, 0])
            b = math.atan2(R[0, 2], cb_abs)
        cg, sg = math.cos(g), math.sin(g)
        # R Rz(g)^T = Rx(a) Ry(b): its second column is (0, ca, sa).
        ca = sg * R[1, 0] + cg * R[1, 1]
        sa = sg * R[2, 0] + cg * R[2, 1]
        a = math.atan2(sa, ca)
    else:
        # gamma from the first column: r11 = cb cg, r21 = cb sg.
        cb_abs = math.hypot(R[0, 0], R[1, 0])
        if cb_abs < _GIMBAL_TOL:
            g = 0.0
            b = math.copysign(math.pi / 2, -R[2, 0])
        else:
            g = math.atan2(R[1, 0], R[0, 0])
            b = math.atan2(-R[2, 0], cb_abs)
        cg, sg = math.cos(g), math.sin(g)
        # Rz(g)^T R = Ry(b) Rx(a): its second row is (0, ca, -sa).
        ca = -sg * R[0, 1] + cg * R[1, 1]
        sa = -(-sg * R[0, 2] + cg * R[1, 2])
        a = math.atan2(sa, ca)
    return a, b, g


def _values_from_rotation(R: np.ndarray, pt: PoseType) -> np.ndarray:
    """The three rotation values of type pt for the rotation R (inverse of _rotation_from_values)."""
    sign = _rotation_sign(pt)
    if pt.order_of_rotation == "rodriguez":
        # coordinate_system: the values are -r of R, i.e. the Gibbs vector of R^T.
        w, x, y, z = rotation_to_quaternion_wxyz(R)
        if w < 1e-12:
            raise InputError(
                "H", "a rotation by 180 degrees has no Rodriguez (Gibbs) vector tan(theta/2) n; use an Euler type"
            )
        return sign * np.array([x, y, z]) / w
    a, b, g = _euler_from_matrix(R, pt.order_of_rotation)
    return np.array([_wrap_degrees(sign * a / _DEG), _wrap_degrees(sign * b / _DEG), _wrap_degrees(sign * g / _DEG)])


# ----------------------------------------------------------------------------------------------------------
# Pose parameters <-> matrix
# ----------------------------------------------------------------------------------------------------------


def pose_params_to_matrix(params: Any, pose_type: Any) -> np.ndarray:
    """The (4, 4) transform of six pose parameters read in a given HALCON pose type.

    Parameters
    ----------
    params : (6,) array-like
        ``[Tx, Ty, Tz, R1, R2, R3]`` in the type's own meaning: T in the caller's length unit, R1..R3 in
        DEGREES for Euler types ('gba', 'abg') and unitless Gibbs components for 'rodriguez' types.
    pose_type : PoseType or int
        The representation (a PoseType or one of the codes 0-5, 8-13).

    Returns
    -------
    (4, 4) float ndarray
        ``H = [[R, t], [0, 0, 0, 1]]`` with ``t = T`` for 'Rp+T' and ``t = -R T`` for 'R(p-T)'.
    """
    pt = _pose_type(pose_type)
    p = _float_vector(params, 6, "params")
    R = _rotation_from_values(p[3:], pt)
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = p[:3] if pt.order_of_transform == "Rp+T" else -R @ p[:3]
    return H


def matrix_to_pose_params(H: Any, pose_type: Any) -> np.ndarray:
    """Six pose parameters of a rigid transform in a given HALCON pose type (inverse of pose_params_to_matrix).

    Parameters
    ----------
    H : (4, 4) array-like or gtsam.Pose3
        A rigid transform (validated by :func:`as_transform`).
    pose_type : PoseType or int

    Returns
    -------
    (6,) float ndarray
        ``[Tx, Ty, Tz, R1, R2, R3]``. Euler angles are in degrees, each wrapped to [0, 360) as HALCON writes
        them, with the middle angle (b = Ry) from [-90, 90] before wrapping. At gimbal lock (|cos b| < 1e-12)
        the z angle (g) is set to 0 and the x angle takes the whole remaining rotation. Rodriguez values use the
        quaternion with w >= 0 (rotation angle <= 180 deg); an exact 180 deg rotation raises InputError.
        For 'R(p-T)' types T satisfies p2 = R (p1 - T), i.e. T = -R^T t.
    """
    pt = _pose_type(pose_type)
    return rigid_params(as_transform(H, "H"), pt)


def rigid_params(M: np.ndarray, pt: PoseType) -> np.ndarray:
    """:func:`matrix_to_pose_params` of a transform :func:`as_transform` already returned (not checked again)."""
    R, t = M[:3, :3], M[:3, 3]
    out = np.empty(6)
    out[:3] = t if pt.order_of_transform == "Rp+T" else -R.T @ t
    out[3:] = _values_from_rotation(R, pt)
    return out


def _rotation_jacobian(r: np.ndarray, pt: PoseType) -> np.ndarray:
    """(3, 3) d omega / d r: body angular increment per unit change of the three rotation values."""
    sign = _rotation_sign(pt)
    v = sign * np.asarray(r, dtype=float)
    if pt.order_of_rotation == "rodriguez":
        # Cayley map R = (I - [v]x)^-1 (I + [v]x): R^T dR = [2/(1+v.v) (I - [v]x) dv]x.
        return sign * (2.0 / (1.0 + float(v @ v))) * (np.eye(3) - _skew(v))
    a, b, g = v * _DEG
    ex, ey, ez = np.eye(3)
    if pt.order_of_rotation == "gba":
        # R = Rx(a) Ry(b) Rz(g): R^T dR/da = [(Ry Rz)^T ex]x, R^T dR/db = [Rz^T ey]x, R^T dR/dg = [ez]x.
        Rz = rotation_z(g)
        cols = [(rotation_y(b) @ Rz).T @ ex, Rz.T @ ey, ez]
    else:
        # R = Rz(g) Ry(b) Rx(a): R^T dR/da = [ex]x, R^T dR/db = [Rx^T ey]x, R^T dR/dg = [(Ry Rx)^T ez]x.
        Rx = rotation_x(a)
        cols = [ex, Rx.T @ ey, (rotation_y(b) @ Rx).T @ ez]
    return sign * _DEG * np.column_stack(cols)


def _euler_rotation_and_jacobian(r: np.ndarray, pt: PoseType) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_rotation_from_values` and :func:`_rotation_jacobian` of an Euler type at once, each sine and cosine
    computed once, bit for bit theirs: R by the same matrix products; the Jacobian's columns, which those products
    with unit vectors pick out of the elementary rotations (each entry one product or a single value, the rest
    exact zeros), written out (``+ 0.0``: a product's -0.0 is +0.0 there, as the products' sums of zeros give)."""
    sign = _rotation_sign(pt)
    a, b, g = (sign * float(r[0])) * _DEG, (sign * float(r[1])) * _DEG, (sign * float(r[2])) * _DEG
    ca, sa, cb, sb, cg, sg = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    ry = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
    rz = np.array([[cg, -sg, 0.0], [sg, cg, 0.0], [0.0, 0.0, 1.0]])
    s = sign * _DEG
    if pt.order_of_rotation == "gba":
        # columns (Ry Rz)^T ex = [cb cg, -cb sg, sb], Rz^T ey = [sg, cg, 0], ez
        jac = [[cb * cg, sg + 0.0, 0.0], [-(cb * sg) + 0.0, cg, 0.0], [sb + 0.0, 0.0, 1.0]]
        rot = rx @ ry @ rz
    else:
        # columns ex, Rx^T ey = [0, ca, -sa], (Ry Rx)^T ez = [-sb, cb sa, cb ca]
        jac = [[1.0, 0.0, -sb + 0.0], [0.0, ca, cb * sa + 0.0], [0.0, -sa + 0.0, cb * ca]]
        rot = rz @ ry @ rx
    return rot, s * np.array(jac)


def pose_params_jacobian(params: Any, pose_type: Any) -> np.ndarray:
    """Analytic Jacobian of gtsam's right-perturbation tangent with respect to the six pose parameters.

    For a small change ``dp`` of the parameters,
    ``pose_params_to_matrix(params + dp) ~= pose_params_to_matrix(params) @ Exp(xi)`` with ``xi = J @ dp``.

    Parameters
    ----------
    params : (6,) array-like
        ``[Tx, Ty, Tz, R1, R2, R3]`` as in :func:`pose_params_to_matrix` (angles in degrees for Euler types).
    pose_type : PoseType or int

    Returns
    -------
    (6, 6) float ndarray
        Rows: ``xi = [omega(3), v(3)]`` in gtsam's Pose3 tangent order (rotation first, radians; v in the body
        frame, length unit of T). Columns: the six parameters, in their own units (so the rotation columns of
        an Euler type are per DEGREE).
    """
    pt = _pose_type(pose_type)
    p = _float_vector(params, 6, "params")
    if pt.order_of_rotation == "rodriguez":
        R = _rotation_from_values(p[3:], pt)
        Jr = _rotation_jacobian(p[3:], pt)
    else:
        R, Jr = _euler_rotation_and_jacobian(p[3:], pt)
    J = np.zeros((6, 6))
    J[:3, 3:] = Jr
    if pt.order_of_transform == "Rp+T":
        # t = T, so v = R^T dT.
        J[3:, :3] = R.T
    else:
        # t = -R T: v = R^T dt = -dT + [T]x omega.
        J[3:, :3] = -np.eye(3)
        J[3:, 3:] = _skew(p[:3]) @ Jr
    return J


# Below this |cos| of the middle Euler angle (0.06 deg from gimbal lock) the parameter map is left to the inverse.
_GIMBAL_COS = 1e-3


def tangent_params_jacobian(params: Any, pose_type: Any) -> np.ndarray | None:
    """``inv(pose_params_jacobian(params, pose_type))`` written out: (6, 6) the parameters' change per unit of
    gtsam's right-perturbation tangent ``xi = [omega (rad), v]`` (rows ``Tx, Ty, Tz, R1, R2, R3``, the rotation
    values in degrees), for the Euler types whose rotation is ``Rx Ry Rz`` ('gba') and whose translation is
    ``T`` ('Rp+T'): ``[[0, R], [E^-1 / (s deg), 0]]``, ``E`` the Euler rates' body-rate matrix (its inverse in
    closed form, ``1 / cos(b)``), ``s`` the view's sign. None for the other types, and within
    :data:`_GIMBAL_COS` of gimbal lock (where the inverse's rounding decides): there the caller inverts.
    """
    pt = _pose_type(pose_type)
    if pt.order_of_rotation != "gba" or pt.order_of_transform != "Rp+T":
        return None
    p = _float_vector(params, 6, "params")
    sign = _rotation_sign(pt)
    a, b, g = (sign * float(p[3])) * _DEG, (sign * float(p[4])) * _DEG, (sign * float(p[5])) * _DEG
    ca, sa, cb, sb, cg, sg = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    if abs(cb) < _GIMBAL_COS:
        return None
    k = 1.0 / (sign * _DEG * cb)  # E^-1 = adj(E) / cos(b), over the Jacobian's s deg
    # R = Rx(a) Ry(b) Rz(g), row by row; E^-1's rows [cg, -sg, 0], [cb sg, cb cg, 0], [-sb cg, sb sg, cb] / cb.
    return np.array([
        [0.0, 0.0, 0.0, cb * cg, -(cb * sg), sb],
        [0.0, 0.0, 0.0, ca * sg + sa * sb * cg, ca * cg - sa * sb * sg, -(sa * cb)],
        [0.0, 0.0, 0.0, sa * sg - ca * sb * cg, sa * cg + ca * sb * sg, ca * cb],
        [k * cg, -(k * sg), 0.0, 0.0, 0.0, 0.0],
        [k * (cb * sg), k * (cb * cg), 0.0, 0.0, 0.0, 0.0],
        [-(k * (sb * cg)), k * (sb * sg), k * cb, 0.0, 0.0, 0.0],
    ])  # fmt: skip


# ----------------------------------------------------------------------------------------------------------
# HALCON pose tuples
# ----------------------------------------------------------------------------------------------------------


def halcon_pose_to_matrix(pose: Any) -> np.ndarray:
    """(4, 4) transform of a 7-value HALCON pose (any of the 12 types); lengths stay in the pose's unit."""
    p = check_halcon_pose(pose, "pose")
    return pose_params_to_matrix(p[:6], int(p[6]))


def matrix_to_halcon_pose(H: Any, type_code: Any = 0) -> list:
    """7-value HALCON pose ``[Tx, Ty, Tz, R1, R2, R3, code]`` of a rigid (4, 4) transform.

    Parameters
    ----------
    H : (4, 4) array-like or gtsam.Pose3
        Rigid transform; lengths in any unit (kept).
    type_code : int or PoseType
        Output representation (default 0: 'Rp+T', 'gba', 'point').

    Returns
    -------
    list
        6 Python floats then the int code; angle rules as in :func:`matrix_to_pose_params`.
    """
    pt = _pose_type(type_code, "type_code")
    params = matrix_to_pose_params(H, pt)
    return [float(v) for v in params] + [pt.code]


def halcon_pose_to_pose3(pose: Any) -> gtsam.Pose3:
    """gtsam.Pose3 of a 7-value HALCON pose (the translation keeps the pose's length unit)."""
    return to_pose3(halcon_pose_to_matrix(pose))


def pose3_to_halcon_pose(p: gtsam.Pose3, type_code: Any = 0) -> list:
    """7-value HALCON pose of a gtsam.Pose3 (see :func:`matrix_to_halcon_pose`)."""
    if not _is_gtsam(p, "Pose3"):
        raise InputError("p", f"must be a gtsam.Pose3, got {type(p).__name__}")
    return matrix_to_halcon_pose(p.matrix(), type_code)
