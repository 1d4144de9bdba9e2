"""The manifest: its keys (:data:`MANIFEST_SCHEMA`), reading it from YAML or JSON, and checking it.

The checks need no other file: unknown keys, a missing setup, unit or transform, an unknown pose or camera
format or target kind, images without a camera or target. docs/datasets.md explains every key.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from graphcal.datasets.camera_formats import CAMERA_FORMATS, CAMERA_MODELS
from graphcal.datasets.keys import ManifestPlace, get_key, length_unit, refuse_unknown_keys
from graphcal.datasets.pose_formats import POSE_FORMATS, default_unit, euler_convention
from graphcal.errors import FileFormatError
from graphcal.io.limits import read_limited
from graphcal.io.yaml_text import check_text, parse_json, parse_yaml
from graphcal.plates.registry import check_plate_entry

__all__ = ["MANIFEST_NAMES", "SCHEMA_VERSION", "MANIFEST_SCHEMA", "read_manifest", "check_manifest", "folder_manifest"]

#: The file names a data-set folder's own manifest may have, in the order they are looked for.
MANIFEST_NAMES = ("graphcal.yaml", "graphcal.yml", "graphcal.json")
SCHEMA_VERSION = 1

#: The manifest keys, for docs and checks (``docs/datasets.md`` explains each).
MANIFEST_SCHEMA = {
    "graphcal_dataset": "schema version (1), optional",
    "name": "optional, default the folder name",
    "root": "optional folder the relative paths start from (default: the manifest's folder, or the folder the "
    "manifest is applied to)",
    "setup": "REQUIRED: 'moving' (camera on the robot, eye-in-hand) or 'stationary' (eye-to-hand)",
    "indices": "optional list substituted for {i} in file patterns, in pairing order (default: found on disk)",
    "images": "pattern with {i}, or list of paths; one per robot pose, in pairing order",
    "pairs": "alternative to indices: list of {image, pose} paths, or {format: rct_cal_data, file: cal_data.yaml}",
    "robot_poses": "REQUIRED: {format, files (pattern/list) | file, unit, transform: base_H_tool | tool_H_base, ...}",
    "target_poses": "pose-pair sets instead of images: {format, files | file, unit, transform: cam_H_target | "
    "target_H_cam}",
    "image_stream": "time-stamped images instead of images/pairs: {images: folder, stamps: file_names | table.csv, "
    "unit: s | ms | us | ns, pattern}, with a time-stamped robot stream",
    "time_alignment": "optional, stream data (time-stamped robot and target poses that do not pair one to one, or "
    "an image_stream): "
    "{search_range, drift, max_gap, max_rotation_speed_deg, ...}",
    "camera": "with images: {format, file | K, dist, width, height, model: pinhole | division | polynomial}",
    "target": "with images: {kind, unit: m | mm, geometry keys of the kind}",
    "start": "optional guesses by pose name (an unknown or its inverse): {matrix, unit} | {translation, quaternion, "
    "...}",
    "reference": "optional published result by pose name, same forms; 'source' says where it is from",
    "notes": "optional list of strings",
    "frames": "optional tf frame names of the exports: {base, tool, camera, target} (defaults base_link, tool0, "
    "camera_optical_frame, calibration_target; docs/exports.md)",
}


#: The keys of a pose source (``robot_poses``, ``target_poses``) every format reads, and those of one format.
_POSE_SOURCE_KEYS = ("format", "file", "files", "unit", "transform")
_POSE_FORMAT_KEYS = {
    "json_4x4": ("select",),
    "opencv_yaml": ("matrix",),
    "csv_position_quaternion": ("quaternion_order", "time_column"),
    "euler": ("axes", "intrinsic", "degrees"),
    "ros_pose_yaml": ("frame_id", "child_frame_id"),
}
#: The keys of a manifest's ``camera`` entry (the formats' own in docs/datasets.md, "Cameras").
CAMERA_KEYS = ("format", "model", "file", "camera_name", "projection", "K", "dist", "width", "height")


def read_manifest(path: Any) -> dict:
    """Parse a manifest file (YAML or JSON) into a dict (not yet checked; see :func:`check_manifest`).

    Raises
    ------
    FileFormatError
        No such file, larger than the manifest limit (graphcal.io.limits), not UTF-8, a NUL byte, not valid YAML /
        JSON (with the line), a key given twice (graphcal.io.yaml_text), or not a mapping.
    """
    p = Path(path)
    text = check_text(read_limited(p, "manifest"), p)
    if not text.strip():
        raise FileFormatError(p, "is empty (a manifest maps setup:, robot_poses:, ... ; docs/datasets.md)")
    data = parse_json(text, p) if p.suffix.lower() == ".json" else parse_yaml(text, p)
    if data is None:
        raise FileFormatError(
            p, "is empty (only comments): a manifest maps setup:, robot_poses:, ... (docs/datasets.md)"
        )
    if not isinstance(data, dict):
        raise FileFormatError(p, f"must be a mapping (setup:, robot_poses:, ...), got a {type(data).__name__}")
    return data


def folder_manifest(folder: Path) -> tuple[Path, dict] | None:
    """A folder's own manifest (``graphcal.yaml``, ``graphcal.yml`` or ``graphcal.json``) and its parsed content.

    Two or three of them may lie side by side (a JSON copy of the YAML, say) only when they say the same thing;
    then the first of :data:`MANIFEST_NAMES` is used.

    Returns
    -------
    (path, dict) or None
        None when the folder has none.

    Raises
    ------
    FileFormatError
        Manifests that differ, naming both files and the first key whose values differ; or a manifest that does
        not parse (:func:`read_manifest`).
    """
    found = [folder / name for name in MANIFEST_NAMES if (folder / name).is_file()]
    if not found:
        return None
    first = read_manifest(found[0])
    for other in found[1:]:
        data = read_manifest(other)
        if data != first:
            keys = [k for k in list(first) + [k for k in data if k not in first] if first.get(k) != data.get(k)]
            raise FileFormatError(
                other,
                f"differs from {found[0].name} beside it (first in key {keys[0]!r}): which one is meant? Keep one "
                "manifest in the folder, or apply one with --manifest (manifest= in Python)",
            )
    return found[0], first


def check_manifest(manifest: Mapping, path: Any = None) -> dict:
    """Check a manifest's keys and values (without touching other files); returns a copy.

    Parameters
    ----------
    manifest : Mapping
    path : str or os.PathLike, optional
        The manifest's file, named in the errors.

    Raises
    ------
    FileFormatError (manifest from a file) or InputError
        Naming the key and what is wrong: unknown keys, a missing setup, unit or transform, an unknown format
        or target kind, images without a camera or target.
    """
    where = ManifestPlace(Path(path) if path is not None else None)
    m = dict(manifest)
    unknown = sorted(set(m) - set(MANIFEST_SCHEMA))
    if unknown:
        raise where.error(unknown[0], f"is not a manifest key (keys: {', '.join(MANIFEST_SCHEMA)})")
    setup = get_key(m, "setup", where, "", str)
    if setup not in ("moving", "stationary"):
        raise where.error("setup", f"must be 'moving' (eye-in-hand) or 'stationary' (eye-to-hand), got {setup!r}")
    rp = get_key(m, "robot_poses", where, "", dict)
    _check_pose_source(rp, where, "robot_poses.", ("base_H_tool", "tool_H_base"), "pairs" in m)
    has_images = "images" in m or "pairs" in m
    if "image_stream" in m:
        from graphcal.datasets.image_streams import check_image_stream

        if has_images or "target_poses" in m:
            other = "target_poses" if "target_poses" in m else ("images" if "images" in m else "pairs")
            raise where.error("image_stream", f"give either image_stream or {other}, not both")
        check_image_stream(m["image_stream"], where)
        has_images = True
    if "target_poses" in m:
        if has_images:
            raise where.error("target_poses", "give either images (with camera and target) or target_poses, not both")
        tp = get_key(m, "target_poses", where, "", dict)
        _check_pose_source(tp, where, "target_poses.", ("cam_H_target", "target_H_cam"), False)
    elif has_images:
        cam = get_key(m, "camera", where, "", dict)
        cf = get_key(cam, "format", where, "camera.", str)
        if cf not in CAMERA_FORMATS:
            raise where.error("camera.format", f"must be one of {', '.join(CAMERA_FORMATS)}, got {cf!r}")
        refuse_unknown_keys(cam, CAMERA_KEYS, where, "camera.", "camera")
        model = cam.get("model", "pinhole")
        if model not in CAMERA_MODELS:
            raise where.error("camera.model", f"must be 'pinhole', 'division' or 'polynomial', got {model!r}")
        tgt = get_key(m, "target", where, "", dict)
        get_key(tgt, "kind", where, "target.", str)
        check_plate_entry(tgt, where)
    else:
        raise where.error("images", "is required (or target_poses for a pose-pair data set)")
    for key in ("start", "reference"):
        if key in m and m[key] is not None:
            get_key(m, key, where, "", dict)
    if "indices" in m:
        _check_indices(m["indices"], where)
    if m.get("frames") is not None:
        _check_frames(m["frames"], where)
    return m


def _check_frames(frames: Any, where: ManifestPlace) -> None:
    """The manifest's ``frames:`` (graphcal.io.frame_names): a mapping of base, tool, camera, target to names."""
    from graphcal.errors import InputError
    from graphcal.io.frame_names import frame_names

    if not isinstance(frames, Mapping):
        raise where.error(
            "frames", f"must be a mapping such as {{tool: tool0, camera: camera_optical_frame}}, got {frames!r}"
        )
    try:
        frame_names(frames)
    except InputError as exc:
        raise where.error(exc.parameter, exc.problem) from None


def _check_indices(indices: Any, where: ManifestPlace) -> None:
    if not isinstance(indices, list):
        raise where.error("indices", f"must be a list, got {indices!r}")
    if not indices:
        raise where.error("indices", "is empty: list the indices of the poses, or leave the key out")
    for k, i in enumerate(indices):
        if isinstance(i, bool) or not isinstance(i, (int, str)):
            raise where.error(f"indices[{k}]", f"must be an integer or a string, got {i!r}")


def _check_pose_source(src: Mapping, where: ManifestPlace, prefix: str, transforms: tuple, from_pairs: bool) -> None:
    f = get_key(src, "format", where, prefix, str)
    if f not in POSE_FORMATS:
        raise where.error(f"{prefix}format", f"must be one of {', '.join(POSE_FORMATS)}, got {f!r}")
    keys = _POSE_SOURCE_KEYS + _POSE_FORMAT_KEYS.get(f, ())
    refuse_unknown_keys(src, keys, where, prefix, f"{prefix.rstrip('.')} in format {f}")
    if "file" not in src and "files" not in src and not from_pairs:
        raise where.error(f"{prefix}files", "is required (a pattern with {i}, or a list), or 'file' for one file")
    length_unit(src, where, prefix, default_unit(f))
    if f == "euler":
        euler_convention(dict(src), where, prefix)
    t = get_key(src, "transform", where, prefix, str)
    if t not in transforms:
        raise where.error(
            f"{prefix}transform", f"must be {' or '.join(transforms)} (which transform the files hold), got {t!r}"
        )
    if f == "csv_position_quaternion" and src.get("quaternion_order") not in ("wxyz", "xyzw"):
        raise where.error(
            f"{prefix}quaternion_order",
            f"is required for CSV poses: 'wxyz' or 'xyzw', got {src.get('quaternion_order')!r}",
        )
