"""Calibration results as a JSON file, and results folders that appear complete or not at all.

The result file (``result.json``, format ``graphcal-result`` version 1) holds everything a colleague needs
without graphcal: both calibrated poses as 4 x 4 matrices, as quaternion + translation and as HALCON pose tuples,
the covariance, the error histories, per-image residuals, warnings and the versions of the software that made it.
Lengths are metres and angles radians, except HALCON pose tuples and values whose key ends in ``_deg`` (degrees).
docs/cli.md lists every key.

Writes are atomic (a temporary file in the target folder, then ``os.replace``) and never replace an earlier
result unless ``force=True``. :func:`results_folder` does the same for a whole folder of results.

>>> from graphcal.synthetic import make_scene
>>> from graphcal import calibrate
>>> import tempfile, pathlib
>>> scene = make_scene("moving", num_images=6, seed=3)
>>> result = calibrate(scene.problem)
>>> path = write_result(result, pathlib.Path(tempfile.mkdtemp()) / "result.json")
>>> saved = read_result(path)
>>> bool(np.allclose(saved.poses["cam_H_tool"], result.cam_H_tool, atol=0))
True
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import FileFormatError, InputError
from graphcal.io.atomic import OutputExistsError, write_atomic
from graphcal.io.folders import check_results_folder, results_folder
from graphcal.io.json_text import dumps_indented
from graphcal.io.limits import read_limited
from graphcal.pose import invert, matrix_to_halcon_pose, rotation_to_quaternion_wxyz
from graphcal.readable_sigmas import readable_sigmas

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "ResultFile",
    "result_document",
    "pose_record",
    "write_result",
    "read_result",
    "write_json_atomic",
    "results_folder",
    "check_results_folder",
    "OutputExistsError",
    "software_versions",
]

FORMAT = "graphcal-result"
# 2: the covariance may have more than 12 rows (refined camera parameters), model, error_budget,
# pixel_covariance and cross_check.
FORMAT_VERSION = 2

# What each pose name means, for readers of the file.
_MEANING = {
    "cam_H_tool": "maps tool (flange) coordinates into the camera frame: p_cam = cam_H_tool @ p_tool",
    "tool_H_cam": "the camera's pose in the tool frame: p_tool = tool_H_cam @ p_cam",
    "base_H_cal": "the plate's pose in the robot base frame: p_base = base_H_cal @ p_cal",
    "cam_H_base": "maps robot base coordinates into the camera frame: p_cam = cam_H_base @ p_base",
    "base_H_cam": "the camera's pose in the robot base frame: p_base = base_H_cam @ p_cam",
    "tool_H_cal": "the plate's pose in the tool frame: p_tool = tool_H_cal @ p_cal",
}
# HALCON's names of the operator's outputs for each pose (hand_eye_calibration / calibrate_hand_eye).
_HALCON_NAME = {
    "cam_H_tool": "CamFinalPose (ToolInCamPose)",
    "base_H_cal": "BaseFinalPose (CalObjInBasePose)",
    "cam_H_base": "CamFinalPose (BaseInCamPose)",
    "tool_H_cal": "BaseFinalPose (CalObjInToolPose)",
}


def software_versions() -> dict:
    """Versions of graphcal, gtsam, numpy, scipy, OpenCV and Python, as strings (the packages a result depends on;
    matplotlib draws nothing of it since the report's figures are SVG)."""
    from graphcal._version import __version__

    versions = {"graphcal": __version__, "python": platform.python_version()}
    for module in ("gtsam", "numpy", "scipy", "cv2"):
        key = "opencv" if module == "cv2" else module
        if module in _BY_METADATA and module not in sys.modules:
            # Not imported by this run (`calibrate --no-report`): its installed version, without the import's cost.
            version = installed_version(module)
            if version is not None:
                versions[key] = version
                continue
        try:
            mod = __import__(module)
            versions[key] = str(getattr(mod, "__version__", "unknown"))
        except Exception:  # noqa: BLE001 - a missing optional module is not an error here
            versions[module] = "not installed"
    return versions


# Modules whose distribution has the module's name and whose __version__ is the distribution's version.
_BY_METADATA = ("scipy",)


def installed_version(distribution: str) -> str | None:
    """The ``Version:`` of an installed distribution (``NAME-VERSION.dist-info/METADATA`` in a folder of
    ``sys.path``, the first as ``importlib.metadata`` finds it), or None when there is none or it cannot be read.

    Read directly: ``importlib.metadata`` costs about 20 ms to import (email, zipfile, csv) and to scan the
    path, a tenth of a `calibrate --no-report` run. Its other forms (egg-info, zipped paths) fall back to it.
    """
    prefix = distribution.lower().replace("-", "_") + "-"
    for entry in sys.path:
        try:
            with os.scandir(entry or ".") as found:
                names = [e.name for e in found if e.name.endswith(".dist-info") and e.name.lower().startswith(prefix)]
        except OSError:
            continue
        for name in names:
            try:
                with open(os.path.join(entry or ".", name, "METADATA"), encoding="utf-8") as f:
                    for line in f:
                        if line.startswith("Version:"):
                            return line.partition(":")[2].strip()
                        if not line.strip():
                            break  # the headers end at the first empty line
            except OSError:
                continue
    import importlib.metadata

    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def _finite_or_none(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _matrix(h: np.ndarray) -> list:
    return [[float(v) for v in row] for row in np.asarray(h, dtype=float)]


def pose_record(name: str, h: np.ndarray, halcon_type: int = 0) -> dict:
    """One pose in every form the file stores (metres; HALCON tuple angles in degrees).

    Keys: ``matrix`` (4 x 4, row-major), ``translation`` (3, m), ``quaternion_wxyz`` (scalar first, w >= 0),
    ``quaternion_xyzw`` (ROS/scipy order), ``halcon_pose`` (7 values ``[Tx, Ty, Tz, R1, R2, R3, type]``, m and
    deg), ``meaning`` (what the matrix maps).
    """
    h = np.asarray(h, dtype=float)
    q = rotation_to_quaternion_wxyz(h[:3, :3])
    record = {
        "matrix": _matrix(h),
        "translation": [float(v) for v in h[:3, 3]],
        "quaternion_wxyz": [float(v) for v in q],
        "quaternion_xyzw": [float(q[1]), float(q[2]), float(q[3]), float(q[0])],
        "halcon_pose": matrix_to_halcon_pose(h, halcon_type),
        "meaning": _MEANING.get(name, ""),
    }
    if name in _HALCON_NAME:
        record["halcon_output"] = _HALCON_NAME[name]
    return record


def _default_name(result, index: int) -> str:
    """The result's name of problem image ``index``, or ``image-<index>`` when its problem had none."""
    return result.image_names[index] if result.image_names is not None else f"image-{index}"


def result_document(
    result,
    *,
    image_names: Sequence[str] | None = None,
    base_H_tool: np.ndarray | None = None,
    dataset: Mapping | None = None,
    options: Mapping | None = None,
    extra_diagnostics: Sequence[Diagnostic] = (),
    files: Sequence[str] = (),
    cross_check=None,
    verdict: Mapping | None = None,
    frames: Mapping | None = None,
    time_offset: Mapping | None = None,
    refined_camera: Mapping | None = None,
    option_words: Mapping[str, str] | None = None,
) -> dict:
    """The JSON document of a :class:`graphcal.calibration.Result` (plain Python types only).

    Parameters
    ----------
    result : graphcal.calibration.Result
    image_names : sequence of str, optional
        One name per image of the problem the result was computed from (default: ``result.image_names``, or
        ``image-<index>`` when the problem had no names).
    base_H_tool : (M, 4, 4) float, optional
        The problem's robot poses (stored per image).
    dataset : dict, optional
        What to record about the data set (``name``, ``folder``, failed images, ...); stored as given.
    options : dict, optional
        The calibration options used (stored as given; JSON types).
    extra_diagnostics : sequence of Diagnostic
        Diagnostics from outside the solver (the input check, failed detections), stored after the result's own
        (``warnings`` holds their messages, ``diagnostics`` the records with their codes).
    files : sequence of str
        The other files written beside the result (for readers and for :func:`results_folder`).
    cross_check : graphcal.validation.CrossCheck, optional
        The leave-one-image-out cross-check (stored as ``cross_check``; None when not given).
    verdict : dict, optional
        The run's verdict (``graphcal calibrate``: :meth:`graphcal.app.verdict.Verdict.as_dict`: status, the
        exit code, its meaning, the error-severity diagnostics); stored as given, None when not given.
    frames : dict, optional
        The tf frame names the exports use (:meth:`graphcal.io.frame_names.FrameNames.as_dict`: base, tool,
        camera, target); stored as given, None when not given (``graphcal export`` then uses the defaults).
    time_offset : dict, optional
        Stream data: the clocks' offset and the samples used (:meth:`graphcal.streams.TimeAlignment.as_dict`);
        stored as given, None when not given.
    refined_camera : dict, optional
        The refined camera's files and parameter changes (:func:`graphcal.app.refined_camera.camera_record`);
        stored as given, None when not given (the camera was held).
    option_words : mapping of str to str, optional
        How the reader spells the options a diagnostic suggests (``graphcal calibrate``: its flags,
        :data:`graphcal.report.summary.CLI_OPTION_WORDS`). Given, ``warnings`` holds the sentences with images
        named by ``image_names`` and options so, and each diagnostic record has that sentence as ``text`` (its
        ``message`` and ``images`` keep the library's words and indices); None (default): ``warnings`` holds the
        messages.
    """
    x_name, z_name = result.unknown_names
    cov = result.covariance
    pose_types = dict(zip(cov.names, cov.pose_types))
    poses = {name: pose_record(name, result.poses[name], pose_types.get(name, 0)) for name in (x_name, z_name)}
    for name, readable in readable_sigmas(cov, result.poses).items():
        poses[name]["readable_sigmas"] = readable.as_dict()
    derived = result.derived_name
    num_images = len(result.residuals)
    names = (
        list(image_names)
        if image_names is not None
        else [_default_name(result, i) for i in range(max(result.images, default=-1) + 1)]
    )
    dropped = set(int(i) for i in result.dropped_images)
    diagnostics = list(result.diagnostics) + list(extra_diagnostics)
    records = [d.as_dict() for d in diagnostics]
    texts = [d.message for d in diagnostics]
    if option_words is not None:

        def namer(i: int) -> str:
            return names[i] if 0 <= i < len(names) else str(i)

        texts = [d.format(namer, option_words) for d in diagnostics]
        records = [dict(r, text=t) for r, t in zip(records, texts)]
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "created": _dt.datetime.now(_dt.UTC).astimezone().isoformat(timespec="seconds"),
        "versions": software_versions(),
        "units": {"length": "m", "angle": "rad (deg in halcon_pose and in keys ending in _deg)", "pixels": "px"},
        "setup": result.setup,
        "dataset": dict(dataset) if dataset is not None else None,
        "poses": poses,
        "derived": {derived: pose_record(derived, invert(result.poses[x_name]))},
        "start": {name: _matrix(h) for name, h in result.start.items()},
        "held": {name: list(v) for name, v in result.held.items()},
        "converged": bool(result.converged),
        "verdict": dict(verdict) if verdict is not None else None,
        "frames": dict(frames) if frames is not None else None,
        "time_offset": dict(time_offset) if time_offset is not None else None,
        "refined_camera": dict(refined_camera) if refined_camera is not None else None,
        "iterations": int(result.iterations),
        "stop_reason": str(result.stop_reason),
        "rms_pixels": _finite_or_none(result.rms_pixels),
        "rms_metres": _finite_or_none(result.rms_metres),
        "history": {
            "rms_pixels": [_finite_or_none(v) for v in result.history_pixels],
            "rms_metres": [_finite_or_none(v) for v in result.history_metres],
        },
        "error_pose": _error_pose_record(result.error_pose),
        "covariance": _covariance_record(cov),
        "model": result.model,
        "error_budget": None if result.error_budget is None else result.error_budget.as_dict(),
        "pixel_covariance": None if result.pixel_covariance is None else _covariance_record(result.pixel_covariance),
        "cross_check": None if cross_check is None else cross_check.as_dict(),
        "num_images": int(num_images + len(dropped)),
        "images": _image_records(result, names, base_H_tool),
        "dropped_images": sorted(int(i) for i in dropped),
        "outlier_images": [
            {"index": int(f.image), "rms_px": float(f.rms_px), "outlier_fraction": float(f.outlier_fraction)}
            for f in result.outlier_images
        ],
        "pose_sigmas": None if result.pose_sigmas is None else [float(v) for v in result.pose_sigmas],
        "pose_sigmas_estimated": bool(result.pose_sigmas_estimated),
        "warnings": texts,
        "diagnostics": records,
        "options": dict(options) if options is not None else {},
        "files": list(files),
    }
    return doc


def _image_records(result, names: Sequence[str], base_H_tool: np.ndarray | None) -> list[dict]:
    """One row per image used (marks or pose) and per image dropped, in image order."""
    outliers = {i: [int(k) for k in pts] for i, pts in enumerate(result.outlier_points)}
    dropped = set(int(i) for i in result.dropped_images)
    images = []
    for k, index in enumerate(result.images):
        r = np.asarray(result.residuals[k], dtype=float)
        d = np.asarray(result.sight_distances[k], dtype=float)
        norm = np.sqrt(np.sum(r**2, axis=1)) if len(r) else np.zeros(0)
        row = {
            "index": int(index),
            "name": names[index] if index < len(names) else f"image-{index}",
            "kind": "marks" if len(r) else "pose",
            "points": int(len(r)),
            "rms_px": _finite_or_none(np.sqrt(np.mean(norm**2))) if len(r) else None,
            "max_px": _finite_or_none(norm.max()) if len(r) else None,
            "rms_sight": _finite_or_none(np.sqrt(np.mean(d**2))) if len(d) else None,
            "residuals_px": r.reshape(-1, 2).tolist(),  # (tolist: Python floats, as float() of each gives)
            "sight_distances": d.reshape(-1).tolist(),
            "weights": np.asarray(result.point_weights[k], dtype=float).reshape(-1).tolist(),
            "outliers": outliers.get(k, []),
        }
        if result.error_pose is not None and k < len(result.error_pose.translation):
            row["error_pose_translation"] = float(result.error_pose.translation[k])
            row["error_pose_rotation_deg"] = float(result.error_pose.rotation_deg[k])
        if index in result.pose_residuals:
            row["pose_residual"] = [float(v) for v in result.pose_residuals[index]]
        if base_H_tool is not None and index < len(base_H_tool):
            row["base_H_tool"] = _matrix(base_H_tool[index])
        images.append(row)
    for index in sorted(dropped):
        row = {"index": int(index), "name": names[index] if index < len(names) else f"image-{index}", "kind": "dropped"}
        if base_H_tool is not None and index < len(base_H_tool):
            row["base_H_tool"] = _matrix(base_H_tool[index])
        images.append(row)
    images.sort(key=lambda row: row["index"])
    return images


def _error_pose_record(ep) -> dict | None:
    """The pose chain against the per-image plate poses (HALCON's 'error_pose'), or None."""
    if ep is None:
        return None
    return {
        "rms_translation": ep.rms_translation,
        "rms_rotation_deg": ep.rms_rotation_deg,
        "max_translation": ep.max_translation,
        "max_rotation_deg": ep.max_rotation_deg,
        "halcon": ep.halcon_error_pose(),
    }


def _covariance_record(cov) -> dict:
    """The joint covariance of both poses: parameters (m, deg) and tangent (rad, m), with their names."""
    sd = cov.standard_deviations
    return {
        "names": list(cov.names),
        "parameter_names": list(cov.parameter_names),
        "halcon_names": list(cov.halcon_names),
        "pose_types": [int(t) for t in cov.pose_types],
        "scale": cov.scale,
        "components": list(cov.components),
        "variance_factor": float(cov.variance_factor),
        "pixel_sigma": float(cov.pixel_sigma),
        "standard_deviations": [float(v) for v in sd],
        "parameters": _matrix(cov.parameters),
        "tangent": _matrix(cov.tangent),
        "strongest_correlations": [[a, b, float(v)] for a, b, v in cov.strongest_correlations(5)],
        "units": "parameters: metres for tx, ty, tz; degrees for rx, ry, rz (Euler types); camera parameters in "
        "their units | tangent: [rot (rad), trans (m)] per pose, body frame; then the camera parameters",
    }


@dataclass(frozen=True)
class ResultFile:
    """A result read back from its JSON file.

    Attributes
    ----------
    document : dict
        The whole file as plain Python values (what :func:`write_result` accepts again).
    path : pathlib.Path or None
    """

    document: dict
    path: Path | None = None

    @property
    def setup(self) -> str:
        return self.document["setup"]

    @property
    def poses(self) -> dict:
        """The two calibrated poses by name, (4, 4) float arrays, metres."""
        return {name: np.array(rec["matrix"], dtype=float) for name, rec in self.document["poses"].items()}

    @property
    def derived(self) -> dict:
        """The camera pose inverted (``tool_H_cam`` or ``base_H_cam``), (4, 4), metres."""
        return {name: np.array(rec["matrix"], dtype=float) for name, rec in self.document["derived"].items()}

    @property
    def halcon_poses(self) -> dict:
        """The two calibrated poses as 7-value HALCON tuples (metres, degrees, type code)."""
        return {name: list(rec["halcon_pose"]) for name, rec in self.document["poses"].items()}

    @property
    def covariance(self) -> np.ndarray:
        """(12 + k, 12 + k) covariance of the pose parameters (plate pose first; metres and degrees), then of the k
        refined camera parameters (their units)."""
        return np.array(self.document["covariance"]["parameters"], dtype=float)

    @property
    def standard_deviations(self) -> np.ndarray:
        return np.array(self.document["covariance"]["standard_deviations"], dtype=float)

    @property
    def model(self) -> str | None:
        """The error model of the calibration (None for a file written before it was stored)."""
        return self.document.get("model")

    @property
    def error_budget(self) -> dict | None:
        """The error budget as stored (:meth:`graphcal.budget.ErrorBudget.as_dict`), or None."""
        return self.document.get("error_budget")

    @property
    def history_pixels(self) -> tuple:
        return tuple(self.document["history"]["rms_pixels"])

    @property
    def history_metres(self) -> tuple:
        return tuple(self.document["history"]["rms_metres"])

    @property
    def images(self) -> list:
        return self.document["images"]

    @property
    def residuals(self) -> dict:
        """Per image index, (N, 2) pixel residuals (images observed through marks)."""
        return {
            row["index"]: np.array(row["residuals_px"], dtype=float).reshape(-1, 2)
            for row in self.images
            if row["kind"] == "marks"
        }

    @property
    def warnings(self) -> list:
        return list(self.document["warnings"])

    @property
    def diagnostics(self) -> list:
        """The diagnostics as stored (dicts: code, severity, message, images, parameters, and ``text`` as
        ``graphcal calibrate`` words it); empty for a file written before result.json carried them."""
        return list(self.document.get("diagnostics", []))

    @property
    def verdict(self) -> dict | None:
        """The run's verdict (status, exit_code, meaning, errors) as stored; None for a file without one."""
        return self.document.get("verdict")

    @property
    def converged(self) -> bool:
        return bool(self.document["converged"])

    @property
    def frames(self) -> dict | None:
        """The tf frame names of the exports (base, tool, camera, target) as stored; None for a file without them."""
        return self.document.get("frames")


def _json_bytes(document: Mapping) -> bytes:
    try:
        text = dumps_indented(document, indent=1)  # (json.dumps(..., indent=1, allow_nan=False, ensure_ascii=False))
    except ValueError as exc:  # NaN or infinity somewhere
        raise InputError("document", f"cannot be written as strict JSON: {exc}") from None
    return (text + "\n").encode("utf-8")


def _atomic_write_bytes(target: Path, data: bytes) -> None:
    write_atomic(target, data, overwrite=True)  # the caller has checked what may be replaced


def _target(path: Any, force: bool) -> Path:
    try:
        target = Path(os.fspath(path))
    except TypeError:
        raise InputError("path", f"must be a file path, got {type(path).__name__}") from None
    if target.is_dir():
        raise InputError("path", f"{target} is a folder, not a file")
    if not target.parent.is_dir():
        raise InputError("path", f"folder {target.parent} does not exist")
    if target.exists() and not force:
        raise OutputExistsError(target, "an earlier result exists; pass force=True (CLI: --force) to replace it")
    return target


def write_json_atomic(document: Mapping, path: Any, *, force: bool = False) -> Path:
    """Write any JSON document atomically; an existing file is replaced only with ``force=True``."""
    target = _target(path, force)
    _atomic_write_bytes(target, _json_bytes(document))
    return target


def write_result(result, path: Any, *, force: bool = False, **document_options) -> Path:
    """Write a result file atomically.

    Parameters
    ----------
    result : graphcal.calibration.Result, ResultFile or dict
        A calibration result (turned into a document by :func:`result_document` with ``document_options``), a
        result read back, or a document.
    path : str or os.PathLike
        Target file; its folder must exist.
    force : bool
        False (default): an existing file is never replaced (:class:`OutputExistsError`, an ``InputError``).

    Returns
    -------
    pathlib.Path
    """
    if isinstance(result, ResultFile):
        document = result.document
    elif isinstance(result, Mapping):
        document = dict(result)
    else:
        document = result_document(result, **document_options)
    _check_document(document, "document")
    return write_json_atomic(document, path, force=force)


def _check_document(doc: Any, where: Any, line: int | None = None) -> None:
    def fail(problem: str):
        if isinstance(where, Path):
            raise FileFormatError(where, problem)
        raise InputError(str(where), problem)

    if not isinstance(doc, Mapping):
        fail(f"must be a JSON object, got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        fail(f"is not a graphcal result (format {doc.get('format')!r}, expected {FORMAT!r})")
    version = doc.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
        fail(f"has format_version {version!r}; this graphcal reads 1..{FORMAT_VERSION}")
    for key in ("setup", "poses", "covariance", "history", "images", "warnings", "versions"):
        if key not in doc:
            fail(f"has no {key!r} entry")
    if doc["setup"] not in ("moving", "stationary"):
        fail(f"setup must be 'moving' or 'stationary', got {doc['setup']!r}")
    expected = {"moving": {"cam_H_tool", "base_H_cal"}, "stationary": {"cam_H_base", "tool_H_cal"}}[doc["setup"]]
    if not isinstance(doc["poses"], Mapping) or set(doc["poses"]) != expected:
        fail(f"poses must be {sorted(expected)} for a {doc['setup']} camera, got {sorted(doc['poses'])}")
    for name, rec in doc["poses"].items():
        try:
            h = np.array(rec["matrix"], dtype=float)
        except (KeyError, TypeError, ValueError):
            fail(f"poses.{name}.matrix is missing or not numbers")
        if h.shape != (4, 4) or not np.all(np.isfinite(h)):
            fail(f"poses.{name}.matrix must be 4 x 4 finite numbers, got shape {h.shape}")
        if not np.allclose(h[:3, :3] @ h[:3, :3].T, np.eye(3), atol=1e-6) or not np.allclose(h[3], [0, 0, 0, 1]):
            fail(f"poses.{name}.matrix is not a rigid transform")
    cov = doc["covariance"]
    try:
        c = np.array(cov["parameters"], dtype=float)
    except (KeyError, TypeError, ValueError):
        fail("covariance.parameters is missing or not numbers")
    size = len(cov.get("parameter_names", [None] * 12))
    if size < 12 or c.shape != (size, size):
        fail(f"covariance.parameters must be square, 12 x 12 or larger as its parameter_names, got {c.shape}")


def read_result(path: Any) -> ResultFile:
    """Read a result file written by :func:`write_result`.

    Raises
    ------
    FileFormatError
        Names the file: not JSON (with the line), not a graphcal result, a newer format version, a missing entry,
        a pose that is not a rigid 4 x 4.
    InputError
        The file cannot be opened.
    """
    try:
        source = Path(os.fspath(path))
    except TypeError:
        raise InputError("path", f"must be a file path, got {type(path).__name__}") from None
    try:
        text = read_limited(source, "result").decode("utf-8")
    except UnicodeDecodeError:
        raise FileFormatError(source, "is not UTF-8 text (not a graphcal result file)") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(source, f"is not valid JSON: {exc.msg}", line=exc.lineno) from None
    _check_document(doc, source)
    return ResultFile(doc, source)
