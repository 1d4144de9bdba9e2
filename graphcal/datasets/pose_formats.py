"""The pose-file formats of a manifest's ``robot_poses`` / ``target_poses``: which reader, which unit.

Every pose is returned as the file holds it (the manifest's ``transform`` says which one, and
:mod:`graphcal.datasets.loading` inverts where needed), as a (4, 4) float array with its translation in metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graphcal.datasets import readers
from graphcal.datasets.keys import ManifestPlace, length_unit
from graphcal.datasets.readers._common import _matrix4
from graphcal.errors import FileFormatError, InputError
from graphcal.robot import UNITS, from_halcon_pose

__all__ = [
    "POSE_FORMATS",
    "METRE_FORMATS",
    "SINGLE_FILE_FORMATS",
    "CONTROLLER_UNITS",
    "MAX_TRANSLATION",
    "default_unit",
    "euler_convention",
    "read_poses",
    "read_one_pose",
]

#: Pose file formats: name -> what the files hold (docs/datasets.md, "Pose formats").
POSE_FORMATS = {
    "visp_pose_vector": "ViSP vpPoseVector YAML: tx ty tz (m), theta-u (rad); one pose per file",
    "rct_yaml": "Robot Cal Tools YAML: x y z (m), qx qy qz qw (scalar last); one pose per file",
    "halcon_pose": "HALCON pose file (write_pose): translation in `unit`, angles in degrees, any pose type; one per "
    "file",
    "json_4x4": "JSON nested 4x4 matrices: one per file, or one file with a list (of samples: `select` picks one)",
    "opencv_yaml": "OpenCV FileStorage !!opencv-matrix 4x4: node `matrix` ('T1_{i}') in one file, or one per file",
    "tabb_4x4": "Tabb's robot_cali.txt: N, then N 4x4 matrices (gripper <- base, transform: tool_H_base)",
    "tabb_cali": "Tabb's cali.txt: per image K, R, t (cam <- target), dist (target poses only)",
    "csv_position_quaternion": "CSV lines [t,] x, y, z, q1..q4 (quaternion_order required); time stamps paired exactly",
    "ur": "Universal Robots x y z rx ry rz (m, rotation vector in rad; p[...] too): one pose per file or a table",
    "kuka": "KUKA X Y Z A B C (mm, deg; Rz(A) Ry(B) Rx(C)): one pose per file or a table",
    "fanuc": "FANUC X Y Z W P R (mm, deg; Rz(R) Ry(P) Rx(W)): one pose per file or a table",
    "yaskawa": "Yaskawa X Y Z Rx Ry Rz (mm, deg; Rz(Rz) Ry(Ry) Rx(Rx)): one pose per file or a table",
    "abb": "ABB x y z q1 q2 q3 q4 (mm, quaternion w first): one pose per file or a table",
    "euler": "x y z a1 a2 a3 with axes, intrinsic, degrees and unit given: one pose per file or a table",
    "ros_pose_yaml": "YAML list of geometry_msgs Pose / TransformStamped (m; frame_id, child_frame_id select)",
    "ros_tf_echo": "saved `ros2 run tf2_ros tf2_echo BASE TOOL` text (m): one block per pose; prints BASE_H_TOOL",
}
#: Formats that define metres themselves (their `unit` defaults to 'm').
METRE_FORMATS = ("visp_pose_vector", "rct_yaml", "ros_pose_yaml", "ros_tf_echo")
#: The controller formats' default length units (the manifest's `unit` overrides; `euler` has none).
CONTROLLER_UNITS = {"ur": "m", "kuka": "mm", "fanuc": "mm", "yaskawa": "mm", "abb": "mm", "euler": None}
#: Formats whose files hold one pose or a table of them (`files` or `file`).
TABLE_FORMATS = (*CONTROLLER_UNITS, "ros_pose_yaml", "ros_tf_echo")
#: Formats that keep every pose in one file (`file`, never `files`).
SINGLE_FILE_FORMATS = ("tabb_4x4", "tabb_cali", "csv_position_quaternion")


#: The largest translation a pose file may hold, metres: 100 km is far beyond any robot or camera, and a number
#: beyond it is a corrupt file or a unit gone wrong, whose squares would overflow further on.
MAX_TRANSLATION = 1e5


def read_poses(
    src: dict, files: list | None, root: Path, where: ManifestPlace, prefix: str, indices: list | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The poses of one manifest entry (``robot_poses`` or ``target_poses``).

    Parameters
    ----------
    src : dict
        The entry: ``format``, ``file`` or (via ``files``) one file per pose, ``unit``, format options.
    files : list of str or None
        The per-pose files in pairing order (expanded from ``files`` or ``pairs``), or None for one ``file``.
    root : pathlib.Path
        Where relative paths start.
    where : ManifestPlace
    prefix : str
        The entry's key with a dot (``'robot_poses.'``), for error messages.
    indices : list, optional
        The manifest's ``indices``. One ``file`` of format ``opencv_yaml`` reads the nodes of exactly these
        indices (``matrix: T1_{i}``); the other one-file formats keep their poses in pairing order and do not
        select, so their pose count must equal the number of indices.

    Returns
    -------
    poses : (M, 4, 4) float ndarray
        As the files hold them, translations in metres.
    times : (M,) float ndarray or None
        Time stamps [s] of a time-series format.

    Raises
    ------
    FileFormatError
        Besides the readers' errors: a translation beyond :data:`MAX_TRANSLATION` (naming the file and pose), a
        pose count that differs from the number of ``indices`` (naming the key).
    """
    f = src["format"]
    unit = length_unit(src, where, prefix, default_unit(f))
    scale = UNITS[unit]
    if files is None and "file" not in src:
        raise where.error(f"{prefix}files", "is required")
    if files is not None:
        if f in SINGLE_FILE_FORMATS:
            raise where.error(f"{prefix}file", f"format {f} keeps all poses in one file: give 'file', not 'files'")
        out = [read_one_pose(f, src, root / name, scale, unit, where, prefix) for name in files]
        if not out:
            raise where.error(f"{prefix}files", "lists no files")
        if f in CONTROLLER_UNITS:
            _plausible_unit(np.array(out), unit, where, prefix, f, "unit" in src)
        return np.array(out), None
    if not isinstance(src["file"], str):
        raise where.error(f"{prefix}file", f"must be a path, got {src['file']!r}")
    path = root / src["file"]
    poses, times = _read_file(f, src, path, unit, where, prefix, indices)
    for k, h in enumerate(poses):
        _bounded(h, path, f"pose {k + 1}: ")
    if f in CONTROLLER_UNITS:
        _plausible_unit(poses, unit, where, prefix, f, "unit" in src)
    if indices is not None and len(poses) != len(indices):
        raise where.error(
            "indices",
            f"lists {len(indices)} indices but {prefix}file {src['file']} holds {len(poses)} poses: a {f} file keeps "
            "every pose in pairing order and indices do not select among them (only opencv_yaml's 'matrix: "
            "T1_{i}' does); give one index per pose, or leave indices out",
        )
    return poses, times


def _read_file(
    f: str, src: dict, path: Path, unit: str, where: ManifestPlace, prefix: str, indices: list | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The poses of one file holding all of them (the formats of :data:`SINGLE_FILE_FORMATS`, json_4x4, opencv)."""
    if f == "json_4x4":
        arr = readers.read_json_matrices(path, unit=unit)
        if arr.ndim == 4:
            sel = src.get("select")
            if isinstance(sel, bool) or not isinstance(sel, int) or not 0 <= sel < arr.shape[1]:
                raise where.error(
                    f"{prefix}select", f"is required: which of the {arr.shape[1]} matrices of each sample, got {sel!r}"
                )
            arr = arr[:, sel]
        if arr.ndim != 3:
            raise FileFormatError(path, f"must hold a list of 4x4 matrices (or of samples), got shape {arr.shape}")
        return arr, None
    if f == "opencv_yaml":
        pattern = src.get("matrix")
        if not isinstance(pattern, str):
            raise where.error(f"{prefix}matrix", "is required: the node names, e.g. 'T1_{i}'")
        try:
            return readers.opencv_transforms(path, pattern, unit=unit, indices=indices), None
        except FileFormatError:
            raise
        except InputError as exc:  # the pattern or an index: name the manifest's key
            key = f"{prefix}matrix" if exc.parameter == "matrix" else exc.parameter
            raise where.error(key, exc.problem) from None
    if f == "tabb_4x4":
        return readers.read_tabb_robot_poses(path, unit=unit), None
    if f == "tabb_cali":
        return readers.read_tabb_camera_poses(path, unit=unit)[3], None
    if f == "csv_position_quaternion":
        time_column = src.get("time_column")  # (None: as the file's header says; without one, true)
        if time_column is not None and not isinstance(time_column, bool):
            raise where.error(f"{prefix}time_column", f"must be true or false, got {time_column!r}")
        try:
            times, poses = readers.read_pose_csv(
                path, unit=unit, quaternion_order=src["quaternion_order"], time_column=time_column
            )
        except readers.HeaderContradiction as exc:  # the file's header against the manifest: name the key
            raise where.error(f"{prefix}{exc.parameter}", exc.problem) from None
        return poses, times
    if f in TABLE_FORMATS:
        return _table(f, src, path, unit, where, prefix), None
    raise where.error(f"{prefix}file", f"format {f} holds one pose per file: give 'files'")


def default_unit(f: str) -> str | None:
    """The length unit a pose format reads when the manifest gives none ('m', 'mm'), or None (then required)."""
    return "m" if f in METRE_FORMATS else CONTROLLER_UNITS.get(f)


def euler_convention(src: dict, where: ManifestPlace, prefix: str):
    """The ``euler`` format's convention from its entry: ``axes`` (e.g. 'zyx'), ``intrinsic`` and ``degrees``
    (booleans), all required: an Euler convention cannot be guessed."""
    from graphcal.robot import _check_axes

    axes = src.get("axes")
    try:
        axes = _check_axes(axes)
    except InputError as exc:
        raise where.error(f"{prefix}axes", f"{exc.problem} (format euler: the rotation axes in order)") from None
    flags = []
    for key, meaning in (
        ("intrinsic", "true: about the turned axes (z-y'-x''), false: about the fixed axes"),
        ("degrees", "true: angles in degrees, false: radians"),
    ):
        v = src.get(key)
        if not isinstance(v, bool):
            raise where.error(f"{prefix}{key}", f"is required for format euler ({meaning}), got {v!r}")
        flags.append(v)
    return readers.EulerConvention(axes, flags[0], flags[1])


def _table(f: str, src: dict, path: Path, unit: str, where: ManifestPlace, prefix: str) -> np.ndarray:
    """All poses of one file of a controller or ROS format, (N, 4, 4), metres; errors name the manifest key too."""
    key = f"{prefix}{'file' if 'file' in src else 'files'}"
    try:
        return _read_table(f, src, path, unit, where, prefix)
    except FileFormatError as exc:
        if exc.path != str(path):
            raise
        raise FileFormatError(path, f"{exc.problem} ({key}, format {f}, unit {unit})", exc.line) from None


def _read_table(f: str, src: dict, path: Path, unit: str, where: ManifestPlace, prefix: str) -> np.ndarray:
    if f == "ros_tf_echo":
        return readers.read_tf2_echo(path, unit=unit)
    if f == "ros_pose_yaml":
        frames = {}
        for key in ("frame_id", "child_frame_id"):
            v = src.get(key)
            if v is not None and not isinstance(v, str):
                raise where.error(f"{prefix}{key}", f"must be a frame name, got {v!r}")
            frames[key] = v
        return readers.read_ros_pose_yaml(path, unit=unit, **frames)
    euler = euler_convention(src, where, prefix) if f == "euler" else None
    return readers.read_controller_poses(path, f, unit=unit, euler=euler)


# Hand-eye data needs the tool to move: metres read as mm put every tool origin within 1 mm of the others, and
# millimetres read as metres spread them beyond 50 m (no robot cell is 50 m across).
_SPREAD_MIN_M, _SPREAD_MAX_M = 1e-3, 50.0
_SPREAD_NONE_M = 1e-9  # below: the tool stayed at one point, which says nothing about the unit


def unit_mismatch(base_H_tool: np.ndarray, unit: str) -> str | None:
    """What says that controller poses (N, 4, 4, read as metres from numbers in ``unit``) were written in the other
    unit (a 1000x mix-up), or None: all tool positions within 1 mm of their mean read as mm, or spread beyond 50 m
    read as m."""
    if len(base_H_tool) < 2:
        return None
    t = base_H_tool[:, :3, 3]
    spread = float(np.max(np.linalg.norm(t - t.mean(axis=0), axis=1)))
    if spread < _SPREAD_NONE_M:  # one position (turns about a fixed tool point): no unit to read from it
        return None
    if unit == "mm" and spread < _SPREAD_MIN_M:
        return (
            f"all {len(base_H_tool)} tool positions lie within {spread * 1e3:.3g} mm of their mean: the numbers look "
            "like metres"
        )
    if unit == "m" and spread > _SPREAD_MAX_M:
        return f"the tool positions spread {spread:.3g} m from their mean: the numbers look like millimetres"
    return None


def _plausible_unit(poses: np.ndarray, unit: str, where: ManifestPlace, prefix: str, f: str, given: bool) -> None:
    """Refuse controller poses whose spread says the length unit is wrong (:func:`unit_mismatch`)."""
    problem = unit_mismatch(poses, unit)
    if problem is not None:
        other = "m" if unit == "mm" else "mm"
        how = "as given" if given else f"the {f} default"
        raise where.error(f"{prefix}unit", f"is {unit} ({how}), but then {problem}; set unit: {other}")


def _bounded(h: np.ndarray, path: Path, what: str = "") -> np.ndarray:
    """``h``, or FileFormatError when its translation is beyond :data:`MAX_TRANSLATION`."""
    largest = float(np.max(np.abs(h[:3, 3])))
    if not largest <= MAX_TRANSLATION:  # (NaN too)
        raise FileFormatError(
            path,
            f"{what}a translation of {largest:.3g} m is beyond {MAX_TRANSLATION / 1e3:g} km: not a pose (a corrupt "
            "number, or the wrong unit?)",
        )
    return h


def read_one_pose(
    f: str, src: dict, path: Path, scale: float, unit: str, where: ManifestPlace, prefix: str
) -> np.ndarray:
    """One pose from a one-pose-per-file format, (4, 4), translation in metres (``scale`` = metres per unit).

    Raises FileFormatError for a translation beyond :data:`MAX_TRANSLATION`, besides the readers' errors.
    """
    return _bounded(_one_pose(f, src, path, scale, unit, where, prefix), path)


def _one_pose(f: str, src: dict, path: Path, scale: float, unit: str, where: ManifestPlace, prefix: str) -> np.ndarray:
    if f == "visp_pose_vector":
        h = readers.read_visp_pose_vector(path)
        h[:3, 3] *= scale
        return h
    if f == "rct_yaml":
        h = readers.read_rct_pose(path)
        h[:3, 3] *= scale
        return h
    if f == "halcon_pose":
        from graphcal.io.pose_files import read_halcon_pose_file

        try:
            return from_halcon_pose(read_halcon_pose_file(path), unit=unit)
        except FileFormatError:
            raise
        except InputError as exc:
            raise FileFormatError(path, exc.problem) from None
    if f == "json_4x4":
        arr = readers.read_json_matrices(path, unit=unit)
        if arr.shape != (4, 4):
            raise FileFormatError(path, f"must hold one 4x4 matrix, got shape {arr.shape}")
        return arr
    if f == "opencv_yaml":
        name = src.get("matrix")
        if not isinstance(name, str):
            raise where.error(f"{prefix}matrix", "is required: the node name of the 4x4 matrix in each file")
        nodes = readers.read_opencv_matrices(path)
        if name not in nodes:
            raise FileFormatError(path, f"has no node {name!r}")
        return _matrix4(path, nodes[name], scale, name)
    if f in TABLE_FORMATS:
        poses = _table(f, src, path, unit, where, prefix)
        if f == "ros_tf_echo" and len(poses) > 1:
            return _standing_pose(poses, path)
        if len(poses) != 1:
            raise FileFormatError(
                path,
                f"holds {len(poses)} poses, but with {prefix}files each file holds one; give one table as "
                f"{prefix}file instead",
            )
        return poses[0]
    raise where.error(f"{prefix}format", f"{f} is not a one-pose-per-file format")


# tf2_echo prints 3 decimals: blocks of one standing pose agree to the rounding (0.5e-3 per value, 2x for safety).
_ECHO_AGREE = 2e-3


def _standing_pose(poses: np.ndarray, path: Path) -> np.ndarray:
    """The last block of a tf2_echo file that printed one pose several times (it prints once a second until
    stopped); blocks that differ beyond the printing mean the robot moved while it ran."""
    diff = float(np.max(np.abs(poses - poses[-1])))
    if diff > _ECHO_AGREE:
        raise FileFormatError(
            path,
            f"holds {len(poses)} tf2_echo blocks that differ by up to {diff:.3g} (did the robot move while tf2_echo "
            "ran?): "
            "with files, each file holds one standing pose; give a file with one block per pose as file instead",
        )
    return poses[-1]
