"""Loading a data set: find its manifest (or recognise its layout), read the poses and the camera, detect.

:func:`load_dataset` is the entry point; the steps are in their own modules (pairing, pose and camera formats,
targets, detection, named poses).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.camera_formats import camera_from_manifest
from graphcal.datasets.dataset import Dataset, ProgressCallback
from graphcal.datasets.detection import detect_all, refuse_a_camera_of_another_size
from graphcal.datasets.keys import ManifestPlace
from graphcal.datasets.named_poses import named_poses
from graphcal.datasets.pairing import pair_streams, pairing
from graphcal.datasets.pose_formats import read_poses
from graphcal.datasets.recognition import recognise
from graphcal.datasets.schema import check_manifest, folder_manifest, read_manifest
from graphcal.datasets.streams import is_stream, stream_pairs
from graphcal.datasets.targets import make_target
from graphcal.errors import InputError
from graphcal.pose import invert
from graphcal.problem import PoseObservation

__all__ = ["load_dataset"]


def load_dataset(
    folder: Any,
    manifest: Any = None,
    *,
    progress: ProgressCallback | None = None,
    previews: bool = True,
    meanwhile: Callable[[], None] | None = None,
) -> Dataset:
    """Load a data set: its manifest, robot poses, camera, target, and the detections in its images.

    Parameters
    ----------
    folder : str or os.PathLike
        The data set folder (with ``graphcal.yaml``/``graphcal.json``, or a recognised layout), or the manifest
        file itself.
    manifest : str, os.PathLike or dict, optional
        A manifest to apply to ``folder`` instead of the folder's own (or of recognising its layout): a YAML /
        JSON file (a relative path is looked for in the current directory, then in ``folder``) or a dict. Its
        relative paths, ``root`` included, start at ``folder``, wherever the manifest file lies (e.g. the
        manifests of the published sets in the repository's ``examples/datasets/``).
    progress : callable(index, count, name), optional
        Called after each image's detection with its 0-based index, the number of images and its name.
    previews : bool
        Keep a reduced copy of each image for the report's overlays (``Dataset.previews``; default True).
        False: none (``Dataset.previews`` is None; a report decodes the image files again), for a run that
        writes no report (``graphcal calibrate --no-report``: about 0.7 ms per image saved).
    meanwhile : callable() -> None, optional
        Other work for the calling thread (``graphcal calibrate``: the calibration's imports), done while a second
        thread detects the images (:mod:`graphcal.datasets.background`: the same detections, the same errors in
        the same order). It runs once, whatever the data set (with no images to detect, before the poses are
        read); an exception it raises propagates. None: the images are detected in the calling thread.

    Returns
    -------
    Dataset
        Robot poses (M, 4, 4) in metres, one observation (or None) per image, the failures by index and name.

    Raises
    ------
    FileFormatError
        A manifest or data file that is missing or does not parse (naming the file and line).
    InputError
        A folder that is empty or not recognised, or whose files do not say everything (naming what is
        missing), a manifest key that is missing or wrong, pose and image counts that differ, stream data that
        cannot be aligned (:mod:`graphcal.datasets.streams`).
    """
    path = Path(folder)
    if manifest is not None:
        if not path.is_dir():
            raise InputError(
                "folder", f"{path} is not a folder (with manifest=, give the data set's folder the manifest applies to)"
            )
        m, manifest_path = _given_manifest(manifest, path)
        root = path / m["root"] if m.get("root") else path
        return _load(m, root.resolve(), ManifestPlace(manifest_path), progress, previews, meanwhile)
    manifest_path, content = None, None
    if path.is_file():
        manifest_path, path = path, path.parent
        content = read_manifest(manifest_path)
    elif path.is_dir():
        own = folder_manifest(path)
        if own is not None:
            manifest_path, content = own
    else:
        raise InputError("folder", f"{path} does not exist")
    if manifest_path is not None:
        m = check_manifest(content, manifest_path)
        root = (manifest_path.parent / m["root"]) if m.get("root") else manifest_path.parent
    else:
        m = check_manifest(recognise(path))
        root = Path(m["root"]) if m.get("root") else path
    return _load(m, root.resolve(), ManifestPlace(manifest_path), progress, previews, meanwhile)


def _given_manifest(manifest: Any, folder: Path) -> tuple[dict, Path | None]:
    """The checked manifest passed as ``manifest=`` (a dict, or a file found as its docstring says)."""
    if isinstance(manifest, Mapping):
        return check_manifest(manifest), None
    if not isinstance(manifest, (str, PathLike)):
        raise InputError("manifest", f"must be a manifest file or a dict, got {type(manifest).__name__}")
    p = Path(manifest)
    if not p.is_file() and not p.is_absolute() and (folder / p).is_file():
        p = folder / p
    if not p.is_file():
        tried = "" if p.is_absolute() else f" (nor in {folder})"
        raise InputError("manifest", f"{p} is not a file{tried}")
    return check_manifest(read_manifest(p), p), p


def _load(
    m: dict,
    root: Path,
    where: ManifestPlace,
    progress: ProgressCallback | None,
    previews: bool,
    meanwhile: Callable[[], None] | None = None,
) -> Dataset:
    name = m.get("name") or root.name
    setup = m["setup"]
    image_names, pose_files, target_files = pairing(m, root, where)
    indices = None if "pairs" in m else m.get("indices")
    if meanwhile is not None and image_names is not None and not ("image_stream" in m or "target_poses" in m):
        return _load_images_meanwhile(m, root, where, progress, previews, meanwhile, image_names, pose_files)
    if meanwhile is not None:
        meanwhile()
    base_H_tool, t_robot, start, reference = _poses(m, root, where, pose_files, indices)
    if "image_stream" in m:  # time-stamped images: aligned with the robot stream, robot poses interpolated
        from graphcal.datasets.image_streams import load_image_stream

        fields = {"name": name, "start": start, "reference": reference}
        return load_image_stream(m, root, where, progress, base_H_tool, t_robot, **fields)
    if "target_poses" in m:
        tp = m["target_poses"]
        cam_H_target, t_target = read_poses(tp, target_files, root, where, "target_poses.", indices)
        if tp["transform"] == "target_H_cam":
            cam_H_target = np.array([invert(h) for h in cam_H_target])
        alignment = None
        if is_stream(t_robot, t_target):  # unsynchronised streams: align them, pair at the estimated offset
            alignment = stream_pairs(
                setup, base_H_tool, t_robot, cam_H_target, t_target, m.get("time_alignment"), where, manifest=m
            )
            base_H_tool, cam_H_target = alignment.base_H_tool, alignment.cam_H_target
        else:
            pair_streams(base_H_tool, t_robot, cam_H_target, t_target, where)
        observations = [PoseObservation(c) for c in cam_H_target]
        return Dataset(
            name,
            root,
            setup,
            None,
            None,
            [""] * len(observations),
            base_H_tool,
            observations,
            [],
            start,
            m,
            reference,
            time_alignment=alignment,
            pair_names=None if alignment is not None else _pair_names(m, pose_files, target_files, len(observations)),
        )
    _check_count(image_names, len(base_H_tool), where)
    camera = camera_from_manifest(m["camera"], root, where, image_names)
    target = make_target(m["target"], root, where)
    kept: list | None = [] if previews else None  # the report's copies of the images: it decodes none again
    observations, failures = detect_all(image_names, root, camera, target, progress, kept)
    refuse_a_camera_of_another_size(failures, len(image_names), m["camera"], where)
    return Dataset(
        name,
        root,
        setup,
        camera,
        target,
        list(image_names),
        base_H_tool,
        observations,
        failures,
        start,
        m,
        reference,
        previews=kept,
    )


def _pair_names(m: dict, pose_files, target_files, count: int) -> list | None:
    """How messages name each pose pair: its robot pose file where each pair has its own (else its target pose
    file), ``<file> #<n>`` (counted from 1) where the robot poses are the entries of one file."""
    for files in (pose_files, target_files):
        if files is not None:
            return [str(f) for f in files]
    file = m["robot_poses"].get("file")
    return [f"{file} #{k + 1}" for k in range(count)] if isinstance(file, str) else None


def _load_images_meanwhile(m, root, where, progress, previews, meanwhile, image_names, pose_files) -> Dataset:
    """:func:`_load` of a data set of images, detected in a second thread while this one reads the robot poses and
    runs ``meanwhile`` (:func:`detect_all`); the same data set and the same errors, in the same order."""
    indices = None if "pairs" in m else m.get("indices")
    try:
        camera = camera_from_manifest(m["camera"], root, where, image_names)
        target = make_target(m["target"], root, where)
    except Exception:
        # Without the thread the poses are read first: their mistakes are the ones named.
        base_H_tool = _poses(m, root, where, pose_files, indices)[0]
        _check_count(image_names, len(base_H_tool), where)
        raise
    read: list = []

    def poses_and_meanwhile() -> None:
        read.extend(_poses(m, root, where, pose_files, indices))
        _check_count(image_names, len(read[0]), where)
        meanwhile()

    kept: list | None = [] if previews else None  # the report's copies of the images: it decodes none again
    observations, failures = detect_all(image_names, root, camera, target, progress, kept, poses_and_meanwhile)
    refuse_a_camera_of_another_size(failures, len(image_names), m["camera"], where)
    base_H_tool, _, start, reference = read
    return Dataset(
        m.get("name") or root.name,
        root,
        m["setup"],
        camera,
        target,
        list(image_names),
        base_H_tool,
        observations,
        failures,
        start,
        m,
        reference,
        previews=kept,
    )


def _poses(m: dict, root: Path, where: ManifestPlace, pose_files, indices) -> tuple:
    """``(base_H_tool (M, 4, 4) m, the robot poses' times or None, start poses, reference poses)``."""
    base_H_tool, t_robot = read_poses(m["robot_poses"], pose_files, root, where, "robot_poses.", indices)
    if m["robot_poses"]["transform"] == "tool_H_base":
        base_H_tool = np.array([invert(h) for h in base_H_tool])
    start = named_poses(m.get("start"), root, where, "start.", m["setup"], to_unknowns=True)
    reference = named_poses(m.get("reference"), root, where, "reference.", m["setup"], to_unknowns=False)
    return base_H_tool, t_robot, start, reference


def _check_count(image_names, count: int, where: ManifestPlace) -> None:
    if image_names is None:
        raise where.error("images", "is required")
    if len(image_names) != count:
        raise where.error(
            "images", f"lists {len(image_names)} images but there are {count} robot poses (one each, in pairing order)"
        )
