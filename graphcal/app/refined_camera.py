"""The refined camera in a results folder: its files, its record in result.json, the command line's words and the
warning when the camera file does not describe the camera (the rule of :mod:`graphcal.camera_changes`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from graphcal.camera_changes import (
    camera_changes,
    camera_file_mismatch,
    describe_changes,
    mismatch_diagnostic,
    refined_camera,
)
from graphcal.cameras import PinholeCamera
from graphcal.diagnostics import Diagnostic
from graphcal.io.camera_exports import REFINED_CAMERA_FILES, exact_camera_files, write_refined_camera

__all__ = [
    "camera_source",
    "write_camera",
    "camera_record",
    "camera_summary",
    "camera_lines",
    "camera_file_diagnostic",
]


def camera_source(manifest: Mapping | None) -> tuple[str, str | None]:
    """``(words, format)``: how the data set gave its camera (``the camera file (camera.xml)``), its format."""
    spec = (manifest or {}).get("camera") if isinstance(manifest, Mapping) else None
    if not isinstance(spec, Mapping):
        return "the camera given", None
    fmt = spec.get("format")
    if spec.get("file"):
        return f"the camera file ({spec['file']})", fmt
    return "the manifest's camera entry", fmt


def write_camera(folder: Path, result, header: list[str]) -> list:
    """Write the refined camera's files into ``folder`` (none when the camera was held); returns them
    (:class:`graphcal.io.camera_exports.RefinedCameraFile`)."""
    camera = refined_camera(result)
    if camera is None:
        return []
    lines = [
        "The camera refined by graphcal's hand-eye calibration: the calibrated poses hold with this camera.",
        *header,
    ]
    return write_refined_camera(folder, camera, lines)


def camera_record(result, files: list) -> dict | None:
    """result.json's ``refined_camera``: the files and each refined parameter's change; None when held."""
    changes = camera_changes(result)
    if not changes:
        return None
    far = camera_file_mismatch(changes)
    camera = refined_camera(result)
    return {
        # Every parameter of the refined camera, refined or not: the camera can be rebuilt from result.json alone.
        "camera": {"model": type(camera).__name__, "parameters": _plain(camera.parameters())},
        "files": [f.as_dict() for f in files],
        "parameters": [c.as_dict() for c in changes],
        "far_beyond_calibration_error": [c.name for c in far],
    }


def _plain(parameters: Mapping) -> dict:
    """JSON values: ints stay ints (width, height), the rest floats."""
    return {k: v if isinstance(v, int) else float(v) for k, v in parameters.items()}


def camera_summary(result, files) -> dict | None:
    """``calibrate --json``'s ``refined_camera``: as result.json's, with the names of the files written."""
    record = camera_record(result, [])
    if record is not None:
        record["files"] = [f for f in files if f in REFINED_CAMERA_FILES.values()]
    return record


def camera_lines(result) -> list[str]:
    """The command line's summary of the refined camera's largest changes (none when the camera was held)."""
    changes = camera_changes(result)
    if not changes:
        return []
    files = " or ".join(exact_camera_files(refined_camera(result)))
    return [
        f"camera refined     {describe_changes(changes)}",
        f"                   the poses hold with the refined camera only ({files}): give it to whatever uses "
        "them (camera_info), not the camera file given",
    ]


def camera_file_diagnostic(result, manifest: Mapping | None, camera) -> Diagnostic | None:
    """'camera-file-mismatch' (warning): the refined camera moved far beyond a camera calibration's error from the
    camera the data set gave (:func:`graphcal.camera_changes.camera_file_mismatch`); None otherwise. ``camera`` is
    the camera given (a telecentric one has no OpenCV file)."""
    far = camera_file_mismatch(camera_changes(result))
    if not far:
        return None
    words, fmt = camera_source(manifest)
    # The file that holds the refined camera itself (the other is a fit, or not written): HALCON's for HALCON's
    # models, OpenCV's for a pinhole camera, either for a pinhole without distortion (then the source's format).
    refined = result.camera
    if not isinstance(refined, PinholeCamera):
        written = REFINED_CAMERA_FILES["halcon"]
    elif refined.has_distortion or fmt != "halcon_dat":
        written = REFINED_CAMERA_FILES["opencv"]
    else:
        written = REFINED_CAMERA_FILES["halcon"]
    return mismatch_diagnostic(result, words[0].upper() + words[1:], written)
