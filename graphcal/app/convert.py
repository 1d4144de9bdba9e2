"""The job behind ``graphcal convert``: one pose in every form, optionally written as a HALCON pose file."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import InputError

__all__ = ["POSE_FORMS", "PoseInput", "read_pose", "PoseConversion", "convert_pose"]

#: The forms a pose can be given in, and what their values are.
POSE_FORMS = {
    "file": "a HALCON pose file (write_pose layout)",
    "halcon": "a HALCON pose tuple TX TY TZ R1 R2 R3 TYPE (angles in degrees)",
    "matrix": "12 (HALCON HomMat3D, row-major 3 x 4) or 16 numbers",
    "quaternion": "a unit quaternion, with a translation",
    "rotvec": "an axis-angle vector in radians, with a translation",
    "kuka": "KUKA X Y Z A B C (degrees)",
    "fanuc": "FANUC X Y Z W P R (degrees)",
}


@dataclass(frozen=True)
class PoseInput:
    """A pose as :func:`read_pose` read it.

    Attributes
    ----------
    matrix : (4, 4) float ndarray
        The transform, translation in metres.
    description : str
        What was read, in words (the form, its conventions and its unit).
    pose_type : int or None
        The HALCON pose type of a HALCON pose (file or tuple); None for the other forms.
    """

    matrix: np.ndarray
    description: str
    pose_type: int | None = None


def read_pose(
    form: str,
    values: Any,
    *,
    unit: str = "m",
    translation: Any = None,
    quaternion_order: str = "wxyz",
    name: str | None = None,
) -> PoseInput:
    """One pose given in one of the :data:`POSE_FORMS`.

    Parameters
    ----------
    form : str
        A key of :data:`POSE_FORMS`.
    values : path or sequence of float
        The pose file's path (``'file'``) or the form's numbers; lengths in ``unit``.
    unit : {'m', 'mm'}
        The length unit of the input.
    translation : (3,) float, optional
        X Y Z in ``unit``, with ``'quaternion'`` and ``'rotvec'``.
    quaternion_order : {'wxyz', 'xyzw'}
    name : str, optional
        How error messages name the values (default ``form``).
    """
    from graphcal import robot
    from graphcal.io.pose_files import read_halcon_pose_file
    from graphcal.pose import as_transform, halcon_pose_to_matrix

    name = name or form
    if form not in POSE_FORMS:
        raise InputError("form", f"must be one of {', '.join(POSE_FORMS)}, got {form!r}")
    if unit not in robot.UNITS:
        raise InputError("unit", f"must be one of {sorted(robot.UNITS)}, got {unit!r}")
    scale = robot.UNITS[unit]  # metres per input unit
    in_type = None
    if form == "file":
        pose = read_halcon_pose_file(values)
        in_type = int(pose[6])
        h = halcon_pose_to_matrix(pose)
        h[:3, 3] *= scale
        described = f"HALCON pose file {values} (type {in_type}, translation in {unit})"
    elif form == "halcon":
        pose = list(values)
        if len(pose) != 7 or not float(pose[6]).is_integer():
            raise InputError(name, f"needs 7 numbers TX TY TZ R1 R2 R3 TYPE (angles in degrees), got {len(pose)}")
        pose[6] = int(pose[6])
        in_type = pose[6]
        h = halcon_pose_to_matrix(pose)
        h[:3, 3] *= scale
        described = f"HALCON pose (type {in_type}, translation in {unit})"
    elif form == "matrix":
        m = np.array(values, dtype=float)
        if m.size == 12:
            m = np.vstack([m.reshape(3, 4), [0, 0, 0, 1]])
        elif m.size == 16:
            m = m.reshape(4, 4)
        else:
            raise InputError(name, f"needs 12 (HALCON HomMat3D, row-major 3 x 4) or 16 numbers, got {m.size}")
        h = as_transform(m, name)
        h[:3, 3] *= scale
        described = f"matrix (translation in {unit})"
    elif form == "quaternion":
        h = robot.from_position_quaternion(translation, values, order=quaternion_order, unit=unit)
        described = f"position + quaternion ({quaternion_order}, translation in {unit})"
    elif form == "rotvec":
        h = robot.from_rotation_vector(translation, values, unit=unit)
        described = f"position + rotation vector (rad, translation in {unit})"
    elif form == "kuka":
        h = robot.from_euler_zyx_abc(*values, unit=unit)
        described = f"KUKA X Y Z A B C (deg, translation in {unit})"
    else:
        h = robot.from_fixed_xyz_wpr(*values, unit=unit)
        described = f"FANUC X Y Z W P R (deg, translation in {unit})"
    return PoseInput(h, described, in_type)


@dataclass(frozen=True)
class PoseConversion:
    """A pose in every form :func:`convert_pose` gives.

    Attributes
    ----------
    unit : {'m', 'mm'}
        The length unit of the translations below.
    matrix : (4, 4) float ndarray
        The transform, translation in ``unit``.
    quaternion_wxyz : (4,) float ndarray
        The rotation, scalar first (w >= 0).
    rotation_vector : (3,) float ndarray
        Axis times angle, radians.
    rotation_angle : float
        Radians, in [0, pi].
    pose_type : int
        The HALCON pose type of ``halcon_pose``.
    halcon_pose : list
        ``[Tx, Ty, Tz, R1, R2, R3, type]``, translation in ``unit``, angles in degrees.
    written : pathlib.Path or None
        The HALCON pose file written.
    """

    unit: str
    matrix: np.ndarray
    quaternion_wxyz: np.ndarray
    rotation_vector: np.ndarray
    rotation_angle: float
    pose_type: int
    halcon_pose: list
    written: Path | None = None

    @property
    def translation(self) -> list[float]:
        """(3,) translation in ``unit``."""
        return [float(v) for v in self.matrix[:3, 3]]

    @property
    def quaternion_xyzw(self) -> list[float]:
        """The rotation, scalar last (ROS, scipy)."""
        q = self.quaternion_wxyz
        return [float(q[1]), float(q[2]), float(q[3]), float(q[0])]

    @property
    def hom_mat3d(self) -> list[float]:
        """HALCON's HomMat3D: the upper 3 x 4 of ``matrix``, row-major (12 values)."""
        return [float(v) for v in self.matrix[:3, :].ravel()]


def convert_pose(
    h: np.ndarray,
    *,
    unit: str = "m",
    pose_type: int = 0,
    invert: bool = False,
    write: Any = None,
    force: bool = False,
) -> PoseConversion:
    """One pose in every form: matrix, quaternion (both orders), rotation vector, HALCON pose of any type.

    Parameters
    ----------
    h : (4, 4) float
        The pose, translation in metres.
    unit : {'m', 'mm'}
        The length unit of the output.
    pose_type : int
        The HALCON pose type of the output tuple (0-5, 8-13).
    invert : bool
        Convert the inverse pose (HALCON's ``pose_invert``).
    write : str or os.PathLike, optional
        Write the HALCON pose to this file.
    force : bool
        Replace an existing ``write`` file (without it an existing file is an InputError).
    """
    from graphcal import robot
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.pose import PoseType, matrix_to_halcon_pose, rotation_to_quaternion_wxyz
    from graphcal.pose import invert as invert_pose

    if unit not in robot.UNITS:
        raise InputError("unit", f"must be one of {sorted(robot.UNITS)}, got {unit!r}")
    PoseType.from_code(pose_type, name="pose_type")
    h = np.array(h, dtype=float)  # as given: the sources (pose files, quaternions, Euler angles) have checked it
    if h.shape != (4, 4):
        raise InputError("h", f"must be a 4x4 transform, got shape {h.shape}")
    if invert:
        h = invert_pose(h)
    h_out = h.copy()
    h_out[:3, 3] *= 1.0 / robot.UNITS[unit]
    q = rotation_to_quaternion_wxyz(h[:3, :3])
    halcon_pose = matrix_to_halcon_pose(h_out, pose_type)
    angle = 2.0 * math.atan2(float(np.linalg.norm(q[1:])), float(q[0]))
    axis = q[1:] / np.linalg.norm(q[1:]) if np.linalg.norm(q[1:]) > 0 else np.array([0.0, 0.0, 1.0])
    written = None if write is None else write_halcon_pose_file(halcon_pose, write, overwrite=force)
    return PoseConversion(unit, h_out, q, axis * angle, angle, pose_type, halcon_pose, written)
