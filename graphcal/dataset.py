"""Data sets on disk: a folder of images, robot poses, a camera file and a target description, and its manifest.

A data set folder holds a manifest, ``graphcal.yaml`` (or ``graphcal.json``), that names everything a
calibration needs explicitly: the setup, the robot pose files with their format, unit and which transform they
hold, the camera, the target, the images in pairing order. :func:`load_dataset` reads it, runs the target
detection on every image (with a progress callback) and returns a :class:`Dataset`, whose
:meth:`Dataset.problem` is the :class:`graphcal.problem.HandEyeProblem` to calibrate. Images whose detection
fails (or that are missing) are reported by index and name in :attr:`Dataset.failures` and left out without
shifting the image/pose pairing.

A folder without a manifest is recognised when it has the layout of one of the published data sets in
``../shared/data`` (ViSP's hand-eye tutorials and apps, Robot Cal Tools, Tabb and Ahmad Yousef, MoveIt
calibration, handeye_calib_camodocal, ETH's hand_eye_calibration): :func:`recognise` builds the equivalent
manifest in memory, so nothing is written into a read-only folder. :func:`write_manifest` writes one out to
start from. The schema is in docs/datasets.md and in :data:`MANIFEST_SCHEMA`.

Lengths are metres in everything returned; poses are (4, 4) arrays named by their frames (``base_H_tool`` maps
tool coordinates into the base frame).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from graphcal.camera import CameraModel, PinholeCamera, camera_from_halcon, camera_from_opencv
from graphcal.errors import FileFormatError, GraphcalError, InputError
from graphcal.io import formats as fmt
from graphcal.io.atomic import write_atomic
from graphcal.pose import as_transform, invert, rotation_angle
from graphcal.problem import HandEyeProblem, PoseObservation, unknown_names
from graphcal.robot import UNITS, from_halcon_pose, from_position_quaternion, from_rotation_vector

__all__ = [
    "Dataset",
    "load_dataset",
    "read_manifest",
    "recognise",
    "write_manifest",
    "check_manifest",
    "reference_errors",
    "MANIFEST_NAMES",
    "POSE_FORMATS",
    "CAMERA_FORMATS",
    "TARGET_KINDS",
    "MANIFEST_SCHEMA",
]

MANIFEST_NAMES = ("graphcal.yaml", "graphcal.yml", "graphcal.json")
SCHEMA_VERSION = 1

#: Pose file formats: name -> (holds one pose per file, holds all poses in one file, unit fixed by the format).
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
# Formats that define metres themselves (their `unit` defaults to 'm').
_METRE_FORMATS = ("visp_pose_vector", "rct_yaml")
_SINGLE_FILE_FORMATS = ("tabb_4x4", "tabb_cali", "csv_position_quaternion")

CAMERA_FORMATS = {
    "halcon_dat": "HALCON camera-parameter text file (read_cam_par layout, HALCON <= 12), metres",
    "visp_xml": "ViSP camera XML (vpXmlParserCamera): px, py, u0, v0, kud (OpenCV k1)",
    "rct_intrinsics": "Robot Cal Tools intrinsics YAML: fx, fy, cx, cy, no distortion (size from the images)",
    "opencv_yaml": "OpenCV FileStorage with camera_matrix, distortion_coefficients, image_width, image_height",
    "inline": "K (3x3, pixels), dist (k1 k2 p1 p2 k3, optional), width, height in the manifest",
}

TARGET_KINDS = {
    "chessboard": "cols, rows (inner corners), square",
    "halcon_caltab": "file (a .descr), or x_num, y_num, mark_dist, diameter_ratio",
    "asymmetric_circle_grid": "cols, rows (odd), spacing (OpenCV's square size), diameter",
    "modified_circle_grid": "rows, cols, spacing, diameter, big_dot_diameter (RCT's target, big dot = origin)",
    "charuco": "squares_x, squares_y, square, marker, dictionary (name or OpenCV number), legacy (optional)",
    "apriltag": "family ('36h11'), id, size (black square side)",
}
_TARGET_LENGTHS = ("square", "spacing", "diameter", "big_dot_diameter", "mark_dist", "marker", "size")

#: The manifest keys, for docs and checks (``docs/datasets.md`` explains each).
MANIFEST_SCHEMA = {
    "graphcal_dataset": "schema version (1), optional",
    "name": "optional, default the folder name",
    "root": "optional folder the relative paths start from (default: the manifest's folder)",
    "setup": "REQUIRED: 'moving' (camera on the robot, eye-in-hand) or 'stationary' (eye-to-hand)",
    "indices": "optional list substituted for {i} in file patterns, in pairing order (default: found on disk)",
    "images": "pattern with {i}, or list of paths; one per robot pose, in pairing order",
    "pairs": "alternative to indices: list of {image, pose} paths, or {format: rct_cal_data, file: cal_data.yaml}",
    "robot_poses": "REQUIRED: {format, files (pattern/list) | file, unit, transform: base_H_tool | tool_H_base, ...}",
    "target_poses": "pose-pair sets instead of images: {format, files | file, unit, transform: cam_H_target | "
    "target_H_cam}",
    "camera": "with images: {format, file | K, dist, width, height, model: pinhole | division | polynomial}",
    "target": "with images: {kind, unit: m | mm, geometry keys of the kind}",
    "start": "optional guesses by pose name (an unknown or its inverse): {matrix, unit} | {translation, quaternion, "
    "...}",
    "reference": "optional published result by pose name, same forms; 'source' says where it is from",
    "notes": "optional list of strings",
}

ProgressCallback = Callable[[int, int, str], None]


# ============================================================================================ the data set
@dataclass
class Dataset:
    """A loaded data set: robot poses, and per image the detected marks (or a measured target pose).

    Attributes
    ----------
    name : str
    folder : pathlib.Path
        Where the relative paths of the manifest start.
    setup : {'moving', 'stationary'}
    camera : CameraModel or None
        None for pose-pair data sets.
    target : CalibrationObject or None
        None for pose-pair data sets.
    image_names : list of str
        One per robot pose, in pairing order (paths relative to ``folder``); '' for pose-pair sets.
    base_H_tool : (M, 4, 4) float ndarray
        Robot poses, metres.
    observations : list of Observation, PoseObservation or None
        One per robot pose; None where the image is missing or the detection failed.
    failures : list of (int, str, str)
        (index, image name, reason) of each image left out.
    start : dict or None
        Start guesses by unknown name (``cam_H_tool``/``base_H_cal`` or ``cam_H_base``/``tool_H_cal``), metres.
    manifest : dict
        The manifest the data set was loaded from (read from the folder, or recognised in memory).
    reference : dict or None
        A published result by pose name (e.g. ``tool_H_cam``), 4x4 metres. Not the truth: see its source.
    """

    name: str
    folder: Path
    setup: str
    camera: CameraModel | None
    target: Any
    image_names: list
    base_H_tool: np.ndarray
    observations: list
    failures: list = field(default_factory=list)
    start: dict | None = None
    manifest: dict = field(default_factory=dict)
    reference: dict | None = None

    def used_images(self) -> list[int]:
        """Indices (into ``image_names``/``base_H_tool``) of the images that enter the problem."""
        return [i for i, o in enumerate(self.observations) if o is not None]

    def problem(self) -> HandEyeProblem:
        """The hand-eye problem of the usable images, each with its own robot pose.

        Image ``k`` of the problem is data-set image ``used_images()[k]``.

        Raises
        ------
        InputError
            Fewer than 3 usable images (the message lists why the others were left out).
        """
        used = self.used_images()
        if len(used) < 3:
            why = "; ".join(f"{name or i}: {reason}" for i, name, reason in self.failures[:10])
            raise InputError(
                "dataset",
                f"{self.name}: only {len(used)} of {len(self.observations)} images are usable, a hand-eye "
                f"calibration needs at least 3" + (f" (left out: {why})" if why else ""),
            )
        return HandEyeProblem(self.setup, self.camera, [self.observations[i] for i in used], self.base_H_tool[used])

    @property
    def is_pose_pairs(self) -> bool:
        """True when the observations are measured target poses (no images)."""
        return any(isinstance(o, PoseObservation) for o in self.observations)

    def summary(self) -> str:
        """One line: name, setup, images used / total, failures."""
        used = len(self.used_images())
        kind = "pose pairs" if self.is_pose_pairs else "images"
        text = f"{self.name}: {self.setup} camera, {used} of {len(self.observations)} {kind} used"
        if self.failures:
            text += " (left out: " + ", ".join(f"{name or i}" for i, name, _ in self.failures) + ")"
        return text


# ============================================================================================ manifest errors
class _Where:
    """Builds the errors of one manifest: FileFormatError naming the manifest file, or InputError."""

    def __init__(self, path: Path | None):
        self.path = path

    def error(self, key: str, problem: str) -> GraphcalError:
        if self.path is not None:
            return FileFormatError(self.path, f"{key}: {problem}")
        return InputError(f"manifest {key}", problem)


def _get(d: Mapping, key: str, where: _Where, prefix: str, kinds=None, required=True, default=None):
    if key not in d or d[key] is None:
        if required:
            raise where.error(f"{prefix}{key}", "is required")
        return default
    v = d[key]
    if kinds is not None and not isinstance(v, kinds):
        names = " or ".join(k.__name__ for k in (kinds if isinstance(kinds, tuple) else (kinds,)))
        raise where.error(f"{prefix}{key}", f"must be a {names}, got {v!r}")
    return v


def _unit(d: Mapping, where: _Where, prefix: str, default: str | None = None) -> str:
    u = d.get("unit", default)
    if u is None:
        raise where.error(
            f"{prefix}unit",
            "is required ('m' or 'mm'): the length unit cannot be guessed safely (a mm/m mix-up is 1000x)",
        )
    if u not in UNITS:
        raise where.error(f"{prefix}unit", f"must be 'm' or 'mm', got {u!r}")
    return u


# ============================================================================================ reading
def read_manifest(path: Any) -> dict:
    """Parse a manifest file (YAML or JSON) into a dict (not yet checked; see :func:`check_manifest`)."""
    p = Path(path)
    if not p.is_file():
        raise FileFormatError(p, "no such file")
    text = p.read_text(encoding="utf-8", errors="replace")
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise FileFormatError(p, f"is not valid JSON: {exc.msg}", line=exc.lineno) from None
    else:
        try:
            data = yaml.safe_load(text)
        except yaml.MarkedYAMLError as exc:
            line = exc.problem_mark.line + 1 if exc.problem_mark is not None else None
            raise FileFormatError(p, f"is not valid YAML: {exc.problem}", line=line) from None
    if not isinstance(data, dict):
        raise FileFormatError(p, "must be a mapping (setup:, robot_poses:, ...)")
    return data


def check_manifest(manifest: Mapping, path: Any = None) -> dict:
    """Check a manifest's keys and values (without touching other files); returns a copy.

    Raises
    ------
    FileFormatError (manifest from a file) or InputError
        Naming the key and what is wrong: unknown keys, a missing setup, unit or transform, an unknown format
        or target kind, images without a camera or target.
    """
    where = _Where(Path(path) if path is not None else None)
    m = dict(manifest)
    unknown = sorted(set(m) - set(MANIFEST_SCHEMA))
    if unknown:
        raise where.error(unknown[0], f"is not a manifest key (keys: {', '.join(MANIFEST_SCHEMA)})")
    setup = _get(m, "setup", where, "", str)
    if setup not in ("moving", "stationary"):
        raise where.error("setup", f"must be 'moving' (eye-in-hand) or 'stationary' (eye-to-hand), got {setup!r}")
    rp = _get(m, "robot_poses", where, "", dict)
    _check_pose_source(rp, where, "robot_poses.", ("base_H_tool", "tool_H_base"), "pairs" in m)
    has_images = "images" in m or "pairs" in m
    if "target_poses" in m:
        if has_images:
            raise where.error("target_poses", "give either images (with camera and target) or target_poses, not both")
        tp = _get(m, "target_poses", where, "", dict)
        _check_pose_source(tp, where, "target_poses.", ("cam_H_target", "target_H_cam"), False)
    elif has_images:
        cam = _get(m, "camera", where, "", dict)
        cf = _get(cam, "format", where, "camera.", str)
        if cf not in CAMERA_FORMATS:
            raise where.error("camera.format", f"must be one of {', '.join(CAMERA_FORMATS)}, got {cf!r}")
        model = cam.get("model", "pinhole")
        if model not in ("pinhole", "division", "polynomial"):
            raise where.error("camera.model", f"must be 'pinhole', 'division' or 'polynomial', got {model!r}")
        tgt = _get(m, "target", where, "", dict)
        kind = _get(tgt, "kind", where, "target.", str)
        if kind not in TARGET_KINDS:
            raise where.error("target.kind", f"must be one of {', '.join(TARGET_KINDS)}, got {kind!r}")
        if kind != "halcon_caltab" or "file" not in tgt:
            _unit(tgt, where, "target.")
    else:
        raise where.error("images", "is required (or target_poses for a pose-pair data set)")
    for key in ("start", "reference"):
        if key in m and m[key] is not None:
            _get(m, key, where, "", dict)
    if "indices" in m and not isinstance(m["indices"], list):
        raise where.error("indices", f"must be a list, got {m['indices']!r}")
    return m


def _check_pose_source(src: Mapping, where: _Where, prefix: str, transforms: tuple, from_pairs: bool) -> None:
    f = _get(src, "format", where, prefix, str)
    if f not in POSE_FORMATS:
        raise where.error(f"{prefix}format", f"must be one of {', '.join(POSE_FORMATS)}, got {f!r}")
    if "file" not in src and "files" not in src and not from_pairs:
        raise where.error(f"{prefix}files", "is required (a pattern with {i}, or a list), or 'file' for one file")
    _unit(src, where, prefix, "m" if f in _METRE_FORMATS else None)
    t = _get(src, "transform", where, prefix, str)
    if t not in transforms:
        raise where.error(
            f"{prefix}transform", f"must be {' or '.join(transforms)} (which transform the files hold), got {t!r}"
        )
    if f == "csv_position_quaternion" and src.get("quaternion_order") not in ("wxyz", "xyzw"):
        raise where.error(
            f"{prefix}quaternion_order",
            f"is required for CSV poses: 'wxyz' or 'xyzw', got {src.get('quaternion_order')!r}",
        )


# ============================================================================================ loading
def load_dataset(folder: Any, *, progress: ProgressCallback | None = None) -> Dataset:
    """Load a data set: its manifest, robot poses, camera, target, and the detections in its images.

    Parameters
    ----------
    folder : str or os.PathLike
        The data set folder (with ``graphcal.yaml``/``graphcal.json``, or a recognised layout), or the manifest
        file itself.
    progress : callable(index, count, name), optional
        Called after each image's detection with its 0-based index, the number of images and its name.

    Returns
    -------
    Dataset

    Raises
    ------
    FileFormatError
        A manifest or data file that is missing or does not parse (naming the file and line).
    InputError
        A folder that is empty or not recognised, a manifest key that is missing or wrong, pose and image
        counts that differ, time series that need time alignment.
    """
    path = Path(folder)
    manifest_path = None
    if path.is_file():
        manifest_path, path = path, path.parent
    elif path.is_dir():
        for name in MANIFEST_NAMES:
            if (path / name).is_file():
                manifest_path = path / name
                break
    else:
        raise InputError("folder", f"{path} does not exist")
    if manifest_path is not None:
        manifest = check_manifest(read_manifest(manifest_path), manifest_path)
        root = (manifest_path.parent / manifest["root"]) if manifest.get("root") else manifest_path.parent
    else:
        manifest = check_manifest(recognise(path))
        root = Path(manifest["root"]) if manifest.get("root") else path
    return _load(manifest, root.resolve(), _Where(manifest_path), progress)


def _load(m: dict, root: Path, where: _Where, progress) -> Dataset:
    name = m.get("name") or root.name
    setup = m["setup"]
    image_names, pose_files, target_files = _pairing(m, root, where)
    base_H_tool, t_robot = _read_poses(m["robot_poses"], pose_files, root, where, "robot_poses.")
    if m["robot_poses"]["transform"] == "tool_H_base":
        base_H_tool = np.array([invert(h) for h in base_H_tool])
    count = len(base_H_tool)
    start = _named_poses(m.get("start"), root, where, "start.", setup, to_unknowns=True)
    reference = _named_poses(m.get("reference"), root, where, "reference.", setup, to_unknowns=False)
    if "target_poses" in m:
        tp = m["target_poses"]
        cam_H_target, t_target = _read_poses(tp, target_files, root, where, "target_poses.")
        if tp["transform"] == "target_H_cam":
            cam_H_target = np.array([invert(h) for h in cam_H_target])
        _pair_streams(base_H_tool, t_robot, cam_H_target, t_target, where)
        observations = [PoseObservation(c) for c in cam_H_target]
        return Dataset(
            name, root, setup, None, None, [""] * len(observations), base_H_tool, observations, [], start, m, reference
        )
    if image_names is None:
        raise where.error("images", "is required")
    if len(image_names) != count:
        raise where.error(
            "images", f"lists {len(image_names)} images but there are {count} robot poses (one each, in pairing order)"
        )
    camera = _camera(m["camera"], root, where, image_names)
    target = make_target(m["target"], root, where)
    observations, failures = _detect_all(image_names, root, camera, target, progress)
    return Dataset(
        name, root, setup, camera, target, list(image_names), base_H_tool, observations, failures, start, m, reference
    )


def _expand(spec: Any, indices: list | None, where: _Where, key: str) -> list[str]:
    if isinstance(spec, list):
        if not all(isinstance(s, str) for s in spec):
            raise where.error(key, "must be a list of paths")
        return list(spec)
    if isinstance(spec, str):
        if "{i}" not in spec:
            raise where.error(key, f"must be a list of paths or a pattern with {{i}}, got {spec!r}")
        if indices is None:
            raise where.error("indices", f"is needed to expand {key} {spec!r}")
        return [spec.format(i=i) for i in indices]
    raise where.error(key, f"must be a list of paths or a pattern with {{i}}, got {spec!r}")


def _discover_indices(pattern: str, root: Path) -> list:
    """The values of {i} for which ``pattern`` names an existing file, sorted numerically."""
    head, _, tail = pattern.partition("{i}")
    regex = re.compile(re.escape(head) + r"(\d+)" + re.escape(tail) + r"$")
    found = []
    base = root / Path(pattern).parent
    if "{i}" not in str(Path(pattern).parent) and base.is_dir():
        for f in base.iterdir():
            rel = f.relative_to(root).as_posix()
            mm = regex.match(rel)
            if mm:
                found.append(int(mm.group(1)))
    return sorted(found)


def _pairing(m: dict, root: Path, where: _Where):
    """(image names or None, robot pose files or None, target pose files or None) in pairing order."""
    rp, tp = m["robot_poses"], m.get("target_poses")
    pairs = m.get("pairs")
    if pairs is not None:
        if isinstance(pairs, dict):
            if pairs.get("format") != "rct_cal_data" or not isinstance(pairs.get("file"), str):
                raise where.error("pairs", "must be a list of {image, pose} or {format: rct_cal_data, file: ...}")
            entries = fmt.read_rct_cal_data(root / pairs["file"])
        elif isinstance(pairs, list):
            entries = []
            for k, e in enumerate(pairs):
                if not isinstance(e, dict) or not isinstance(e.get("image"), str) or not isinstance(e.get("pose"), str):
                    raise where.error(f"pairs[{k}]", "must be {image: path, pose: path}")
                entries.append((e["image"], e["pose"]))
        else:
            raise where.error("pairs", "must be a list of {image, pose} or {format: rct_cal_data, file: ...}")
        return [e[0] for e in entries], [e[1] for e in entries], None
    indices = m.get("indices")
    if indices is None:
        for src in (rp, tp):
            if src is not None and isinstance(src.get("files"), str):
                indices = _discover_indices(src["files"], root)
                if not indices:
                    raise FileFormatError(root / src["files"], "no file matches this pattern")
                break
    images = _expand(m["images"], indices, where, "images") if "images" in m else None
    pose_files = _expand(rp["files"], indices, where, "robot_poses.files") if "files" in rp else None
    target_files = (
        _expand(tp["files"], indices, where, "target_poses.files") if tp is not None and "files" in tp else None
    )
    return images, pose_files, target_files


def _read_poses(src: dict, files: list | None, root: Path, where: _Where, prefix: str) -> tuple[np.ndarray, Any]:
    """(poses (M, 4, 4) in metres as the files hold them, time stamps (M,) or None)."""
    f = src["format"]
    unit = _unit(src, where, prefix, "m" if f in _METRE_FORMATS else None)
    scale = UNITS[unit]
    if files is None and "file" not in src:
        raise where.error(f"{prefix}files", "is required")
    if files is not None:
        if f in _SINGLE_FILE_FORMATS:
            raise where.error(f"{prefix}file", f"format {f} keeps all poses in one file: give 'file', not 'files'")
        out = [_read_one_pose(f, src, root / name, scale, unit, where, prefix) for name in files]
        if not out:
            raise where.error(f"{prefix}files", "lists no files")
        return np.array(out), None
    path = root / src["file"]
    if f == "json_4x4":
        arr = fmt.read_json_matrices(path, unit=unit)
        if arr.ndim == 4:
            sel = src.get("select")
            if not isinstance(sel, int) or not 0 <= sel < arr.shape[1]:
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
        return fmt.opencv_transforms(path, pattern, unit=unit), None
    if f == "tabb_4x4":
        return fmt.read_tabb_robot_poses(path, unit=unit), None
    if f == "tabb_cali":
        return fmt.read_tabb_camera_poses(path, unit=unit)[3], None
    if f == "csv_position_quaternion":
        times, poses = fmt.read_pose_csv(
            path, unit=unit, quaternion_order=src["quaternion_order"], time_column=bool(src.get("time_column", True))
        )
        return poses, times
    raise where.error(f"{prefix}file", f"format {f} holds one pose per file: give 'files'")


def _read_one_pose(f: str, src: dict, path: Path, scale: float, unit: str, where: _Where, prefix: str) -> np.ndarray:
    if f == "visp_pose_vector":
        h = fmt.read_visp_pose_vector(path)
        h[:3, 3] *= scale
        return h
    if f == "rct_yaml":
        h = fmt.read_rct_pose(path)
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
        arr = fmt.read_json_matrices(path, unit=unit)
        if arr.shape != (4, 4):
            raise FileFormatError(path, f"must hold one 4x4 matrix, got shape {arr.shape}")
        return arr
    if f == "opencv_yaml":
        name = src.get("matrix")
        if not isinstance(name, str):
            raise where.error(f"{prefix}matrix", "is required: the node name of the 4x4 matrix in each file")
        nodes = fmt.read_opencv_matrices(path)
        if name not in nodes:
            raise FileFormatError(path, f"has no node {name!r}")
        return fmt._matrix4(path, nodes[name], scale, name)
    raise where.error(f"{prefix}format", f"{f} is not a one-pose-per-file format")


def _pair_streams(base_H_tool, t_robot, cam_H_target, t_target, where) -> None:
    """Pose pairs: equal counts; time-stamped streams only when their stamps agree (no interpolation)."""
    if t_robot is not None or t_target is not None:
        if (
            t_robot is None
            or t_target is None
            or len(t_robot) != len(t_target)
            or np.max(np.abs(t_robot - t_target)) > 1e-3
        ):

            def span(t):
                return (
                    "untimed"
                    if t is None
                    else f"{len(t)} poses at {len(t) / max(t[-1] - t[0], 1e-9):.3g} Hz, t = {t[0]:.2f} ... "
                    f"{t[-1]:.2f} s"
                )

            raise InputError(
                "target_poses",
                f"the robot stream ({span(t_robot)}) and the target stream ({span(t_target)}) are not synchronised: "
                "their time stamps differ, so the poses cannot be paired one to one. These time series need time "
                "alignment first (estimate the time offset between the streams and interpolate one at the other's "
                "stamps, as ETH's hand_eye_calibration does in compute_aligned_poses.py); graphcal does not align "
                "time series. Write the aligned pairs as two files with equal time stamps (or as json_4x4) and load "
                "those",
            )
    if len(base_H_tool) != len(cam_H_target):
        raise where.error(
            "target_poses", f"gives {len(cam_H_target)} poses but there are {len(base_H_tool)} robot poses"
        )


# ============================================================================================ camera
def _camera(spec: dict, root: Path, where: _Where, image_names: list) -> CameraModel:
    f = spec["format"]
    model = spec.get("model", "pinhole")
    if f == "halcon_dat":
        from graphcal.io.camera_files import read_halcon_cam_par_file

        path = root / _get(spec, "file", where, "camera.", str)
        try:
            cam = camera_from_halcon(read_halcon_cam_par_file(path))
        except FileFormatError:
            raise
        except InputError as exc:
            raise FileFormatError(path, str(exc)) from None
        if model != "pinhole":
            raise where.error("camera.model", "a HALCON camera file is used with its own model (leave 'model' out)")
        return cam
    if f == "visp_xml":
        cam = fmt.read_visp_camera_xml(
            root / _get(spec, "file", where, "camera.", str),
            camera_name=spec.get("camera_name"),
            projection=spec.get("projection"),
        )
        K, dist, w, h = cam.K, cam.dist, cam.width, cam.height
    elif f == "rct_intrinsics":
        K = fmt.read_rct_intrinsics(root / _get(spec, "file", where, "camera.", str))
        dist = [0.0] * 5
        w, h = _image_size(spec, root, where, image_names)
    elif f == "opencv_yaml":
        path = root / _get(spec, "file", where, "camera.", str)
        nodes = fmt.read_opencv_matrices(path)
        kname, dname = spec.get("K", "camera_matrix"), spec.get("dist", "distortion_coefficients")
        if kname not in nodes:
            raise FileFormatError(path, f"has no node {kname!r} (the 3x3 camera matrix)")
        K = np.asarray(nodes[kname], dtype=float)
        dist = np.ravel(nodes.get(dname, np.zeros(5)))
        if "image_width" in nodes and "image_height" in nodes:
            w, h = int(nodes["image_width"]), int(nodes["image_height"])
        else:
            w, h = _image_size(spec, root, where, image_names)
    else:  # inline
        K = _get(spec, "K", where, "camera.", list)
        dist = spec.get("dist", [0.0] * 5)
        w, h = _image_size(spec, root, where, image_names)
    try:
        if model == "pinhole":
            return PinholeCamera(K, dist, w, h)
        cam, _ = camera_from_opencv(K, dist, w, h, model=model)
        return cam
    except InputError as exc:
        raise where.error("camera", str(exc)) from None


def _image_size(spec: dict, root: Path, where: _Where, image_names: list) -> tuple[int, int]:
    if "width" in spec and "height" in spec:
        return int(spec["width"]), int(spec["height"])
    import cv2

    for name in image_names:
        p = root / name
        if p.is_file():
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            if img is not None:
                return int(img.shape[1]), int(img.shape[0])
    raise where.error("camera.width", "and camera.height are required (no image could be read to take them from)")


# ============================================================================================ target
def make_target(spec: Mapping, root: Path | None = None, where: _Where | None = None):
    """A calibration object from a manifest's ``target`` entry (lengths converted to metres).

    Kinds (:data:`TARGET_KINDS`): chessboard, halcon_caltab, asymmetric_circle_grid, modified_circle_grid,
    charuco, apriltag.
    """
    where = where or _Where(None)
    spec = dict(spec)
    kind = spec.pop("kind", None)
    if kind not in TARGET_KINDS:
        raise where.error("target.kind", f"must be one of {', '.join(TARGET_KINDS)}, got {kind!r}")
    scale = 1.0
    if not (kind == "halcon_caltab" and "file" in spec):
        scale = UNITS[_unit(spec, where, "target.")]
    spec.pop("unit", None)
    for k in _TARGET_LENGTHS:
        if k in spec and spec[k] is not None:
            if isinstance(spec[k], bool) or not isinstance(spec[k], (int, float)):
                raise where.error(f"target.{k}", f"must be a length, got {spec[k]!r}")
            spec[k] = float(spec[k]) * scale

    def need(*keys):
        missing = [k for k in keys if k not in spec]
        if missing:
            raise where.error(f"target.{missing[0]}", f"is required for a {kind} ({TARGET_KINDS[kind]})")
        return [spec[k] for k in keys]

    try:
        if kind == "chessboard":
            from graphcal.plates.chessboard import Chessboard

            cols, rows, square = need("cols", "rows", "square")
            return Chessboard(cols, rows, square)
        if kind == "halcon_caltab":
            from graphcal.plates.halcon_caltab import HalconCaltab

            if "file" in spec:
                return HalconCaltab.from_descr((root or Path(".")) / spec["file"])
            x_num, y_num, mark_dist, ratio = need("x_num", "y_num", "mark_dist", "diameter_ratio")
            return HalconCaltab(x_num, y_num, mark_dist, ratio)
        if kind == "asymmetric_circle_grid":
            from graphcal.plates.circle_grid import AsymmetricCircleGrid

            return AsymmetricCircleGrid(*need("cols", "rows", "spacing", "diameter"))
        if kind == "modified_circle_grid":
            from graphcal.plates.circle_grid import SymmetricCircleGrid

            rows, cols, spacing, diameter, big = need("rows", "cols", "spacing", "diameter", "big_dot_diameter")
            return SymmetricCircleGrid(rows, cols, spacing, diameter, big_dot_diameter=big)
        if kind == "charuco":
            from graphcal.plates.charuco import CharucoBoard

            sx, sy, square, marker = need("squares_x", "squares_y", "square", "marker")
            return CharucoBoard(
                sx, sy, square, marker, spec.get("dictionary", "DICT_6X6_250"), legacy=bool(spec.get("legacy", False))
            )
        if kind == "apriltag":
            try:
                from graphcal.plates.apriltag import AprilTag
            except ImportError:
                raise where.error(
                    "target.kind", "'apriltag' targets are not available in this graphcal version"
                ) from None
            family, tag_id, size = need("family", "id", "size")
            return AprilTag(tag_id, size, str(family))
    except FileFormatError:
        raise
    except InputError as exc:
        raise where.error("target", str(exc)) from None
    raise where.error("target.kind", f"{kind!r} is not supported")  # pragma: no cover


# ============================================================================================ detection
def _detect_all(image_names: list, root: Path, camera: CameraModel, target, progress):
    import cv2

    observations: list = []
    failures: list = []
    count = len(image_names)
    for i, name in enumerate(image_names):
        path = root / name
        obs, reason = None, None
        if not path.is_file():
            reason = "image file not found"
        else:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                reason = "cannot be read as an image"
            else:
                try:
                    obs = target.detect(img, camera)
                except GraphcalError as exc:
                    reason = f"detection failed: {exc}"
                else:
                    if obs is None:
                        reason = f"{target.name} not found"
        observations.append(obs)
        if obs is None:
            failures.append((i, name, reason))
        if progress is not None:
            progress(i, count, name)
    return observations, failures


# ============================================================================================ named poses
def _pose_spec(spec: Any, root: Path, where: _Where, key: str) -> np.ndarray:
    if not isinstance(spec, dict):
        raise where.error(
            key,
            "must be {matrix, unit}, {translation, quaternion, quaternion_order, unit}, "
            "{translation, rotation_vector, unit} or {format, file[, key]}",
        )
    if "format" in spec:
        f, file = spec["format"], root / _get(spec, "file", where, f"{key}.", str)
        if f == "rct_pose_guesses":
            guesses = fmt.read_rct_pose_guesses(file)
            k = _get(spec, "key", where, f"{key}.", str)
            if k not in guesses:
                raise FileFormatError(file, f"has no guess {k!r} (it has {sorted(guesses)})")
            return guesses[k]
        if f == "opencv_yaml":
            nodes = fmt.read_opencv_matrices(file)
            k = _get(spec, "key", where, f"{key}.", str)
            if k not in nodes:
                raise FileFormatError(file, f"has no node {k!r}")
            return fmt._matrix4(file, nodes[k], UNITS[_unit(spec, where, f"{key}.")], k)
        if f in ("visp_pose_vector", "rct_yaml", "halcon_pose", "json_4x4"):
            unit = _unit(spec, where, f"{key}.", "m" if f in _METRE_FORMATS else None)
            return _read_one_pose(f, spec, file, UNITS[unit], unit, where, f"{key}.")
        raise where.error(
            f"{key}.format",
            f"must be rct_pose_guesses, opencv_yaml, visp_pose_vector, rct_yaml, halcon_pose or json_4x4, got {f!r}",
        )
    unit = _unit(spec, where, f"{key}.")
    try:
        if "matrix" in spec:
            h = np.array(spec["matrix"], dtype=float)
            h = as_transform(h, key) if h.shape == (4, 4) else None
            if h is None:
                raise where.error(f"{key}.matrix", "must be a 4x4 matrix")
            h[:3, 3] *= UNITS[unit]
            return h
        t = _get(spec, "translation", where, f"{key}.", list)
        if "quaternion" in spec:
            return from_position_quaternion(
                t, spec["quaternion"], order=_get(spec, "quaternion_order", where, f"{key}.", str), unit=unit
            )
        if "rotation_vector" in spec:
            return from_rotation_vector(t, spec["rotation_vector"], unit=unit)
    except FileFormatError:
        raise
    except InputError as exc:
        if str(exc).startswith("manifest ") or where.path is not None and isinstance(exc, FileFormatError):
            raise
        raise where.error(key, str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise where.error(key, f"must hold numbers ({exc})") from None
    raise where.error(key, "needs 'matrix', or 'translation' with 'quaternion' or 'rotation_vector'")


def _inverse_name(name: str) -> str | None:
    a, sep, b = name.partition("_H_")
    return f"{b}_H_{a}" if sep and a and b else None


def _named_poses(spec: Any, root: Path, where: _Where, prefix: str, setup: str, to_unknowns: bool) -> dict | None:
    if not spec:
        return None
    out = {}
    names = unknown_names(setup)
    for name, value in spec.items():
        if name in ("source", "notes"):
            continue
        h = _pose_spec(value, root, where, f"{prefix}{name}")
        if to_unknowns:
            if name in names:
                out[name] = h
            elif _inverse_name(name) in names:
                out[_inverse_name(name)] = invert(h)
            else:
                raise where.error(
                    f"{prefix}{name}",
                    f"a {setup}-camera problem's unknowns are {names[0]} and {names[1]} (or their inverses)",
                )
        else:
            out[name] = h
    return out or None


def reference_errors(poses: Mapping, reference: Mapping | None) -> dict:
    """Distance of calibrated poses from a reference, per reference name: (rotation deg, translation m).

    ``poses`` are by name (a :class:`graphcal.Result`'s ``poses``); a reference named by the inverse of a pose
    (``tool_H_cam`` for ``cam_H_tool``) is compared with the inverted pose. Names with no counterpart are
    skipped.
    """
    out = {}
    for name, ref in (reference or {}).items():
        if name in poses:
            h = np.asarray(poses[name])
        elif _inverse_name(name) in poses:
            h = invert(poses[_inverse_name(name)])
        else:
            continue
        out[name] = (math.degrees(rotation_angle(h, ref)), float(np.linalg.norm(h[:3, 3] - np.asarray(ref)[:3, 3])))
    return out


# ============================================================================================ writing
def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_manifest(dataset_or_dict: Any, path: Any, *, overwrite: bool = False) -> Path:
    """Write a manifest (a Dataset's, or a dict) as YAML, or JSON when ``path`` ends in ``.json``.

    When a Dataset's manifest is written outside its folder, a ``root`` entry pointing at the data set's
    folder keeps the relative paths valid. The write is atomic (a temporary file, then ``os.replace``).

    Parameters
    ----------
    dataset_or_dict : Dataset or dict
    path : str or os.PathLike
        Target file (its folder must exist), e.g. ``folder / 'graphcal.yaml'``.
    overwrite : bool
        False (default): an existing file is never replaced (InputError).

    Returns
    -------
    pathlib.Path
    """
    target = Path(path)
    if isinstance(dataset_or_dict, Dataset):
        manifest = dict(dataset_or_dict.manifest)
        if target.parent.resolve() != dataset_or_dict.folder.resolve():
            manifest["root"] = str(dataset_or_dict.folder.resolve())
        elif "root" in manifest:
            manifest.pop("root")
    elif isinstance(dataset_or_dict, Mapping):
        manifest = dict(dataset_or_dict)
    else:
        raise InputError("dataset_or_dict", f"must be a Dataset or a dict, got {type(dataset_or_dict).__name__}")
    check_manifest(manifest)
    manifest["graphcal_dataset"] = SCHEMA_VERSION
    order = list(MANIFEST_SCHEMA)
    plain = _plain({k: manifest[k] for k in sorted(manifest, key=order.index)})
    if target.suffix.lower() == ".json":
        text = json.dumps(plain, indent=2) + "\n"
    else:
        text = "# graphcal data-set manifest (docs/datasets.md)\n" + yaml.safe_dump(
            plain, sort_keys=False, default_flow_style=None, width=110
        )
    return write_atomic(target, text, overwrite=overwrite)


# ============================================================================================ recognition
def recognise(folder: Any) -> dict:
    """The manifest of a folder without one, when its layout is one graphcal knows.

    Layouts: Robot Cal Tools (``cal_data.yaml``, ``target.yaml``, ``camera_intr*.yaml``, ``pose_guesses.yaml``);
    ViSP hand-eye tutorials/apps (``pose_fPe_*.yaml`` or ``*_pose_rPe_*.yaml`` with images and a camera XML, or
    with ``pose_cPo_*.yaml``); Tabb and Ahmad Yousef (``cali.txt``, ``robot_cali.txt``); MoveIt calibration
    (``pose_samples.json``); handeye_calib_camodocal (``TransformPairsInput.yml``); ETH hand_eye_calibration
    (two CSV streams). Facts the files do not hold (the setup where the layout is ambiguous, a square size
    given only in the data set's documentation) come from the folder's name, or from :data:`KNOWN_SETS` for
    the published sets in ``../shared/data`` (transcribed from their SOURCE.md).

    Raises
    ------
    InputError
        An empty folder, or a layout graphcal does not recognise (write a manifest, docs/datasets.md).
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError("folder", f"{root} is not a folder")
    names = {p.name for p in root.iterdir()}
    if not names:
        raise InputError("folder", f"{root} is empty: no manifest (graphcal.yaml), images or pose files")
    known = KNOWN_SETS.get(root.name, {})
    if "cal_data.yaml" in names and "target.yaml" in names:
        m = _recognise_rct(root, names, known)
    elif any(_VISP_ROBOT.match(n) for n in names):
        m = _recognise_visp(root, names, known)
    elif {"cali.txt", "robot_cali.txt"} <= names:
        m = _recognise_tabb(root, known)
    elif "pose_samples.json" in names:
        m = _recognise_moveit(root, known)
    elif "TransformPairsInput.yml" in names:
        m = _recognise_camodocal(root, names, known)
    elif sum(n.endswith(".csv") for n in names) == 2:
        m = _recognise_ethz(root, names, known)
    else:
        raise InputError(
            "folder",
            f"{root} has no manifest (graphcal.yaml) and its files ({', '.join(sorted(names)[:8])}"
            f"{', ...' if len(names) > 8 else ''}) are not a layout graphcal recognises; write a graphcal.yaml "
            "naming the setup, robot poses, camera, target and images (docs/datasets.md)",
        )
    m.setdefault("name", root.name)
    if "reference" in known:
        m["reference"] = known["reference"]
    m["notes"] = (
        [f"recognised layout: {m.pop('_layout')} (no graphcal.yaml in the folder)"]
        + m.get("notes", [])
        + known.get("notes", [])
    )
    return m


def _setup_from_name(root: Path, known: dict, layout: str) -> str:
    if "setup" in known:
        return known["setup"]
    low = root.name.lower().replace("-", "_")
    if "eye_to_hand" in low or "static_camera" in low or "stationary" in low:
        return "stationary"
    if "eye_in_hand" in low or "on_wrist" in low or "moving" in low:
        return "moving"
    raise InputError(
        "folder",
        f"{root}: a {layout} folder does not say whether the camera moves with the robot (eye-in-hand) or stands "
        "still (eye-to-hand); write a graphcal.yaml with 'setup: moving' or 'setup: stationary' (docs/datasets.md)",
    )


_VISP_ROBOT = re.compile(r"^(?:(.*_))?pose_[fr]Pe_(\d+)\.yaml$")


def _recognise_visp(root: Path, names: set, known: dict) -> dict:
    robot = sorted((n for n in names if _VISP_ROBOT.match(n)), key=lambda n: int(_VISP_ROBOT.match(n).group(2)))
    mm = _VISP_ROBOT.match(robot[0])
    prefix = mm.group(1) or ""
    frame = "fPe" if "fPe" in robot[0] else "rPe"
    indices = [int(_VISP_ROBOT.match(n).group(2)) for n in robot if (_VISP_ROBOT.match(n).group(1) or "") == prefix]
    m: dict = {
        "_layout": "ViSP hand-eye calibration (vpPoseVector YAML: fMe/rMe = base <- tool)",
        "indices": indices,
        "robot_poses": {
            "format": "visp_pose_vector",
            "files": f"{prefix}pose_{frame}_{{i}}.yaml",
            "unit": "m",
            "transform": "base_H_tool",
        },
    }
    images = [f"{prefix}image-{i}.png" for i in indices]
    has_images = any(n in names for n in images)
    cpo = [f"{prefix}pose_cPo_{i}.yaml" for i in indices]
    if not has_images and all(n in names for n in cpo):
        try:
            m["setup"] = _setup_from_name(root, known, "ViSP pose-pair")
        except InputError:
            m["setup"] = "moving"
            m["notes"] = ["setup 'moving': ViSP's tutorial-hand-eye-calibration (fPe + cPo pairs) is eye-in-hand"]
        m["target_poses"] = {
            "format": "visp_pose_vector",
            "files": f"{prefix}pose_cPo_{{i}}.yaml",
            "unit": "m",
            "transform": "cam_H_target",
        }
        return m
    if not has_images:
        raise InputError("folder", f"{root}: ViSP robot poses without images ({prefix}image-N.png) or cPo poses")
    m["setup"] = _setup_from_name(root, known, "ViSP")
    m["images"] = f"{prefix}image-{{i}}.png"
    xml = [n for n in sorted(names) if n.endswith(".xml") and "camera" in n]
    if not xml:
        raise InputError("folder", f"{root}: ViSP images without a camera XML file")
    m["camera"] = known.get("camera", {"format": "visp_xml", "file": xml[0]})
    if "target" in known:
        m["target"] = dict(known["target"])
    else:
        notes = [n for n in ("chessboard-data.txt", "apriltag-data.txt") if n in names]
        if not notes:
            raise InputError(
                "folder",
                f"{root}: the target is not described (no chessboard-data.txt or apriltag-data.txt); write a "
                "graphcal.yaml with a target",
            )
        info = fmt.read_visp_pattern_text(root / notes[0])
        if info["kind"] == "apriltag":
            raise InputError(
                "folder",
                f"{root}: {notes[0]} does not give the tag id; write a graphcal.yaml with target: "
                f"{{kind: apriltag, family: 36h11, id: ..., size: {info['size']}, unit: m}}",
            )
        m["target"] = {
            "kind": "chessboard",
            "cols": info["cols"],
            "rows": info["rows"],
            "square": info["square"],
            "unit": "m",
        }
    return m


def _recognise_rct(root: Path, names: set, known: dict) -> dict:
    m: dict = {"_layout": "Robot Cal Tools (cal_data.yaml, poses as xyz + quaternion xyzw = base <- wrist)"}
    guesses = fmt.read_rct_pose_guesses(root / "pose_guesses.yaml") if "pose_guesses.yaml" in names else {}
    if "setup" in known:
        m["setup"] = known["setup"]
    elif "wrist_to_camera_guess" in guesses:
        m["setup"] = "moving"
    elif "base_to_camera_guess" in guesses:
        m["setup"] = "stationary"
    else:
        m["setup"] = _setup_from_name(root, known, "Robot Cal Tools")
    m["pairs"] = {"format": "rct_cal_data", "file": "cal_data.yaml"}
    m["robot_poses"] = {"format": "rct_yaml", "unit": "m", "transform": "base_H_tool"}
    if "camera" in known:
        m["camera"] = dict(known["camera"])
    else:
        cam = "camera_intr_calibrated.yaml" if "camera_intr_calibrated.yaml" in names else "camera_intr.yaml"
        m["camera"] = {"format": "rct_intrinsics", "file": cam}
    tf = fmt.read_rct_target(root / "target.yaml")
    kind = str(tf["type"])
    if "ModifiedCircleGrid" in kind:
        extra = known.get("target", {})
        m["target"] = {
            "kind": "modified_circle_grid",
            "rows": tf.get("rows"),
            "cols": tf.get("cols"),
            "spacing": tf.get("spacing"),
            "diameter": extra.get("diameter", 0.010),
            "big_dot_diameter": extra.get("big_dot_diameter", 0.020),
            "unit": "m",
        }
    elif "Charuco" in kind:
        m["target"] = {
            "kind": "charuco",
            "squares_x": tf.get("cols"),
            "squares_y": tf.get("rows"),
            "square": tf.get("chessboard_dim"),
            "marker": tf.get("aruco_marker_dim"),
            "dictionary": tf.get("dictionary", 10),
            "unit": "m",
        }
    else:
        raise InputError(
            "folder", f"{root}: RCT target finder {kind!r} is not supported; write a graphcal.yaml with a target"
        )
    start = {}
    # The camera guesses do not depend on the target frame; the target guesses do (see notes).
    for key, name in (("wrist_to_camera_guess", "tool_H_cam"), ("base_to_camera_guess", "base_H_cam")):
        if key in guesses:
            start[name] = {"format": "rct_pose_guesses", "file": "pose_guesses.yaml", "key": key}
    for key, name in known.get("target_guesses", {}).items():
        start[name] = {"format": "rct_pose_guesses", "file": "pose_guesses.yaml", "key": key}
    if start:
        m["start"] = start
    return m


def _recognise_tabb(root: Path, known: dict) -> dict:
    return {
        "_layout": "Tabb and Ahmad Yousef robot-world hand-eye (cali.txt: cam <- target; robot_cali.txt: gripper <- "
        "base; mm)",
        "setup": known.get("setup", "moving"),
        "robot_poses": {"format": "tabb_4x4", "file": "robot_cali.txt", "unit": "mm", "transform": "tool_H_base"},
        "target_poses": {"format": "tabb_cali", "file": "cali.txt", "unit": "mm", "transform": "cam_H_target"},
        "notes": ["setup 'moving': Tabb's camera rides on the gripper (A X = Z B with B = gripper <- base)"],
    }


def _recognise_moveit(root: Path, known: dict) -> dict:
    return {
        "_layout": "MoveIt calibration pose samples ([eef_wrt_world, obj_wrt_sensor] 4x4 JSON, m)",
        "setup": _setup_from_name(root, known, "MoveIt calibration"),
        "robot_poses": {
            "format": "json_4x4",
            "file": "pose_samples.json",
            "select": 0,
            "unit": "m",
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "json_4x4",
            "file": "pose_samples.json",
            "select": 1,
            "unit": "m",
            "transform": "cam_H_target",
        },
    }


def _recognise_camodocal(root: Path, names: set, known: dict) -> dict:
    m = {
        "_layout": "handeye_calib_camodocal (OpenCV YAML T1_i = base <- ee, T2_i = camera <- marker, m)",
        "setup": _setup_from_name(root, known, "camodocal"),
        "robot_poses": {
            "format": "opencv_yaml",
            "file": "TransformPairsInput.yml",
            "matrix": "T1_{i}",
            "unit": "m",
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "opencv_yaml",
            "file": "TransformPairsInput.yml",
            "matrix": "T2_{i}",
            "unit": "m",
            "transform": "cam_H_target",
        },
    }
    return m


def _recognise_ethz(root: Path, names: set, known: dict) -> dict:
    csvs = sorted(n for n in names if n.endswith(".csv"))
    robot = [n for n in csvs if "base_link" in n or "hand" in n]
    target = [n for n in csvs if n not in robot]
    if len(robot) != 1 or len(target) != 1:
        raise InputError("folder", f"{root}: two CSV streams, but which is the robot's ({csvs})? Write a graphcal.yaml")
    return {
        "_layout": "ETH hand_eye_calibration time series (CSV t, x, y, z, qx, qy, qz, qw; B_H = base <- hand, W_E = "
        "target <- camera)",
        "setup": known.get("setup", "moving"),
        "robot_poses": {
            "format": "csv_position_quaternion",
            "file": robot[0],
            "unit": "m",
            "quaternion_order": "xyzw",
            "time_column": True,
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "csv_position_quaternion",
            "file": target[0],
            "unit": "m",
            "quaternion_order": "xyzw",
            "time_column": True,
            "transform": "target_H_cam",
        },
    }


def _matrix(rows) -> dict:
    return {"matrix": rows, "unit": "m"}


#: Facts about the published data sets in ../shared/data that their files do not hold, transcribed from each
#: SOURCE.md (folder name -> manifest entries). Only used when a folder has no graphcal.yaml.
KNOWN_SETS: dict = {
    "visp_tutorial_eye_in_hand_2022": {
        "setup": "moving",
        "target": {"kind": "chessboard", "cols": 9, "rows": 6, "square": 0.0262, "unit": "m"},
        "reference": {
            "tool_H_cam": _matrix(
                [
                    [0.9997661247, -0.02056658567, 0.006686659472, -0.03609519439],
                    [0.02054910044, 0.9997852711, 0.002673221616, -0.05872368236],
                    [-0.006740202695, -0.002535191578, 0.9999740709, 0.03030957892],
                    [0, 0, 0, 1],
                ]
            ),
            "source": "ViSP tutorial-calibration-extrinsic.dox (commit b678d104), eMc computed by ViSP (pose-chain "
            "error)",
        },
        "notes": ["target: 9 x 6 inner corners, 0.0262 m squares (the tutorial text; no pattern file ships)"],
    },
    "visp_tutorial_poses_2018": {
        "setup": "moving",
        "reference": {
            "tool_H_cam": _matrix(
                [
                    [-0.005742676471, -0.9978489581, -0.06530297456, 0.05345567035],
                    [0.9993569641, -0.003415469108, -0.03569303616, -0.009516983454],
                    [0.03539321866, -0.06546595596, 0.9972269194, -0.04510223842],
                    [0, 0, 0, 1],
                ]
            ),
            "source": "ViSP tutorial-calibration-extrinsic.dox (commit 88ecd2e7), eMc of tutorial-hand-eye-calibration",
        },
    },
    "visp_franka_eye_in_hand_2025": {"setup": "moving"},
    "visp_franka_eye_to_hand_2025": {
        "setup": "stationary",
        "target": {"kind": "apriltag", "family": "36h11", "id": 10, "size": 0.048, "unit": "m"},
        "notes": [
            "camera: RealSense factory intrinsics of franka_camera.xml (no distortion); the tutorial's run used "
            "ViSP-calibrated ones with distortion (px 601.067, py 602.419, u0 321.392, v0 236.803, kud 0.0566370; "
            "SOURCE.md), not in the folder"
        ],
    },
    "rct_test_set_10x10_eye_in_hand": {
        "setup": "moving",
        "camera": {"format": "rct_intrinsics", "file": "camera_intr.yaml"},
        "target": {"diameter": 0.010, "big_dot_diameter": 0.020},
        "target_guesses": {"base_to_target_guess": "base_H_cal"},
        "notes": [
            "camera: the nominal intrinsics (camera_intr.yaml), as RCT's examples and the successor's unit test use",
            "target: dots 10 mm, big dot 20 mm (the printed sheet); frame as RCT's, so base_to_target_guess applies",
        ],
    },
    "rct_test_set_charuco_static_camera": {
        "setup": "stationary",
        "camera": {"format": "rct_intrinsics", "file": "camera_intr_calibrated.yaml"},
        "notes": [
            "camera: camera_intr_calibrated.yaml, as RCT's examples use",
            "images/2.png shows only 4 ChArUco corners: it is reported and left out",
            "wrist_to_target_guess is not used: RCT's ChArUco frame (older OpenCV) may differ from graphcal's",
        ],
    },
    "tabb_rwhe_dataset1": {"setup": "moving"},
    "moveit_calibration_eye_to_hand_poses": {"setup": "stationary"},
    "camodocal_example_eye_to_hand": {
        "setup": "stationary",
        "notes": [
            "T2 is camera_link <- ar_marker_0 (a ROS camera link, not necessarily the optical frame)",
            "CalibratedTransform.yml (camodocal's output) is not loaded as a reference: SOURCE.md keeps this set's "
            "reference outside the project",
        ],
    },
    "ethz_robot_arm_real_timeseries": {"setup": "moving"},
}
