"""Camera intrinsics for users who have none: OpenCV's calibrateCamera on the detected plates.

``calibrate_camera(images, target)`` detects the calibration object in each image (with a provisional
distortion-free camera: the detectors need one for the image size and their sub-pixel corrections), runs
``cv2.calibrateCamera`` on the marks, and returns the camera in the model asked for: OpenCV's pinhole model
as it is, or HALCON's division / polynomial model fitted to it by :func:`graphcal.cameras.camera_from_opencv`.
The RMS returned is the reprojection error of the RETURNED model (the HALCON fit included), with OpenCV's
per-image plate poses refined for it.

Mark positions depend a little on the camera for targets whose detection corrects for perspective (HALCON's
plate, circle grids): with ``refine=True`` (default) the detection is repeated once with the calibrated camera
and the calibration redone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel, PinholeCamera, camera_from_opencv
from graphcal.errors import GraphcalError, InputError
from graphcal.io.limits import read_image

__all__ = ["calibrate_camera", "CameraCalibration"]

MODELS = ("pinhole", "division", "polynomial")


class CameraCalibration(tuple):
    """``(camera, rms_px)``, with the details as attributes.

    Attributes
    ----------
    camera : CameraModel
    rms_px : float
        RMS reprojection error of ``camera`` over all marks used, pixels.
    images : tuple of int
        Indices of the images whose plate was found (and used).
    failures : tuple of (int, str)
        (index, reason) of the others.
    opencv_rms_px : float
        OpenCV's own RMS (pinhole model).
    conversion_rms_px : float
        RMS of the pinhole -> HALCON conversion over the image (0 for 'pinhole').
    """

    def __new__(cls, camera, rms_px, **details):
        obj = super().__new__(cls, (camera, rms_px))
        obj.__dict__.update(details)
        return obj

    @property
    def camera(self) -> CameraModel:
        return self[0]

    @property
    def rms_px(self) -> float:
        return self[1]


def _read(image: Any, k: int) -> np.ndarray:
    if isinstance(image, (str, Path)):
        img = read_image(image)
        if img is None:
            raise InputError(f"images[{k}]", f"{image} cannot be read as an image")
        return img
    return np.asarray(image)


def calibrate_camera(
    images: Sequence[Any],
    target: Any,
    *,
    model: str = "pinhole",
    flags: int | None = None,
    pixel_size: float | None = None,
    refine: bool = True,
    min_images: int = 3,
) -> CameraCalibration:
    """Calibrate a camera's intrinsics from images of a calibration object.

    Parameters
    ----------
    images : sequence of (H, W[, 3]) arrays or image paths
        All the same size. Images in which the object is not found are skipped (``result.failures``).
    target : graphcal.plates.CalibrationObject
        The object in the images (its ``points`` in metres).
    model : {'pinhole', 'division', 'polynomial'}
        'pinhole': OpenCV's (k1, k2, p1, p2, k3) model, a :class:`~graphcal.cameras.PinholeCamera`. 'division'
        / 'polynomial': HALCON's models, fitted to the OpenCV result over the whole image
        (:func:`~graphcal.cameras.camera_from_opencv`).
    flags : int, optional
        ``cv2.calibrateCamera`` flags. Default ``cv2.CALIB_FIX_K3`` (k1, k2, p1, p2: the sixth-order term is
        rarely determined by a plate and tends to fold the model outside the plate's field); pass 0 for all five.
    pixel_size : float, optional
        Sx [m] for the HALCON models (default :data:`graphcal.cameras.DEFAULT_PIXEL_SIZE`).
    refine : bool
        Detect again with the calibrated camera and recalibrate once (perspective-corrected mark centres).
    min_images : int
        Fewest images with the object found (default 3).

    Returns
    -------
    CameraCalibration
        A ``(camera, rms_px)`` tuple with details as attributes (``images``, ``failures``, ...).

    Raises
    ------
    InputError
        Unknown model, images of different sizes, fewer than ``min_images`` detections, OpenCV failing.
    """
    if model not in MODELS:
        raise InputError("model", f"must be one of {MODELS}, got {model!r}")
    if not hasattr(target, "detect") or not hasattr(target, "points"):
        raise InputError("target", f"must be a calibration object (graphcal.plates), got {type(target).__name__}")
    imgs = [_read(im, k) for k, im in enumerate(images)]
    if len(imgs) < min_images:
        raise InputError("images", f"needs at least {min_images} images, got {len(imgs)}")
    sizes = {(im.shape[1], im.shape[0]) for im in imgs if im.ndim >= 2}
    if len(sizes) != 1:
        raise InputError("images", f"must all have the same size, got {sorted(sizes)}")
    ((w, h),) = sizes
    f0 = float(max(w, h))
    camera: CameraModel = PinholeCamera([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]], [0] * 5, w, h)
    flags = cv2.CALIB_FIX_K3 if flags is None else int(flags)
    rounds = 2 if refine else 1
    for _ in range(rounds):
        used, failures, obj_pts, img_pts = [], [], [], []
        for k, im in enumerate(imgs):
            try:
                obs = target.detect(im, camera)
            except GraphcalError as exc:
                failures.append((k, f"detection failed: {exc}"))
                continue
            if obs is None:
                failures.append((k, "target not found"))
                continue
            used.append(k)
            obj_pts.append(np.ascontiguousarray(obs.points_cal, dtype=np.float32))
            img_pts.append(np.ascontiguousarray(obs.pixels, dtype=np.float32).reshape(-1, 1, 2))
        if len(used) < min_images:
            raise InputError(
                "images", f"the target was found in {len(used)} of {len(imgs)} images, at least {min_images} are needed"
            )
        nonplanar = any(np.ptp(p[:, 2]) > 0 for p in obj_pts)
        K0 = None
        call_flags = flags
        if nonplanar:
            K0 = np.array([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]])
            call_flags |= cv2.CALIB_USE_INTRINSIC_GUESS
        try:
            cv_rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj_pts, img_pts, (w, h), K0, None, flags=call_flags)
        except cv2.error as exc:
            raise InputError(
                "images", f"OpenCV's calibrateCamera failed: {str(exc).strip().splitlines()[-1]}"
            ) from None
        dist = np.ravel(dist)[:5]
        pinhole = PinholeCamera(K, dist, w, h)
        camera = pinhole
    conversion = 0.0
    if model == "pinhole":
        result: CameraModel = pinhole
    else:
        kw = {} if pixel_size is None else {"pixel_size": pixel_size}
        result, conversion = camera_from_opencv(K, dist, w, h, model=model, **kw)
    rms = _rms(result, obj_pts, img_pts, rvecs, tvecs)
    return CameraCalibration(
        result,
        rms,
        images=tuple(used),
        failures=tuple(failures),
        opencv_rms_px=float(cv_rms),
        conversion_rms_px=float(conversion),
    )


def _rms(camera: CameraModel, obj_pts, img_pts, rvecs, tvecs) -> float:
    """Reprojection RMS of ``camera`` with each plate pose re-fitted (PnP refinement from OpenCV's pose)."""
    from graphcal.initialize import plate_poses_from_marks

    sq, n = 0.0, 0
    for obj, img, rv, tv in zip(obj_pts, img_pts, rvecs, tvecs):
        pix = img.reshape(-1, 2).astype(float)
        pts = obj.astype(float)
        try:
            pose = plate_poses_from_marks(camera, [pts], [pix])[0]
        except (GraphcalError, cv2.error, np.linalg.LinAlgError):
            pose = np.eye(4)
            pose[:3, :3] = cv2.Rodrigues(rv)[0]
            pose[:3, 3] = np.ravel(tv)
        p_cam = pts @ pose[:3, :3].T + pose[:3, 3]
        d = camera.project(p_cam, check=False) - pix
        sq += float(np.sum(d * d))
        n += len(pix)
    return math.sqrt(sq / n)
