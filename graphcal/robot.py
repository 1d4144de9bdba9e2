"""Turning what robot controllers report into ``base_H_tool``.

Every function returns ``base_H_tool``: a (4, 4) float64 rigid transform in METRES that maps tool (flange/TCP)
coordinates into the robot base frame (``p_base = base_H_tool @ p_tool``), i.e. the pose of the tool in base
coordinates, the way controllers report it. Each function says which vendors use its convention; see
docs/conventions.md, "Robot controllers", for the full table.

Lengths need an explicit ``unit`` ('m' or 'mm', no default): controllers disagree (ABB, KUKA, FANUC report mm;
Universal Robots and ROS report m), and a silent mix-up gives a calibration that is off by 1000x.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from graphcal import pose as _pose
from graphcal.errors import InputError

__all__ = [
    "UNITS",
    "QUATERNION_ORDERS",
    "from_position_quaternion",
    "from_rotation_vector",
    "from_euler_zyx_abc",
    "from_fixed_xyz_wpr",
    "from_euler_zyz",
    "from_halcon_pose",
    "from_euler",
    "euler_angles",
    "rotation_vector",
    "EULER_AXES",
]

UNITS = {"m": 1.0, "mm": 1e-3}
QUATERNION_ORDERS = ("wxyz", "xyzw")
# A controller's quaternion printed with 4+ decimals has |q| within ~1e-4 of 1; farther means a wrong field.
QUATERNION_NORM_TOL = 1e-3


def _scale(unit: Any) -> float:
    if not isinstance(unit, str) or unit not in UNITS:
        raise InputError("unit", f"must be 'm' or 'mm', got {unit!r}")
    return UNITS[unit]


def _vector(x: Any, n: int, name: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise InputError(name, f"must be {n} numbers, got a string {x!r}")
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, f"must be {n} numbers, got {x!r}") from None
    if a.shape != (n,):
        raise InputError(name, f"must be {n} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(name, f"must be finite, got {a.tolist()}")
    return a


def _scalar(x: Any, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (numbers.Real, np.floating, np.integer)):
        raise InputError(name, f"must be a number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {v}")
    return v


def _angles(values: tuple, names: tuple, degrees: Any) -> list[float]:
    if not isinstance(degrees, (bool, np.bool_)):
        raise InputError("degrees", f"must be True or False, got {degrees!r}")
    f = math.pi / 180.0 if degrees else 1.0
    out = [_scalar(v, n) * f for v, n in zip(values, names)]
    for v, n in zip(out, names):
        # Controllers report Euler angles within a turn, an unwrapped one a little beyond; beyond two turns in
        # radians, they are degrees.
        if not degrees and abs(v) > 4.0 * math.pi + 1e-9:
            raise InputError(
                n, f"is {v:.6g} with degrees=False: an Euler angle in radians lies within +-4 pi (two turns); were "
                f"degrees given? {v:.6g} deg would be {math.radians(v):.4g} rad: pass degrees=True",
            )  # fmt: skip
    return out


def _assemble(R: np.ndarray, t_metres: np.ndarray) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = t_metres
    return H


def from_position_quaternion(position: Any, quaternion: Any, *, order: str, unit: str) -> np.ndarray:
    """``base_H_tool`` from a position and a unit quaternion.

    Parameters
    ----------
    position : (3,) array-like
        Tool origin in base coordinates, in ``unit``.
    quaternion : (4,) array-like
        Rotation of the tool frame in the base frame (Hamilton convention, right-handed, active:
        ``p_base = R(q) p_tool + position``); normalised here.
    order : {'wxyz', 'xyzw'}
        Component order, REQUIRED. 'wxyz' (scalar first): ABB RAPID ``orient`` [q1, q2, q3, q4], Eigen's
        ``Quaterniond(w, x, y, z)`` constructor, gtsam ``Rot3.Quaternion(w, x, y, z)``. 'xyzw' (scalar last):
        ROS ``geometry_msgs/Quaternion``, scipy ``Rotation.from_quat``, Eigen's ``coeffs()``.
    unit : {'m', 'mm'}
        Unit of ``position``, REQUIRED (ABB reports mm, ROS m).

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres. ``q`` and ``-q`` give the same result.

    Raises
    ------
    InputError
        Unknown ``order`` or ``unit``, non-finite values, or ``|q|`` farther than 1e-3 from 1 (usually a wrong
        field or a wrong order of values, not rounding).
    """
    if not isinstance(order, str) or order not in QUATERNION_ORDERS:
        raise InputError("order", f"must be 'wxyz' (scalar first) or 'xyzw' (scalar last), got {order!r}")
    s = _scale(unit)
    p = _vector(position, 3, "position")
    q = _vector(quaternion, 4, "quaternion")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise InputError("quaternion", f"must be a unit quaternion, got norm {norm:.6g}")
    wxyz = q if order == "wxyz" else np.array([q[3], q[0], q[1], q[2]])
    return _assemble(_pose.quaternion_wxyz_to_rotation(wxyz, "quaternion"), p * s)


def from_rotation_vector(position: Any, rotvec: Any, *, unit: str) -> np.ndarray:
    """``base_H_tool`` from a position and an axis-angle rotation vector (Universal Robots style).

    Parameters
    ----------
    position : (3,) array-like
        Tool origin in base coordinates, in ``unit``.
    rotvec : (3,) array-like
        Rotation vector ``theta * n`` in RADIANS (the direction is the axis, the length the angle,
        right-handed): Universal Robots' TCP pose ``[x, y, z, rx, ry, rz]`` (``get_actual_tcp_pose``), OpenCV's
        ``cv2.Rodrigues`` vector. Not HALCON's 'rodriguez' type, which stores tan(theta/2) n.
    unit : {'m', 'mm'}
        Unit of ``position``, REQUIRED (UR reports m).

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.

    Raises
    ------
    InputError
        ``rotvec`` longer than 2 pi (an angle in degrees), a wrong length, an unknown ``unit``.
    """
    s = _scale(unit)
    p = _vector(position, 3, "position")
    import gtsam  # here, not at the top: `graphcal convert` of other forms does not load the solver

    r = _vector(rotvec, 3, "rotvec")
    angle = float(np.linalg.norm(r))
    if angle > 2 * math.pi + 1e-9:  # a turn is at most 2 pi (controllers report at most pi): degrees given
        raise InputError(
            "rotvec",
            f"has length {angle:.4g}: a rotation vector's length is its angle in radians, at most 2 pi "
            f"(were degrees given? {angle:.4g} deg would be {math.radians(angle):.4g} rad)",
        )
    R = gtsam.Rot3.Expmap(r).matrix()
    return _assemble(R, p * s)


def from_euler_zyx_abc(
    x: Any, y: Any, z: Any, a: Any, b: Any, c: Any, *, unit: str, degrees: bool = True
) -> np.ndarray:
    """``base_H_tool`` from KUKA-style X, Y, Z, A, B, C.

    ``R = Rz(A) @ Ry(B) @ Rx(C)``: rotate about the tool's z by A, then about the new y by B, then about the
    newest x by C (intrinsic Z-Y'-X''), which is the same as C about the fixed x, then B about the fixed y, then
    A about the fixed z. Used by KUKA (KRL ``E6POS``/``FRAME`` A, B, C in degrees, X, Y, Z in mm).

    Parameters
    ----------
    x, y, z : float
        Tool origin in base coordinates, in ``unit``.
    a, b, c : float
        Angles about z, y, x; degrees unless ``degrees=False`` (then radians).
    unit : {'m', 'mm'}
        REQUIRED (KUKA reports mm).
    degrees : bool

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.
    """
    s = _scale(unit)
    A, B, C = _angles((a, b, c), ("a", "b", "c"), degrees)
    t = np.array([_scalar(x, "x"), _scalar(y, "y"), _scalar(z, "z")]) * s
    return _assemble(_pose.rotation_z(A) @ _pose.rotation_y(B) @ _pose.rotation_x(C), t)


def from_fixed_xyz_wpr(
    x: Any, y: Any, z: Any, w: Any, p: Any, r: Any, *, unit: str, degrees: bool = True
) -> np.ndarray:
    """``base_H_tool`` from FANUC-style X, Y, Z, W, P, R.

    W (yaw) about the FIXED x axis first, then P (pitch) about the fixed y, then R (roll) about the fixed z:
    ``R = Rz(R) @ Ry(P) @ Rx(W)``. Used by FANUC (W, P, R in degrees, X, Y, Z in mm) and by Yaskawa Motoman
    (Rx, Ry, Rz in the same fixed-axis order). The matrix equals KUKA's with A = R, B = P, C = W; only the
    argument order differs, which is exactly where mix-ups happen.

    Parameters
    ----------
    x, y, z : float
        Tool origin in base coordinates, in ``unit``.
    w, p, r : float
        Angles about the fixed x, y, z; degrees unless ``degrees=False``.
    unit : {'m', 'mm'}
        REQUIRED (FANUC reports mm).
    degrees : bool

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.
    """
    s = _scale(unit)
    W, P, Rr = _angles((w, p, r), ("w", "p", "r"), degrees)
    t = np.array([_scalar(x, "x"), _scalar(y, "y"), _scalar(z, "z")]) * s
    return _assemble(_pose.rotation_z(Rr) @ _pose.rotation_y(P) @ _pose.rotation_x(W), t)


def from_euler_zyz(
    x: Any, y: Any, z: Any, phi1: Any, phi2: Any, phi3: Any, *, unit: str, degrees: bool = True
) -> np.ndarray:
    """``base_H_tool`` from ZYZ Euler angles: ``R = Rz(phi1) @ Ry(phi2) @ Rz(phi3)``.

    The ZYZ representation of HALCON's hand_eye_calibration text (its hom_mat3d_rotate recipe); Kawasaki's
    O, A, T are this convention (O = phi1, A = phi2, T = phi3).

    Parameters
    ----------
    x, y, z : float
        Tool origin in base coordinates, in ``unit``.
    phi1, phi2, phi3 : float
        Degrees unless ``degrees=False``.
    unit : {'m', 'mm'}
        REQUIRED.
    degrees : bool

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.
    """
    s = _scale(unit)
    p1, p2, p3 = _angles((phi1, phi2, phi3), ("phi1", "phi2", "phi3"), degrees)
    t = np.array([_scalar(x, "x"), _scalar(y, "y"), _scalar(z, "z")]) * s
    return _assemble(_pose.rotation_z(p1) @ _pose.rotation_y(p2) @ _pose.rotation_z(p3), t)


def from_halcon_pose(pose: Any, *, unit: str) -> np.ndarray:
    """``base_H_tool`` from a 7-value HALCON pose of the tool in base coordinates (any of the 12 types).

    Parameters
    ----------
    pose : 7 values
        ``[Tx, Ty, Tz, R1, R2, R3, Type]`` (angles in degrees); HALCON's robot examples store it with
        ``write_pose``; codes 0 and 2 match most controllers' Euler conventions.
    unit : {'m', 'mm'}
        Unit of the pose's translation, REQUIRED (HALCON writes mm values when the caller used mm).

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.
    """
    s = _scale(unit)
    H = _pose.halcon_pose_to_matrix(pose)
    H[:3, 3] *= s
    return H


#: The rotation axes a generic Euler convention may name.
EULER_AXES = "xyz"


def _check_axes(axes: Any) -> str:
    if not isinstance(axes, str) or len(axes) != 3 or any(a not in EULER_AXES for a in axes.lower()):
        raise InputError("axes", f"must be three of x, y, z (e.g. 'zyx' or 'zyz'), got {axes!r}")
    axes = axes.lower()
    if axes[0] == axes[1] or axes[1] == axes[2]:
        raise InputError("axes", f"must not name the same axis twice in a row, got {axes!r}")
    return axes


def _axis_rotation(axis: str, angle: float) -> np.ndarray:
    return {"x": _pose.rotation_x, "y": _pose.rotation_y, "z": _pose.rotation_z}[axis](angle)


def from_euler(
    x: Any, y: Any, z: Any, a1: Any, a2: Any, a3: Any, *, axes: str, intrinsic: bool, degrees: bool, unit: str
) -> np.ndarray:
    """``base_H_tool`` from a position and three Euler angles of any convention.

    ``a1`` turns about ``axes[0]``, ``a2`` about ``axes[1]``, ``a3`` about ``axes[2]``, in that order.
    Intrinsic (each turn about the axis as the previous turns left it, z-y'-x''):
    ``R = R_axes[0](a1) @ R_axes[1](a2) @ R_axes[2](a3)``. Extrinsic (each turn about the fixed base axis):
    ``R = R_axes[2](a3) @ R_axes[1](a2) @ R_axes[0](a1)``. So KUKA's A, B, C is ``axes='zyx', intrinsic=True``
    and FANUC's W, P, R is ``axes='xyz', intrinsic=False`` (the same matrix family).

    Parameters
    ----------
    x, y, z : float
        Tool origin in base coordinates, in ``unit``.
    a1, a2, a3 : float
        The angles, degrees if ``degrees`` else radians.
    axes : str
        Three of 'x', 'y', 'z' (no axis twice in a row): 'zyx', 'xyz', 'zyz', ...
    intrinsic : bool
    degrees : bool
    unit : {'m', 'mm'}

    Returns
    -------
    (4, 4) float ndarray
        ``base_H_tool`` in metres.
    """
    axes = _check_axes(axes)
    if not isinstance(intrinsic, (bool, np.bool_)):
        raise InputError("intrinsic", f"must be True or False, got {intrinsic!r}")
    s = _scale(unit)
    angles = _angles((a1, a2, a3), ("a1", "a2", "a3"), degrees)
    t = np.array([_scalar(x, "x"), _scalar(y, "y"), _scalar(z, "z")]) * s
    turns = [_axis_rotation(ax, a) for ax, a in zip(axes, angles)]
    R = turns[0] @ turns[1] @ turns[2] if intrinsic else turns[2] @ turns[1] @ turns[0]
    return _assemble(R, t)


def euler_angles(R: Any, *, axes: str, intrinsic: bool, degrees: bool) -> np.ndarray:
    """The three angles of :func:`from_euler`'s convention for a rotation matrix (its inverse).

    Parameters
    ----------
    R : (3, 3) float array-like
        A rotation matrix.
    axes, intrinsic, degrees
        As :func:`from_euler`.

    Returns
    -------
    (3,) float ndarray
        ``a1, a2, a3`` (degrees if ``degrees``); at a gimbal lock one of the equivalent triples.
    """
    axes = _check_axes(axes)
    R = np.asarray(R, dtype=float)
    # Extrinsic turns a1, a2, a3 about axes[0], axes[1], axes[2] are the intrinsic turns a3, a2, a1 about the axes
    # reversed (the same product of matrices), so one intrinsic solver serves both.
    angles = _intrinsic_angles(R, axes) if intrinsic else _intrinsic_angles(R, axes[::-1])[::-1]
    return np.degrees(angles) if degrees else angles


# Written out in numpy (not scipy's Rotation.as_euler, which gives the same angles): `graphcal convert` of a
# controller table stays free of scipy's import (issue 17).
def _intrinsic_angles(R: np.ndarray, axes: str) -> np.ndarray:
    """Angles (a, b, c) with ``R = R_i(a) R_j(b) R_k(c)`` for axes i, j, k: a, c in (-pi, pi]; b in
    [-pi/2, pi/2] when i != k (Tait-Bryan), in [0, pi] when i == k (proper Euler); at a gimbal lock c = 0."""
    i, j, k = ("xyz".index(a) for a in axes)
    third = 3 - i - j  # the axis neither i nor j
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 when (i, j, third) is cyclic: e_i x e_j = s e_third
    if i != k:  # R[i, k] = s sin b, R[i, i] = cos b cos c, R[i, j] = -s cos b sin c
        cos_b = math.hypot(R[i, i], R[i, j])
        b = math.atan2(s * R[i, k], cos_b)
        locked = cos_b < 1e-12
        if not locked:
            a = math.atan2(-s * R[j, k], R[k, k])
            c = math.atan2(-s * R[i, j], R[i, i])
    else:  # R[i, i] = cos b, R[i, j] = sin b sin c, R[i, third] = -s sin b cos c, R[j, i] = sin a sin b, ...
        sin_b = math.hypot(R[i, j], R[i, third])
        b = math.atan2(sin_b, R[i, i])
        locked = sin_b < 1e-12
        if not locked:
            a = math.atan2(R[j, i], -s * R[third, i])
            c = math.atan2(R[i, j], s * R[i, third])
    if locked:  # only a combination of a and c is determined: c = 0, then R e_j = R_i(a) e_j
        a = math.atan2(s * R[third, j], R[j, j])
        c = 0.0
    return np.array([a, b, c])


def rotation_vector(R: Any) -> np.ndarray:
    """The rotation vector ``theta * n`` (radians, theta in [0, pi]) of a rotation matrix: the inverse of
    :func:`from_rotation_vector`'s rotation (Universal Robots' rx, ry, rz; ViSP's theta-u)."""
    import gtsam  # here, not at the top, as in from_rotation_vector

    return np.asarray(gtsam.Rot3.Logmap(gtsam.Rot3(np.asarray(R, dtype=float))), dtype=float)
