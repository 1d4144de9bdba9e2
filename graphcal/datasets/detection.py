"""Detection of the target in every image of a data set, with a progress callback and failures by index and name."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2

from graphcal.cameras import CameraModel
from graphcal.datasets.dataset import ProgressCallback
from graphcal.errors import FileFormatError, GraphcalError
from graphcal.io.limits import read_image

__all__ = ["detect_all", "DETECTION_THREADS", "opencv_threads", "refuse_a_camera_of_another_size"]

# OpenCV's worker threads while the images are detected (docs/architecture.md, "OpenCV's threads"): one. The detectors
# run mostly single-threaded code between a few parallel OpenCV calls: more threads gave no shorter wall time (bench/
# job.py, section "threads"; docs/benchmarks.md) and compete with other work. None: OpenCV's default.
DETECTION_THREADS: int | None = 1


@contextlib.contextmanager
def opencv_threads(count: int | None) -> Iterator[None]:
    """OpenCV's thread count set to ``count`` inside the block and restored after it (None: left as it is)."""
    if count is None:
        yield
        return
    before = cv2.getNumThreads()
    cv2.setNumThreads(int(count))
    try:
        yield
    finally:
        cv2.setNumThreads(before)


def detect_all(
    image_names: list,
    root: Path,
    camera: CameraModel,
    target,
    progress: ProgressCallback | None,
    previews: list | None = None,
    meanwhile: Callable[[], None] | None = None,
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
        Called after each image (in this thread, in order).
    previews : list, optional
        Filled with one :class:`graphcal.io.previews.Preview` per image whose target was found (None for the
        others): the report draws over these instead of decoding the files again.
    meanwhile : callable() -> None, optional
        Work for this thread while a second thread detects (:mod:`graphcal.datasets.background`), or a forked child
        where allowed (:mod:`graphcal.datasets.detection_process`); the results are those of detecting here. If
        it raises, the detection stops and the exception propagates. None: the images are detected here, one after
        the other.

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
    keep = previews is not None
    if keep:  # (imported only then: `calibrate --no-report` and `check` keep no previews)
        from graphcal.io.previews import make_preview, preview_width

        width = preview_width(count)

    def one(i: int) -> tuple:
        """Image i's (observation or None, reason, preview or None): the preview made where it was detected (a
        forked child sends the preview, not the decoded image)."""
        obs, reason, img = _detect_one(image_names[i], root, camera, target, keep)
        return obs, reason, make_preview(img, width) if keep and obs is not None else None

    def add(i: int, found: tuple) -> None:
        obs, reason, preview = found
        observations.append(obs)
        if previews is not None:
            previews.append(preview)
        if obs is None:
            failures.append((i, image_names[i], reason))
        if progress is not None:
            progress(i, count, image_names[i])

    with opencv_threads(DETECTION_THREADS):
        if meanwhile is None or count == 0:
            if meanwhile is not None:
                meanwhile()
            for i in range(count):
                add(i, one(i))
        else:
            from graphcal.datasets.detection_process import can_fork, detection_process

            if can_fork():
                detection_worker = detection_process
            else:
                from graphcal.datasets.background import detection_thread as detection_worker
            with detection_worker(count, one) as take:
                meanwhile()
                for i in range(count):
                    add(i, take(i))
    return observations, failures


def _detect_one(name, root: Path, camera: CameraModel, target, keep: bool) -> tuple:
    """``(observation or None, the reason it is None, the decoded image when kept and found)`` of one image."""
    path = root / name
    obs, reason, img = None, None, None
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
    return obs, reason, img if keep and obs is not None else None


def refuse_a_camera_of_another_size(failures: list, count: int, spec: dict, where) -> None:
    """Every image refused for its size is one mistake, the camera entry's (another camera's file), not n failures.

    ``failures`` are :func:`detect_all`'s, ``count`` the number of images, ``spec`` the manifest's ``camera``
    entry, ``where`` the manifest's place for the error (naming ``camera.file``, or ``camera.width``).
    """
    from graphcal.plates.base import CAMERA_SIZE_MISMATCH

    said = [str(reason) for _, _, reason in failures if CAMERA_SIZE_MISMATCH in str(reason)]
    if count and len(said) == count:
        key = "camera.file" if "file" in spec else "camera.width"
        text = said[0]
        sizes = text[text.rindex(" is ", 0, text.index(CAMERA_SIZE_MISMATCH)) + 4 :]  # "W x H pixels but the ..."
        raise where.error(key, f"does not belong to these images: every image is {sizes}")
