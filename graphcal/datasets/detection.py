"""Detection of the target in every image of a data set, with a progress callback and failures by index and name."""

from __future__ import annotations

from pathlib import Path

from graphcal.cameras import CameraModel
from graphcal.datasets.dataset import ProgressCallback
from graphcal.errors import FileFormatError, GraphcalError
from graphcal.io.limits import read_image

__all__ = ["detect_all"]


def detect_all(
    image_names: list, root: Path, camera: CameraModel, target, progress: ProgressCallback | None
) -> tuple[list, list]:
    """Detect ``target`` in each image, keeping every image's place.

    Parameters
    ----------
    image_names : list of str
        Paths relative to ``root``, in pairing order.
    root : pathlib.Path
    camera : CameraModel
    target : CalibrationObject
    progress : callable(index, count, name) or None
        Called after each image.

    Returns
    -------
    observations : list of Observation or None
        One per image; None where the image is missing, unreadable, or the target is not found.
    failures : list of (int, str, str)
        (index, image name, reason) of each None.
    """
    observations: list = []
    failures: list = []
    count = len(image_names)
    for i, name in enumerate(image_names):
        path = root / name
        obs, reason = None, None
        if not path.is_file():
            reason = "image file not found"
        else:
            try:
                img = read_image(path)
            except FileFormatError as exc:  # too large, unreadable: the image is left out, with the reason
                img, reason = None, exc.problem
            if img is None:
                reason = reason or "cannot be read as an image"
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
