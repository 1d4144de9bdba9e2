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

__all__ = ["POSE_FORMATS", "METRE_FORMATS", "SINGLE_FILE_FORMATS", "MAX_TRANSLATION", "read_poses", "read_one_pose"]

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
}
#: Formats that define metres themselves (their `unit` defaults to 'm').
METRE_FORMATS = ("visp_pose_vector", "rct_yaml")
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
    unit = length_unit(src, where, prefix, "m" if f in METRE_FORMATS else None)
    scale = UNITS[unit]
    if files is None and "file" not in src:
        raise where.error(f"{prefix}files", "is required")
    if files is not None:
        if f in SINGLE_FILE_FORMATS:
            raise where.error(f"{prefix}file", f"format {f} keeps all poses in one file: give 'file', not 'files'")
        out = [read_one_pose(f, src, root / name, scale, unit, where, prefix) for name in files]
        if not out:
            raise where.error(f"{prefix}files", "lists no files")
        return np.array(out), None
    if not isinstance(src["file"], str):
        raise where.error(f"{prefix}file", f"must be a path, got {src['file']!r}")
    path = root / src["file"]
    poses, times = _read_file(f, src, path, unit, where, prefix, indices)
    for k, h in enumerate(poses):
        _bounded(h, path, f"pose {k + 1}: ")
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
        times, poses = readers.read_pose_csv(
            path, unit=unit, quaternion_order=src["quaternion_order"], time_column=bool(src.get("time_column", True))
        )
        return poses, times
    raise where.error(f"{prefix}file", f"format {f} holds one pose per file: give 'files'")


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
    raise where.error(f"{prefix}format", f"{f} is not a one-pose-per-file format")
