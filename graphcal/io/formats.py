"""Readers for the pose, camera and target files of third-party hand-eye data sets.

Every reader returns translations in METRES and rigid transforms as (4, 4) float arrays named by their frames
(``a_H_b`` maps b coordinates into a: ``p_a = a_H_b @ p_b``). Where a format does not fix its length unit the
reader takes a REQUIRED ``unit`` ('m' or 'mm'); where it does (ViSP's vpPoseVector and RCT's YAML are metres by
definition) the reader says so. Malformed input raises :class:`graphcal.errors.FileFormatError` naming the file
and, where known, the 1-based line.

Which transform a file holds is the data set's business, not the format's: the readers return what the file
stores, and say in their docstrings what the files of the known data sets mean (docs/datasets.md has the
table).

Formats
-------
- ViSP ``vpPoseVector`` YAML (theta-u): :func:`read_visp_pose_vector`
- ViSP camera XML (``vpXmlParserCamera``): :func:`read_visp_camera_xml`
- RCT pose YAML (xyz + quaternion, scalar last): :func:`read_rct_pose`; guesses: :func:`read_rct_pose_guesses`;
  intrinsics: :func:`read_rct_intrinsics`; target finder: :func:`read_rct_target`; image/pose list:
  :func:`read_rct_cal_data`
- JSON nested 4 x 4 lists (MoveIt calibration): :func:`read_json_matrices`
- OpenCV FileStorage YAML/XML ``!!opencv-matrix`` nodes (camodocal): :func:`read_opencv_matrices`
- Tabb and Ahmad Yousef's text files (mm): :func:`read_tabb_camera_poses`, :func:`read_tabb_robot_poses`
- CSV time series ``t, x, y, z, q...`` (ETH hand_eye_calibration): :func:`read_pose_csv`
- Plain-text pattern descriptions of ViSP's apps (``chessboard-data.txt``, ``apriltag-data.txt``):
  :func:`read_visp_pattern_text`
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import cv2
import gtsam
import numpy as np
import yaml

from graphcal.camera import PinholeCamera
from graphcal.errors import FileFormatError, InputError
from graphcal.initialize import project_to_rotation
from graphcal.robot import UNITS, from_position_quaternion

__all__ = [
    "read_visp_pose_vector",
    "read_visp_camera_xml",
    "read_visp_pattern_text",
    "read_rct_pose",
    "read_rct_pose_guesses",
    "read_rct_intrinsics",
    "read_rct_target",
    "read_rct_cal_data",
    "read_json_matrices",
    "read_opencv_matrices",
    "opencv_transforms",
    "read_tabb_camera_poses",
    "read_tabb_robot_poses",
    "read_pose_csv",
    "orthonormalise",
    "theta_u_to_matrix",
]

# A rotation printed with 6 significant digits is within ~1e-5 of orthonormal; farther is not a rotation.
_ROUNDED_ROTATION_TOL = 1e-3


# ============================================================================================ helpers
def _scale(unit: Any, path: Path) -> float:
    if not isinstance(unit, str) or unit not in UNITS:
        raise InputError("unit", f"must be 'm' or 'mm' (the length unit of {path.name}), got {unit!r}")
    return UNITS[unit]


def _read_text(path: Any) -> tuple[Path, str]:
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(p, "no such file" if not p.exists() else "is not a file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FileFormatError(p, f"cannot be read: {exc.strerror or exc}") from None
    try:
        return p, raw.decode("utf-8")
    except UnicodeDecodeError:
        return p, raw.decode("latin-1")


def _load_yaml(path: Any) -> tuple[Path, Any]:
    """Parse a YAML file (ViSP and RCT write plain YAML; a leading ``%YAML:1.0`` of OpenCV is tolerated)."""
    p, text = _read_text(path)
    if text.startswith("%YAML:"):
        text = "\n" + text.split("\n", 1)[-1]  # OpenCV's directive is not YAML; keep the line numbers
    try:
        return p, yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark is not None else None
        raise FileFormatError(p, f"is not valid YAML: {exc.problem}", line=line) from None
    except yaml.YAMLError as exc:
        raise FileFormatError(p, f"is not valid YAML: {exc}") from None


def _key_line(text: str, key: str) -> int | None:
    """1-based line of the first ``key:`` in a YAML text (for error messages), or None."""
    m = re.search(rf"^\s*-?\s*{re.escape(key)}\s*:", text, flags=re.MULTILINE)
    return None if m is None else text.count("\n", 0, m.start()) + 1


def _number(p: Path, value: Any, what: str, line: int | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FileFormatError(p, f"{what} must be a number, got {value!r}", line=line)
    v = float(value)
    if not math.isfinite(v):
        raise FileFormatError(p, f"{what} must be finite, got {v}", line=line)
    return v


def orthonormalise(R: np.ndarray, path: Any = "rotation", line: int | None = None) -> np.ndarray:
    """The rotation nearest to a rotation matrix printed with few digits (SVD).

    Files that print rotation entries with 6 significant digits (Tabb's) are off orthonormality by ~1e-6,
    which :func:`graphcal.pose.as_transform` rejects; this projects them back. Anything farther than 1e-3 from
    orthonormal, or a reflection, is not a rounded rotation and raises FileFormatError.
    """
    R = np.asarray(R, dtype=float)
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if not err <= _ROUNDED_ROTATION_TOL:
        raise FileFormatError(path, f"rotation is not orthonormal (max |R^T R - I| = {err:.3g})", line=line)
    if np.linalg.det(R) < 0:
        raise FileFormatError(path, "rotation has det -1 (a reflection)", line=line)
    return project_to_rotation(R)


def _transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = t
    return H


def _matrix4(p: Path, m: Any, scale: float, what: str, line: int | None = None) -> np.ndarray:
    """A (4, 4) rigid transform from nested numbers (translation scaled to metres, rotation re-projected)."""
    try:
        a = np.array(m, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(p, f"{what} must be a 4 x 4 matrix of numbers", line=line) from None
    if a.shape != (4, 4):
        raise FileFormatError(p, f"{what} must be a 4 x 4 matrix, got shape {a.shape}", line=line)
    if not np.all(np.isfinite(a)):
        raise FileFormatError(p, f"{what} contains NaN or infinite values", line=line)
    if np.max(np.abs(a[3] - [0, 0, 0, 1])) > 1e-6:
        raise FileFormatError(p, f"{what}: last row must be 0 0 0 1, got {a[3].tolist()}", line=line)
    return _transform(orthonormalise(a[:3, :3], p, line), a[:3, 3] * scale)


def theta_u_to_matrix(vector: Any) -> np.ndarray:
    """(4, 4) transform of ``[tx, ty, tz, tux, tuy, tuz]``: translation, then a theta-u (axis * angle, radians,
    the Rodrigues vector) rotation, as ViSP's ``vpPoseVector`` / ``vpHomogeneousMatrix(vpPoseVector)``."""
    v = np.asarray(vector, dtype=float)
    return _transform(gtsam.Rot3.Expmap(v[3:6].copy()).matrix(), v[:3])


# ============================================================================================ ViSP
def read_visp_pose_vector(path: Any) -> np.ndarray:
    """A ViSP ``vpPoseVector`` YAML file as a (4, 4) transform.

    The file (``vpPoseVector::saveYAML``)::

        rows: 6
        cols: 1
        data:
          - [tx]    # metres
          - [ty]
          - [tz]
          - [tux]   # theta-u: rotation axis * angle, radians (Rodrigues vector)
          - [tuy]
          - [tuz]

    Units: metres and radians by ViSP's definition. Frames: ``a_H_b`` as ViSP names it ``aPb`` / ``aMb``:
    ``pose_fPe_N.yaml`` and ``franka_pose_rPe_N.yaml`` hold the end-effector in the robot base (**base_H_tool**),
    ``pose_cPo_N.yaml`` the object in the camera (**cam_H_target**).

    Returns
    -------
    (4, 4) float ndarray
        Translation in metres.

    Raises
    ------
    FileFormatError
        Not YAML, ``rows``/``cols`` not 6/1, ``data`` not six one-number rows, non-finite values.
    """
    p, data = _load_yaml(path)
    if not isinstance(data, dict) or "data" not in data:
        raise FileFormatError(p, "is not a ViSP vpPoseVector YAML (expected 'rows: 6', 'cols: 1' and 'data:')")
    _, text = _read_text(p)
    for key, want in (("rows", 6), ("cols", 1)):
        if key in data and data[key] != want:
            raise FileFormatError(
                p, f"'{key}' must be {want} for a vpPoseVector, got {data[key]!r}", line=_key_line(text, key)
            )
    rows = data["data"]
    line0 = _key_line(text, "data")
    if not isinstance(rows, list) or len(rows) != 6:
        n = len(rows) if isinstance(rows, list) else type(rows).__name__
        raise FileFormatError(p, f"'data' must hold 6 rows (tx ty tz tux tuy tuz), got {n}", line=line0)
    values = []
    for k, row in enumerate(rows):
        line = None if line0 is None else line0 + 1 + k
        if isinstance(row, list) and len(row) == 1:
            row = row[0]
        values.append(_number(p, row, f"data row {k + 1}", line))
    return theta_u_to_matrix(values)


def read_visp_camera_xml(path: Any, *, camera_name: str | None = None, projection: str | None = None) -> PinholeCamera:
    """A ViSP camera XML file (``vpXmlParserCamera``) as a pinhole camera.

    Parameters
    ----------
    path : str or os.PathLike
    camera_name : str, optional
        The ``<name>`` of the camera to read (default: the first camera).
    projection : {None, 'perspectiveProjWithDistortion', 'perspectiveProjWithoutDistortion'}
        The model to read (default: with distortion if the file has it, else without).

    Returns
    -------
    PinholeCamera
        ``K = [[px, 0, u0], [0, py, v0], [0, 0, 1]]`` (pixels) and ``dist = (kud, 0, 0, 0, 0)``: ViSP's model
        ``u = u0 + px x (1 + kud r^2)`` (x, y normalised undistorted coordinates, r^2 = x^2 + y^2) is OpenCV's
        with k1 = kud. ``kdu`` (ViSP's approximate inverse) is not needed and not read. Image size from
        ``image_width``/``image_height``.

    Raises
    ------
    FileFormatError
        Not XML, no ``<camera>``, the named camera or model missing, a missing or non-numeric field, or a
        Kannala-Brandt model (not supported).
    """
    p, text = _read_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FileFormatError(p, f"is not valid XML: {exc}", line=exc.position[0] if exc.position else None) from None
    cameras = root.findall("camera") if root.tag != "camera" else [root]
    if not cameras:
        raise FileFormatError(p, "has no <camera> element (not a ViSP camera file)")
    cam = cameras[0]
    if camera_name is not None:
        named = [c for c in cameras if (c.findtext("name") or "").strip() == camera_name]
        if not named:
            have = [(c.findtext("name") or "").strip() for c in cameras]
            raise FileFormatError(p, f"has no camera named {camera_name!r} (it has {have})")
        cam = named[0]

    def field(elem, tag, integer=False):
        txt = elem.findtext(tag)
        if txt is None:
            raise FileFormatError(p, f"misses <{tag}>")
        try:
            v = float(txt.strip())
        except ValueError:
            raise FileFormatError(p, f"<{tag}> must be a number, got {txt.strip()!r}") from None
        if not math.isfinite(v) or (integer and (v != int(v) or v <= 0)):
            raise FileFormatError(
                p, f"<{tag}> must be a {'positive integer' if integer else 'finite number'}, got {txt.strip()!r}"
            )
        return int(v) if integer else v

    width, height = field(cam, "image_width", True), field(cam, "image_height", True)
    models = {(m.findtext("type") or "").strip(): m for m in cam.findall("model")}
    if not models:
        raise FileFormatError(p, "the camera has no <model>")
    if projection is None:
        for want in ("perspectiveProjWithDistortion", "perspectiveProjWithoutDistortion"):
            if want in models:
                projection = want
                break
        else:
            raise FileFormatError(
                p,
                f"has no perspective model graphcal reads (models: {sorted(models)}); Kannala-Brandt is not supported",
            )
    if projection not in models:
        raise FileFormatError(p, f"has no model {projection!r} (models: {sorted(models)})")
    m = models[projection]
    K = np.array([[field(m, "px"), 0.0, field(m, "u0")], [0.0, field(m, "py"), field(m, "v0")], [0.0, 0.0, 1.0]])
    kud = field(m, "kud") if projection == "perspectiveProjWithDistortion" else 0.0
    try:
        return PinholeCamera(K, [kud, 0.0, 0.0, 0.0, 0.0], width, height)
    except InputError as exc:
        raise FileFormatError(p, f"does not give a valid camera: {exc}") from None


_PATTERN_SIZE_RE = re.compile(r"(\d+)\s*[xX]\s*(\d+)")
_PATTERN_LENGTH_RE = re.compile(r"size\s*:\s*([0-9.eE+-]+)\s*(mm|m)\b")


def read_visp_pattern_text(path: Any) -> dict:
    """The pattern note of ViSP's hand-eye apps (``chessboard-data.txt``, ``apriltag-data.txt``).

    The files are free text, e.g. ``"Chessboard / 9 x 6 / square size: 0.0236 m"`` (inner corners, square side)
    or ``"36h11 Ariltag / size: 0.048 m"`` (tag family, black square side).

    Returns
    -------
    dict
        ``{'kind': 'chessboard', 'cols': 9, 'rows': 6, 'square': 0.0236}`` or
        ``{'kind': 'apriltag', 'family': '36h11', 'size': 0.048}``, lengths in metres.

    Raises
    ------
    FileFormatError
        Neither a chessboard nor an AprilTag note, or no size with a unit.
    """
    p, text = _read_text(path)
    length = _PATTERN_LENGTH_RE.search(text)
    if length is None:
        raise FileFormatError(p, "gives no 'size: <number> m' (the pattern's length and its unit)")
    value = float(length.group(1)) * UNITS[length.group(2)]
    low = text.lower()
    if "chessboard" in low:
        size = _PATTERN_SIZE_RE.search(text)
        if size is None:
            raise FileFormatError(p, "names a chessboard but gives no 'C x R' inner-corner counts")
        return {"kind": "chessboard", "cols": int(size.group(1)), "rows": int(size.group(2)), "square": value}
    fam = re.search(r"(\d+h\d+)", low)
    if fam is not None and ("tag" in low or "april" in low):
        return {"kind": "apriltag", "family": fam.group(1), "size": value}
    raise FileFormatError(p, "describes neither a chessboard nor an AprilTag")


# ============================================================================================ RCT
_RCT_POSE_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")


def _rct_pose_from_mapping(p: Path, d: Any, what: str, text: str = "") -> np.ndarray:
    if not isinstance(d, dict):
        raise FileFormatError(p, f"{what} must be a mapping with keys x, y, z, qx, qy, qz, qw")
    missing = [k for k in _RCT_POSE_KEYS if k not in d]
    if missing:
        raise FileFormatError(p, f"{what} misses {', '.join(missing)} (needs x, y, z, qx, qy, qz, qw)")
    vals = {k: _number(p, d[k], f"{what} {k}", _key_line(text, k) if text else None) for k in _RCT_POSE_KEYS}
    try:
        return from_position_quaternion(
            [vals["x"], vals["y"], vals["z"]], [vals["qx"], vals["qy"], vals["qz"], vals["qw"]], order="xyzw", unit="m"
        )
    except InputError as exc:
        raise FileFormatError(p, f"{what}: {exc}") from None


def read_rct_pose(path: Any) -> np.ndarray:
    """A Robot Cal Tools pose YAML (``x, y, z, qx, qy, qz, qw``, keys in any order) as a (4, 4) transform.

    Units: metres (RCT's convention). The quaternion is Hamilton, unit, scalar LAST (RCT builds
    ``Translation3d(x, y, z) * Quaterniond(qw, qx, qy, qz)``). Frames: RCT's ``poses/N.yaml`` hold the wrist
    (tool0) in the robot base, **base_H_tool**.

    Raises
    ------
    FileFormatError
        Not YAML, a missing key, a non-number, a quaternion whose norm is not 1 (to 1e-3).
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    return _rct_pose_from_mapping(p, data, "the pose", text)


def read_rct_pose_guesses(path: Any) -> dict:
    """RCT's ``pose_guesses.yaml``: named poses in the RCT pose layout, as (4, 4) transforms (metres).

    RCT names a transform ``a_to_b`` for the pose of b in a, i.e. graphcal's ``a_H_b``:
    ``wrist_to_camera_guess`` is tool_H_cam, ``base_to_target_guess`` base_H_target, ``base_to_camera_guess``
    base_H_cam, ``wrist_to_target_guess`` tool_H_target.

    Returns
    -------
    dict of str to (4, 4) float ndarray
        By the file's key.
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    if not isinstance(data, dict) or not data:
        raise FileFormatError(p, "must map guess names to poses (x, y, z, qx, qy, qz, qw)")
    return {str(k): _rct_pose_from_mapping(p, v, f"guess {k!r}", "") for k, v in data.items()}


def read_rct_intrinsics(path: Any) -> np.ndarray:
    """RCT's camera intrinsics YAML (``intrinsics: {fx, fy, cx, cy}``, pixels) as the 3 x 3 matrix K.

    RCT's pinhole model has no distortion (RCT assumes undistorted images) and the file no image size.
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    intr = data.get("intrinsics", data) if isinstance(data, dict) else None
    if not isinstance(intr, dict):
        raise FileFormatError(p, "must hold 'intrinsics:' with fx, fy, cx, cy")
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in intr]
    if missing:
        raise FileFormatError(p, f"intrinsics miss {', '.join(missing)}")
    v = {k: _number(p, intr[k], k, _key_line(text, k)) for k in ("fx", "fy", "cx", "cy")}
    if v["fx"] <= 0 or v["fy"] <= 0:
        raise FileFormatError(p, f"fx and fy must be > 0, got {v['fx']}, {v['fy']}")
    return np.array([[v["fx"], 0.0, v["cx"]], [0.0, v["fy"], v["cy"]], [0.0, 0.0, 1.0]])


def read_rct_target(path: Any) -> dict:
    """RCT's ``target.yaml``: the target finder's parameters (``target_finder:`` mapping), lengths in metres.

    Returns
    -------
    dict
        The mapping with ``'type'`` (e.g. ``rct_ros_tools::ModifiedCircleGridTargetFinderPlugin`` with ``rows``,
        ``cols``, ``spacing`` between dot centres; ``...CharucoGridTargetFinderPlugin`` with ``rows``, ``cols``
        (squares), ``chessboard_dim``, ``aruco_marker_dim``, ``dictionary`` (OpenCV's enum value)).
    """
    p, data = _load_yaml(path)
    tf = data.get("target_finder", data) if isinstance(data, dict) else None
    if not isinstance(tf, dict) or "type" not in tf:
        raise FileFormatError(p, "must hold 'target_finder:' with a 'type'")
    return dict(tf)


def read_rct_cal_data(path: Any) -> list[tuple[str, str]]:
    """RCT's ``cal_data.yaml``: the list of ``{pose: ..., image: ...}`` pairs, paths relative to its folder.

    Returns
    -------
    list of (image path, pose path)
        In file order (the pairing order).
    """
    p, data = _load_yaml(path)
    if isinstance(data, dict) and "data" in data:  # industrial_calibration folds it under 'data:'
        data = data["data"]
    if not isinstance(data, list) or not data:
        raise FileFormatError(p, "must be a list of {pose: ..., image: ...} entries")
    out = []
    for k, item in enumerate(data):
        if (
            not isinstance(item, dict)
            or not isinstance(item.get("pose"), str)
            or not isinstance(item.get("image"), str)
        ):
            raise FileFormatError(p, f"entry {k} must have 'pose' and 'image' paths, got {item!r}")
        out.append((item["image"], item["pose"]))
    return out


# ============================================================================================ JSON / OpenCV
def read_json_matrices(path: Any, *, unit: str) -> np.ndarray:
    """A JSON file of nested 4 x 4 matrices (row-major, last row 0 0 0 1) as an (..., 4, 4) array in metres.

    MoveIt calibration's ``pose_samples.json`` is a list of samples ``[eef_wrt_world, obj_wrt_sensor]``: shape
    (M, 2, 4, 4), element 0 = **base_H_tool**, element 1 = **cam_H_target**, metres.

    Parameters
    ----------
    unit : {'m', 'mm'}
        The file's length unit, REQUIRED (JSON does not say).

    Raises
    ------
    FileFormatError
        Not JSON (with the line), not nested lists of numbers ending in 4 x 4, non-rigid matrices.
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(p, f"is not valid JSON: {exc.msg}", line=exc.lineno) from None
    try:
        arr = np.array(data, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(p, "must hold nested lists of numbers of equal lengths (4 x 4 matrices)") from None
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise FileFormatError(p, f"must hold 4 x 4 matrices, got an array of shape {arr.shape}")
    flat = arr.reshape(-1, 4, 4)
    out = np.array([_matrix4(p, m, scale, f"matrix {np.unravel_index(k, arr.shape[:-2])}") for k, m in enumerate(flat)])
    return out.reshape(arr.shape)


def read_opencv_matrices(path: Any) -> dict:
    """The matrices (``!!opencv-matrix``) and scalars at the top level of an OpenCV FileStorage file.

    camodocal's ``TransformPairsInput.yml`` holds ``frameCount`` and, per frame i, ``T1_i`` (base_H_tool: tf
    base_link <- ee_link) and ``T2_i`` (cam_H_target: camera_link <- ar_marker), 4 x 4, metres;
    ``CalibratedTransform.yml`` holds ``ArmTipToMarkerTagTransform`` (tool_H_target). No unit conversion is
    done here (matrices are returned as stored); see :func:`opencv_transforms`.

    Returns
    -------
    dict of str to ndarray or float
        By node name, in file order.

    Raises
    ------
    FileFormatError
        A file OpenCV cannot parse, or one without any top-level node.
    """
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(p, "no such file" if not p.exists() else "is not a file")
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        # OpenCV's Python binding raises SystemError with the cv2.error as its cause on parse errors.
        err = exc.__cause__ if isinstance(exc, SystemError) and exc.__cause__ is not None else exc
        text = str(err).strip()
        m = re.search(r"\(\d+\): (.*?)'?$", text, flags=re.MULTILINE)
        where = re.search(re.escape(p.name) + r"\((\d+)\)", text)
        msg = m.group(1).strip() if m else (text.splitlines()[-1] if text else "parse error")
        line = int(where.group(1)) if where else None
        raise FileFormatError(p, f"is not an OpenCV FileStorage file OpenCV can parse ({msg})", line=line) from None
    try:
        if not fs.isOpened():
            raise FileFormatError(p, "cannot be opened by OpenCV's FileStorage")
        root = fs.root()
        out: dict = {}
        for name in root.keys():
            node = fs.getNode(name)
            if node.isMap() and not node.empty():
                mat = node.mat()
                if mat is not None:
                    out[name] = np.array(mat, dtype=float)
                    continue
            if node.isReal() or node.isInt():
                out[name] = float(node.real())
            elif node.isString():
                out[name] = node.string()
        if not out:
            raise FileFormatError(p, "holds no matrices or numbers")
        return out
    finally:
        fs.release()


def opencv_transforms(path: Any, pattern: str, *, unit: str) -> np.ndarray:
    """The 4 x 4 matrices named ``pattern.format(i=0, 1, ...)`` of an OpenCV FileStorage file, in metres.

    Indices run from 0 (or 1 if there is no 0) while the names exist; a ``frameCount`` node, when present,
    must agree. ``unit`` ('m' or 'mm') is the file's length unit, REQUIRED.

    Returns
    -------
    (M, 4, 4) float ndarray
    """
    p = Path(path)
    scale = _scale(unit, p)
    nodes = read_opencv_matrices(p)
    if "{i}" not in pattern:
        raise InputError("matrix", f"must contain '{{i}}' (e.g. 'T1_{{i}}'), got {pattern!r}")
    start = 0 if pattern.format(i=0) in nodes else 1
    mats = []
    i = start
    while pattern.format(i=i) in nodes:
        mats.append(_matrix4(p, nodes[pattern.format(i=i)], scale, pattern.format(i=i)))
        i += 1
    if not mats:
        raise FileFormatError(p, f"has no matrix named {pattern.format(i=start)!r}")
    count = nodes.get("frameCount")
    if isinstance(count, float) and int(count) != len(mats):
        raise FileFormatError(p, f"frameCount is {int(count)} but {len(mats)} matrices {pattern!r} were found")
    return np.array(mats)


# ============================================================================================ Tabb
def _tabb_lines(p: Path, text: str) -> tuple[int, list[tuple[int, list[str]]]]:
    lines = [(k + 1, ln.split()) for k, ln in enumerate(text.splitlines())]
    lines = [(n, w) for n, w in lines if w]
    if not lines:
        raise FileFormatError(p, "is empty")
    n0, first = lines[0]
    if len(first) != 1 or not first[0].isdigit():
        raise FileFormatError(p, f"must start with the number of poses, got {' '.join(first)!r}", line=n0)
    return int(first[0]), lines[1:]


def _floats(p: Path, words: list[str], line: int) -> list[float]:
    try:
        vals = [float(w) for w in words]
    except ValueError:
        bad = next(w for w in words if not _is_float(w))
        raise FileFormatError(p, f"expected numbers, got {bad!r}", line=line) from None
    if not all(math.isfinite(v) for v in vals):
        raise FileFormatError(p, "contains NaN or infinite values", line=line)
    return vals


def _is_float(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def read_tabb_camera_poses(path: Any, *, unit: str = "mm") -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Tabb and Ahmad Yousef's ``cali.txt`` (as in OpenCV's test data): per-image camera calibration results.

    Layout: the number N on the first line, then per image
    ``name  K (9, row-major)  R (9, row-major)  t (3)  dist (5: k1 k2 p1 p2 k3)  0 0 0``.
    R, t are the chessboard (world) pose in the camera: **cam_H_target** (Tabb's A_i, OpenCV's target2cam).

    Parameters
    ----------
    unit : {'m', 'mm'}
        The translations' unit; Tabb's data is in millimetres (the default, as the format's authors write it).

    Returns
    -------
    names : list of str
    K : (3, 3) float ndarray
        Of the first line (pixels); every line must give the same K.
    dist : (5,) float ndarray
        OpenCV order (k1, k2, p1, p2, k3).
    cam_H_target : (N, 4, 4) float ndarray
        Metres; rotations re-orthonormalised (printed with 6 digits).
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    n, lines = _tabb_lines(p, text)
    if len(lines) != n:
        raise FileFormatError(p, f"announces {n} images but has {len(lines)} lines after the count")
    names, poses, K0, d0 = [], [], None, None
    for line, words in lines:
        if len(words) not in (27, 30):
            raise FileFormatError(p, f"expected a name and 26 (or 29) numbers, got {len(words)} fields", line=line)
        vals = _floats(p, words[1:], line)
        K = np.array(vals[0:9]).reshape(3, 3)
        R = np.array(vals[9:18]).reshape(3, 3)
        t = np.array(vals[18:21]) * scale
        dist = np.array(vals[21:26])
        if K0 is None:
            K0, d0 = K, dist
        elif not (np.allclose(K, K0) and np.allclose(dist, d0)):
            raise FileFormatError(
                p, "gives different intrinsics than the first line (one camera is expected)", line=line
            )
        names.append(words[0])
        poses.append(_transform(orthonormalise(R, p, line), t))
    return names, K0, d0, np.array(poses)


def read_tabb_robot_poses(path: Any, *, unit: str = "mm") -> np.ndarray:
    """Tabb and Ahmad Yousef's ``robot_cali.txt``: N, then N blank-line-separated 4 x 4 matrices (row-major).

    Each is Tabb's B_i, the robot base expressed in the gripper frame: **tool_H_base** (the INVERSE of what
    controllers report; Tabb's README: "our definition is the inverse of some other works").

    Parameters
    ----------
    unit : {'m', 'mm'}
        Translation unit; Tabb's data is in millimetres (the default).

    Returns
    -------
    (N, 4, 4) float ndarray
        tool_H_base as stored, translation in metres, rotations re-orthonormalised (6 printed digits).
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    n, lines = _tabb_lines(p, text)
    if len(lines) != 4 * n:
        raise FileFormatError(p, f"announces {n} matrices (4 rows each) but has {len(lines)} rows of numbers")
    out = []
    for k in range(n):
        block = lines[4 * k : 4 * k + 4]
        rows = []
        for line, words in block:
            if len(words) != 4:
                raise FileFormatError(p, f"a matrix row must have 4 numbers, got {len(words)}", line=line)
            rows.append(_floats(p, words, line))
        out.append(_matrix4(p, rows, scale, f"matrix {k + 1}", block[0][0]))
    return np.array(out)


# ============================================================================================ CSV
def read_pose_csv(
    path: Any, *, unit: str, quaternion_order: str, time_column: bool = True
) -> tuple[np.ndarray | None, np.ndarray]:
    """A CSV pose stream: one pose per line, ``[t,] x, y, z, q1, q2, q3, q4`` (no header; '#' comments).

    ETH's hand_eye_calibration streams are ``t [s], x, y, z [m], qx, qy, qz, qw`` (Hamilton, scalar last):
    ``*_base_link_sr300_hinge.csv`` = base_H_tool, ``*_target_ir.csv`` = target_H_cam (the camera in the target
    frame). The streams of a recording are NOT synchronised: pair them only after time alignment.

    Parameters
    ----------
    unit : {'m', 'mm'}
        Position unit, REQUIRED.
    quaternion_order : {'wxyz', 'xyzw'}
        REQUIRED. Quaternions are normalised (the ETH files are printed with rounding).
    time_column : bool
        The first column is a time stamp in seconds.

    Returns
    -------
    times : (N,) float ndarray or None
    poses : (N, 4, 4) float ndarray
        Metres.
    """
    p, text = _read_text(path)
    _scale(unit, p)
    if quaternion_order not in ("wxyz", "xyzw"):
        raise InputError("quaternion_order", f"must be 'wxyz' or 'xyzw', got {quaternion_order!r}")
    want = 8 if time_column else 7
    times, poses = [], []
    for k, raw in enumerate(text.splitlines()):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        words = [w.strip() for w in s.split(",")]
        if len(words) != want:
            raise FileFormatError(p, f"expected {want} comma-separated values, got {len(words)}", line=k + 1)
        vals = _floats(p, words, k + 1)
        if time_column:
            times.append(vals[0])
            vals = vals[1:]
        q = np.array(vals[3:7])
        norm = float(np.linalg.norm(q))
        if not 0.9 < norm < 1.1:
            raise FileFormatError(p, f"quaternion norm is {norm:.4g}, not 1", line=k + 1)
        try:
            poses.append(from_position_quaternion(vals[:3], q / norm, order=quaternion_order, unit=unit))
        except InputError as exc:
            raise FileFormatError(p, str(exc), line=k + 1) from None
    if not poses:
        raise FileFormatError(p, "holds no poses")
    t = np.array(times) if time_column else None
    if t is not None and np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0)) + 2
        raise FileFormatError(p, f"time stamps go backwards at pose {k}")
    return t, np.array(poses)
