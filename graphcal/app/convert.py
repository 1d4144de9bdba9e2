"""The job behind ``graphcal convert``: one pose in every form, optionally written as a HALCON pose file; or a
whole table of controller poses converted to another format in one go (:func:`convert_table`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import InputError

__all__ = [
    "POSE_FORMS",
    "FORM_UNITS",
    "TABLE_OUTPUTS",
    "PoseInput",
    "read_pose",
    "PoseConversion",
    "convert_pose",
    "CONTROLLER_ROWS",
    "denoise",
    "TableConversion",
    "convert_table",
    "run_table",
]

#: The forms a pose can be given in, and what their values are.
POSE_FORMS = {
    "file": "a HALCON pose file (write_pose layout)",
    "halcon": "a HALCON pose tuple TX TY TZ R1 R2 R3 TYPE (angles in degrees)",
    "matrix": "12 (HALCON HomMat3D, row-major 3 x 4) or 16 numbers",
    "quaternion": "a unit quaternion, with a translation",
    "rotvec": "an axis-angle vector in radians, with a translation",
    "kuka": "KUKA X Y Z A B C (degrees)",
    "fanuc": "FANUC X Y Z W P R (degrees)",
    "yaskawa": "Yaskawa X Y Z Rx Ry Rz (degrees)",
    "ur": "Universal Robots x y z rx ry rz (rotation vector, radians)",
    "abb": "ABB x y z q1 q2 q3 q4 (quaternion, w first)",
}
#: The length unit each form reads when ``unit`` is not given: the controller's own (as the manifest's formats).
FORM_UNITS = {"kuka": "mm", "fanuc": "mm", "yaskawa": "mm", "abb": "mm", "ur": "m"}
#: What :func:`convert_table` writes besides the controller formats.
TABLE_OUTPUTS = ("halcon", "json_4x4", "ros_pose_yaml")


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
    unit: str = "m"


def read_pose(
    form: str,
    values: Any,
    *,
    unit: str | None = None,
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
    unit : {'m', 'mm'}, optional
        The length unit of the input; default the controller's for the controller forms (:data:`FORM_UNITS`: mm
        for kuka, fanuc, yaskawa, abb; m for ur), else m.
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
    if unit is None:
        unit = FORM_UNITS.get(form, "m")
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
    else:
        from graphcal.datasets.readers.controllers import CONTROLLER_FORMATS, controller_matrix

        h = controller_matrix(form, list(values), unit=unit)
        c = CONTROLLER_FORMATS[form]
        described = f"{POSE_FORMS[form].split(' (')[0]} ({c.rotation}, translation in {unit})"
    return PoseInput(h, described, in_type, unit)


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
    controllers : dict
        Each controller's row (``'ur'``, ``'kuka'``, ``'fanuc'``, ``'yaskawa'``, ``'abb'``: :data:`CONTROLLER_ROWS`)
        in the controller's own units and column order (:func:`graphcal.datasets.readers.controller_values`):
        mm and degrees for KUKA, FANUC, Yaskawa; mm and a quaternion for ABB; m and a rotation vector for UR,
        whatever ``unit`` is.
    """

    unit: str
    matrix: np.ndarray
    quaternion_wxyz: np.ndarray
    rotation_vector: np.ndarray
    rotation_angle: float
    pose_type: int
    halcon_pose: list
    written: Path | None = None
    controllers: dict = field(default_factory=dict)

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
    from graphcal.datasets.readers.controllers import CONTROLLER_FORMATS, controller_values

    # UR's row is the rotation vector above (controller_values' would import gtsam: convert stays light).
    rows = {
        f: [float(v) for v in h[:3, 3]] + [float(v) for v in axis * angle]
        if f == "ur"
        else controller_values(f, h, unit=str(CONTROLLER_FORMATS[f].unit))
        for f in CONTROLLER_ROWS
    }
    return PoseConversion(unit, h_out, q, axis * angle, angle, pose_type, halcon_pose, written, rows)


#: The controllers whose row :func:`convert_pose` gives, with how ``graphcal convert`` labels it.
CONTROLLER_ROWS = {
    "kuka": "KUKA X Y Z A B C [mm, deg]",
    "fanuc": "FANUC X Y Z W P R [mm, deg]",
    "yaskawa": "Yaskawa X Y Z Rx Ry Rz [mm, deg]",
    "ur": "UR x y z rx ry rz [m, rad]",
    "abb": "ABB x y z q1 q2 q3 q4 [mm, w first]",
}

#: A printed value smaller than this fraction of its scale is rounding noise (cos 90 deg = 6.1e-17) and printed
#: as 0 (:func:`denoise`); the numbers computed, written and in --json keep every digit.
NOISE = 1e-12


def denoise(values: Any, scale: float) -> list[float]:
    """``values`` with those below :data:`NOISE` x ``scale`` (the pose's scale: its translation's length, at least
    1 m in the values' unit, for lengths; 1 for matrix entries, quaternions and radians; 180 for degrees) as 0."""
    return [0.0 if abs(float(v)) < NOISE * scale else float(v) for v in values]


@dataclass(frozen=True)
class TableConversion:
    """A table of poses as :func:`convert_table` converted it.

    Attributes
    ----------
    poses : (N, 4, 4) float ndarray
        The poses converted (inverted if asked), translations in metres.
    rows : list of list of float
        Each pose in the output format's values (controller formats; for the others the 4x4 matrix, row-major,
        translation in ``unit``).
    unit : {'m', 'mm'}
        The length unit of ``rows``.
    written : list of pathlib.Path
        The files written (one table, or one HALCON pose file per pose).
    """

    poses: np.ndarray
    rows: list
    unit: str
    written: list


def convert_table(
    path: Any,
    source: str,
    *,
    to: str,
    unit: str | None = None,
    out_unit: str | None = None,
    invert: bool = False,
    write: Any = None,
    force: bool = False,
) -> TableConversion:
    """Convert a whole table of controller poses in one call (one process, not one per pose).

    Parameters
    ----------
    path : str or os.PathLike
        A table (or one pose) of controller format ``source``: one row per pose, optional header line (see
        :func:`graphcal.datasets.readers.read_controller_poses`).
    source : {'ur', 'kuka', 'fanuc', 'yaskawa', 'abb'}
    to : str
        A controller format, or 'halcon' (one HALCON pose file per pose, type 0), 'json_4x4' (a list of 4x4),
        'ros_pose_yaml' (a YAML list of geometry_msgs/Pose).
    unit, out_unit : {'m', 'mm'}, optional
        Input length unit (default the source controller's) and output unit (default the target controller's;
        metres for 'halcon', 'json_4x4' and 'ros_pose_yaml'). A table whose spread says its unit is the other one
        (all positions within 1 mm read as mm, beyond 50 m read as m) is refused, as a manifest's is.
    invert : bool
        Convert the inverses (base_H_tool <-> tool_H_base).
    write : str or os.PathLike, optional
        The output file; for 'halcon' a pattern with ``{i}`` (1-based row number), e.g. ``poses/base_H_tool-{i}.dat``.
    force : bool
        Replace existing files (without it an existing file is an InputError, and nothing is written).
    """
    import json

    from graphcal import robot
    from graphcal.datasets.pose_formats import unit_mismatch
    from graphcal.datasets.readers.controllers import CONTROLLER_FORMATS, controller_values, read_controller_poses
    from graphcal.io.atomic import write_atomic
    from graphcal.io.results import OutputExistsError
    from graphcal.pose import invert as invert_pose

    if source not in FORM_UNITS:
        raise InputError("--from", f"must be one of {', '.join(FORM_UNITS)}, got {source!r}")
    outputs = [f for f in CONTROLLER_FORMATS if f != "euler"] + list(TABLE_OUTPUTS)
    if to not in outputs:
        raise InputError("--to", f"must be one of {', '.join(outputs)}, got {to!r}")
    given = unit is not None
    unit = unit or FORM_UNITS[source]
    poses = read_controller_poses(path, source, unit=unit)
    problem = unit_mismatch(poses, unit)
    if problem is not None:  # the check a manifest makes (a 1000x mix-up), before anything is written
        how = "as given" if given else f"the {source} default"
        raise InputError("--unit", f"is {unit} ({how}) for {path}, but then {problem}; pass --unit "
                         f"{'m' if unit == 'mm' else 'mm'}")  # fmt: skip
    if invert:
        poses = np.array([invert_pose(h) for h in poses])
    # A controller's table in its own unit; the other outputs (HALCON pose files, 4x4 matrices, ROS) in metres.
    out_unit = out_unit or (CONTROLLER_FORMATS[to].unit if to in CONTROLLER_FORMATS else "m")
    if to == "ros_pose_yaml":
        out_unit = out_unit if out_unit == "m" else _metres_only()
    if out_unit not in robot.UNITS:
        raise InputError("--out-unit", f"must be 'm' or 'mm', got {out_unit!r}")
    scale = 1.0 / robot.UNITS[out_unit]
    if to in CONTROLLER_FORMATS:
        rows = [controller_values(to, h, unit=out_unit) for h in poses]
    else:
        rows = []
        for h in poses:
            m = h.copy()
            m[:3, 3] *= scale
            rows.append([float(v) for v in m.ravel()])
    written: list = []
    if write is None:
        return TableConversion(poses, rows, out_unit, written)
    if to != "halcon" and Path(write).exists() and not force:
        raise OutputExistsError(write, "exists; pass --force to replace it")
    if to == "halcon":
        from graphcal.io.pose_files import write_halcon_pose_file
        from graphcal.pose import matrix_to_halcon_pose

        pattern = str(write)
        if "{i}" not in pattern:
            raise InputError("--write", f"with --to halcon needs {{i}} for the row number, got {pattern!r}")
        targets = [pattern.replace("{i}", str(k)) for k in range(1, len(poses) + 1)]
        existing = [t for t in targets if Path(t).exists()]
        if existing and not force:
            raise OutputExistsError(existing[0], f"exists ({len(existing)} of the {len(targets)}); pass --force")
        for t, row in zip(targets, rows):
            m = np.array(row).reshape(4, 4)
            written.append(write_halcon_pose_file(matrix_to_halcon_pose(m, 0), t, overwrite=force))
    elif to in CONTROLLER_FORMATS:
        from graphcal.datasets.readers.controllers import write_controller_table

        written.append(write_controller_table(write, poses, to, unit=out_unit, overwrite=force))
    elif to == "json_4x4":
        text = json.dumps([np.array(r).reshape(4, 4).tolist() for r in rows], indent=1)
        written.append(write_atomic(write, text + "\n", overwrite=force, parameter="--write"))
    else:
        from graphcal.datasets.readers.ros import write_ros_pose_yaml

        scaled = np.array([np.array(r).reshape(4, 4) for r in rows])
        written.append(write_ros_pose_yaml(write, scaled, overwrite=force))
    return TableConversion(poses, rows, out_unit, written)


def _metres_only() -> str:
    raise InputError("--out-unit", "ros_pose_yaml is metres by definition (ROS REP 103): leave --out-unit out")


def run_table(args: Any, out: Any) -> int:
    """``graphcal convert --table FILE --from FORMAT --to FORMAT [--write OUT]``: print (and write) every row."""
    for flag, value in (("--from", args.table_from), ("--to", args.table_to)):
        if value is None:
            raise InputError(flag, "is required with --table")
    given = [f for f in POSE_FORMS if getattr(args, f, None) is not None]
    if given:
        raise InputError("--table", f"converts a table; give no single pose as well (got {', '.join(given)})")
    if args.type is not None:
        raise InputError("--type", "is not used with --table (HALCON pose files of a table are type 0)")
    conv = convert_table(
        args.table,
        args.table_from,
        to=args.table_to,
        unit=args.unit,
        out_unit=args.out_unit,
        invert=args.invert,
        write=args.write or None,
        force=args.force,
    )
    out.result(f"{len(conv.poses)} poses of {args.table} ({args.table_from}) as {args.table_to} [{conv.unit}]:")
    for row in conv.rows:
        out.result("  " + " ".join(f"{v:.12g}" for v in row))
    shown = conv.written if len(conv.written) <= 3 else [conv.written[0], conv.written[-1]]
    for path in shown:
        out.result(f"written: {path}")
    if len(conv.written) > 3:
        out.result(f"({len(conv.written)} files written)")
    out.emit_json(
        {
            "command": "convert",
            "exit_code": 0,
            "input": f"{args.table} ({args.table_from})",
            "to": args.table_to,
            "unit": conv.unit,
            "rows": conv.rows,
            "written": [str(p) for p in conv.written],
        }
    )
    return 0
