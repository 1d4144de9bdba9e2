"""The interface every calibration object implements: its 3D points, detection in an image, printing.

A calibration object has its own frame (metres) and a fixed list of points in it (``points``, (N, 3)). Its
``detect(image, camera)`` finds those points in an image and returns a :class:`graphcal.problem.Observation`
whose rows are in the object's point order (a subset of them for objects that allow partial views, such as
ChArUco boards), or None when the object is not found. Pixels are ``(x, y) = (column, row)`` with ``(0, 0)``
the centre of the top-left pixel (docs/conventions.md). ``detect_with_pose`` also returns the object's pose in
the camera frame, ``cam_H_obj`` (4 x 4, metres), from PnP on the detected points (perspective cameras).

Images are numpy arrays: (H, W) grey or (H, W, 3) colour (BGR as OpenCV reads them; converted to grey),
``uint8`` or ``uint16`` (scaled to 0..255) or float (read as grey levels 0..255). The image size must be the
camera's.

The point order never depends on the view: objects that look alike when turned carry an orientation cue
(HALCON's corner triangle, RCT's big dot, a chessboard whose two counts differ in parity, the staggering of
an asymmetric circle grid, ArUco identities); objects without one are rejected when they are constructed.
"""

from __future__ import annotations

import functools
import math
import numbers
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import GraphcalError, InputError
from graphcal.initialize import plate_poses_from_marks
from graphcal.plates._drawing import Drawing, write_pdf, write_svg
from graphcal.problem import Observation

__all__ = ["CalibrationObject", "as_gray", "as_gray_u8", "reprojection_rms", "pnp_pose", "transform_points"]

#: The words of the error for an image whose size is not the camera's: the data-set loader finds it among the
#: per-image failures (every image of that size: the camera entry is another camera's; datasets.detection).
CAMERA_SIZE_MISMATCH = "pixels but the camera is"


def _image_array(image: Any, parameter: str) -> np.ndarray:
    """The image as a checked array: (H, W) or (H, W, 3), numbers, at least 8 x 8 pixels (InputError else)."""
    if isinstance(image, np.ndarray):
        arr = image
    else:
        try:
            arr = np.asarray(image)
        except (TypeError, ValueError) as exc:
            raise InputError(parameter, f"must be an image array ({exc})") from None
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(parameter, f"must hold numbers (uint8, uint16 or float), got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = arr[:, :, :3]
    elif arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    elif arr.ndim != 2:
        raise InputError(parameter, f"must have shape (H, W) or (H, W, 3), got {arr.shape}")
    if arr.shape[0] < 8 or arr.shape[1] < 8:
        raise InputError(parameter, f"is too small ({arr.shape[1]} x {arr.shape[0]} pixels)")
    return arr


def as_gray(image: Any, parameter: str = "image") -> np.ndarray:
    """The image as (H, W) float32 grey levels (0..255).

    Parameters
    ----------
    image : (H, W) or (H, W, 3|4) array_like
        uint8; uint16 (divided by 257); float or other integers (taken as grey levels 0..255). Colour images
        are converted with OpenCV's BGR weights (alpha ignored).
    parameter : str
        The caller's name for the image, for error messages.

    Returns
    -------
    (H, W) ndarray of float32
    """
    arr = _image_array(image, parameter)
    if arr.dtype == np.uint16:
        f = arr.astype(np.float32) / np.float32(257.0)
    elif arr.dtype == np.uint8 and arr.flags.c_contiguous:
        f = cv2.add(arr, (0.0, 0.0, 0.0, 0.0), dtype=cv2.CV_32F)  # exact, and a few times faster than astype
    else:
        f = arr.astype(np.float32)
    if not np.issubdtype(arr.dtype, np.integer) and not np.isfinite(f).all():
        raise InputError(parameter, "contains NaN or infinite values")
    if f.ndim == 3:
        f = cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(f)


def as_gray_u8(image: Any, parameter: str = "image") -> np.ndarray:
    """The image as (H, W) uint8 grey levels, for detectors that see only 8-bit images (chessboard, ChArUco).

    A uint8 grey image is returned as it is and a uint8 colour image converted by OpenCV's 8-bit BGR -> grey
    (its fixed-point weights: a level may differ by one from rounding :func:`as_gray`'s float conversion);
    other images are ``to_uint8(as_gray(image))``. Checks as :func:`as_gray`.
    """
    arr = _image_array(image, parameter)
    if arr.dtype != np.uint8:
        return to_uint8(as_gray(arr, parameter))
    if arr.ndim == 3:
        return cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(arr)


def to_uint8(gray: np.ndarray) -> np.ndarray:
    """float grey levels (H, W) -> uint8 (rounded half to even, clipped to 0..255), for the OpenCV detectors;
    a uint8 image as it is."""
    if gray.dtype == np.uint8:
        return gray
    if gray.dtype == np.float32:
        # Negative levels to 0, then OpenCV's saturating round: np.clip(np.rint(gray), 0, 255) in two passes.
        return cv2.convertScaleAbs(cv2.threshold(gray, 0.0, 0.0, cv2.THRESH_TOZERO)[1])
    return np.clip(np.rint(gray), 0, 255).astype(np.uint8)


def check_camera(camera: Any, gray: np.ndarray, parameter: str = "camera") -> CameraModel:
    """The camera, checked against the image size."""
    if not isinstance(camera, CameraModel):
        raise InputError(parameter, f"must be a graphcal.cameras.CameraModel, got {type(camera).__name__}")
    h, w = gray.shape
    if (camera.width, camera.height) != (w, h):
        raise InputError(
            "image", f"is {w} x {h} {CAMERA_SIZE_MISMATCH} {camera.width} x {camera.height} (width x height)"
        )
    return camera


def transform_points(cam_H_obj: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Object-frame points (N, 3) -> camera frame (N, 3)."""
    return points @ cam_H_obj[:3, :3].T + cam_H_obj[:3, 3]


def pnp_pose(camera: CameraModel, points_obj: np.ndarray, pixels: np.ndarray) -> np.ndarray | None:
    """The object's pose in the camera frame by PnP (any perspective camera model), or None if PnP fails.

    Parameters
    ----------
    camera : CameraModel
        Perspective camera.
    points_obj : (N, 3) float
        Object points [m], object frame; N >= 4.
    pixels : (N, 2) float
        Their image points (x = col, y = row).

    Returns
    -------
    (4, 4) ndarray or None
        ``cam_H_obj`` [m].
    """
    try:
        return plate_poses_from_marks(camera, [points_obj], [pixels])[0]
    except (GraphcalError, cv2.error, np.linalg.LinAlgError):
        return None


def reprojection_rms(camera: CameraModel, observation: Observation, cam_H_obj: Any) -> float:
    """RMS distance [pixel] between an observation's pixels and its points projected with a pose.

    Parameters
    ----------
    camera : CameraModel
    observation : Observation
        Object points (object frame, m) and pixels (x = col, y = row).
    cam_H_obj : (4, 4) array_like
        The object's pose in the camera frame [m].

    Returns
    -------
    float
        ``sqrt(mean(|pixel - project(cam_H_obj * point)|^2))`` over the points, pixels.
    """
    h = np.asarray(cam_H_obj, dtype=float)
    if h.shape != (4, 4):
        raise InputError("cam_H_obj", f"must be 4 x 4, got shape {h.shape}")
    proj = camera.project(transform_points(h, observation.points_cal))
    d = proj - observation.pixels
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def check_count(name: str, value: Any, minimum: int = 2) -> int:
    """An integer count >= ``minimum`` (marks per row, ...), or InputError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or value != int(value):
        raise InputError(name, f"must be an integer, got {value!r}")
    if int(value) < minimum:
        raise InputError(name, f"must be >= {minimum}, got {int(value)}")
    return int(value)


#: The largest length of a plate, metres: beyond it a length is a unit mix-up or a corrupt number (and a plate
#: drawn at that size would take minutes to render or overflow).
MAX_PLATE_LENGTH = 100.0


def check_length(name: str, value: Any, allow_zero: bool = False) -> float:
    """A finite length > 0 (>= 0 with ``allow_zero``) and at most :data:`MAX_PLATE_LENGTH`, metres, or InputError
    naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(name, f"must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        raise InputError(name, f"must be > 0, got {value}")
    if value > MAX_PLATE_LENGTH:
        raise InputError(name, f"must be at most {MAX_PLATE_LENGTH:g} m, got {float(value):.4g} m (the wrong unit?)")
    return float(value)


class CalibrationObject(ABC):
    """A planar calibration object: points in its frame, detection, printing.

    Attributes
    ----------
    name : str
        A short human-readable description ("HALCON 7x7 plate, 12.5 mm", ...).
    points : (N, 3) ndarray of float
        The object's points in its own frame [m], in the order every detection reports them.
    """

    name: str
    points: np.ndarray
    #: True: ``_detect`` gets the image as uint8 grey levels (:func:`as_gray_u8`: objects found and refined by
    #: OpenCV's 8-bit detectors alone), else as float32 (:func:`as_gray`).
    _uint8_detection: bool = False

    # ------------------------------------------------------------------ to implement
    @property
    @abstractmethod
    def drawing(self) -> Drawing:
        """The printed appearance: filled shapes in the object's z = 0 plane (renderer and vector files)."""

    @abstractmethod
    def _detect(self, gray: np.ndarray, camera: CameraModel) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
        """Find the object: (indices into self.points, pixels (M, 2), cam_H_obj or None), or None."""

    # ------------------------------------------------------------------ frame facts
    @property
    def z_toward_viewer(self) -> bool:
        """True if the object's z axis points out of its printed face (toward a camera that sees it)."""
        return False

    @property
    def num_points(self) -> int:
        return len(self.points)

    # ------------------------------------------------------------------ public API
    def detect(self, image: Any, camera: CameraModel) -> Observation | None:
        """Find the object's points in an image.

        Parameters
        ----------
        image : (H, W) or (H, W, 3) array
            Grey or BGR image, the camera's size (see :func:`as_gray` for the accepted types).
        camera : CameraModel
            The camera that took the image (its distortion is used for the sub-pixel corrections and PnP).

        Returns
        -------
        Observation or None
            ``points_cal`` (M, 3) [m] in the object frame, in the object's point order (all points, or the
            detected subset for objects that allow partial views), and their ``pixels`` (M, 2) as
            (x = column, y = row). None if the object is not found.
        """
        found = self._observe(image, camera)
        return None if found is None else found[0]

    def detect_with_pose(self, image: Any, camera: CameraModel) -> tuple[Observation, np.ndarray] | None:
        """Find the object and its pose in the camera frame.

        Parameters
        ----------
        image, camera
            As in :meth:`detect`. The camera must be perspective (PnP).

        Returns
        -------
        (Observation, (4, 4) ndarray) or None
            The observation as :meth:`detect` returns it and ``cam_H_obj``, the object's pose in the camera
            frame [m] (PnP on the detected points, refined by Levenberg-Marquardt). None if not found.

        Raises
        ------
        InputError
            For a telecentric camera (no perspective PnP), besides bad input.
        """
        found = self._observe(image, camera)
        if found is None:
            return None
        obs, pose = found
        if pose is None:
            if camera.is_telecentric:
                raise InputError(
                    "camera", "the object's pose needs a perspective camera (PnP); this one is telecentric"
                )
            pose = pnp_pose(camera, obs.points_cal, obs.pixels)
            if pose is None:
                return None
        return obs, pose

    def _observe(self, image: Any, camera: CameraModel) -> tuple[Observation, np.ndarray | None] | None:
        gray = as_gray_u8(image) if self._uint8_detection else as_gray(image)
        camera = check_camera(camera, gray)
        found = self._detect(gray, camera)
        if found is None:
            return None
        idx, pixels, pose = found
        if len(idx) < 4:
            return None
        points = self.points[np.asarray(idx, dtype=int)]
        return Observation(points, np.asarray(pixels, dtype=float)), pose

    def project(self, camera: CameraModel, cam_H_obj: Any) -> np.ndarray:
        """Where the object's points fall in an image.

        Parameters
        ----------
        camera : CameraModel
        cam_H_obj : (4, 4) array_like
            The object's pose in the camera frame [m].

        Returns
        -------
        (N, 2) ndarray
            Pixels (x = col, y = row) of all ``points``, in their order (the camera's projection, distortion
            included).
        """
        h = np.asarray(cam_H_obj, dtype=float)
        return camera.project(transform_points(h, self.points))

    def to_svg(self, path: Any, *, overwrite: bool = False) -> Path:
        """Write the object as an SVG file at true scale (1 user unit = 1 mm; print at 100 %).

        Parameters
        ----------
        path : str or os.PathLike
            Target file; its folder must exist.
        overwrite : bool
            False (default): an existing file is never replaced (InputError).

        Returns
        -------
        pathlib.Path
            The file written (atomically: a temporary file replaced into place).
        """
        return write_svg(self.drawing, path, overwrite=overwrite)

    def to_pdf(self, path: Any, *, overwrite: bool = False) -> Path:
        """Write the object as a one-page PDF at true scale (page = object + 10 mm margins; print at 100 %).

        Parameters
        ----------
        path : str or os.PathLike
            Target file; its folder must exist.
        overwrite : bool
            False (default): an existing file is never replaced (InputError).

        Returns
        -------
        pathlib.Path
        """
        return write_pdf(self.drawing, path, overwrite=overwrite)

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {self.name}, {self.num_points} points>"


# ============================================================================================ grid order
def grid_candidates(grid_img: np.ndarray, model_xy: np.ndarray, z_toward_viewer: bool, tolerance_px: float):
    """The orderings of a detected grid that are consistent with the model's geometry and handedness.

    Parameters
    ----------
    grid_img : (R, C, 2) float
        Detected image points arranged as a grid, in an unknown one of the grid's symmetric orders.
    model_xy : (R, C, 2) float
        The model points (object frame x, y) in the object's own order.
    z_toward_viewer : bool
        The object's z axis points toward the camera (its image is mirrored relative to its (x, y) frame
        drawn with y down).
    tolerance_px : float
        Largest RMS residual [pixel] of the homography model -> image for a candidate to count.

    Returns
    -------
    list of ((R * C,) int ndarray, (3, 3) ndarray)
        For each surviving candidate (a flip or rotation of the input grid): ``perm`` such that
        ``grid_img.reshape(-1, 2)[perm]`` lists the image points in the object's order, and the homography
        object (x, y) -> image.
    """
    r, c = grid_img.shape[:2]
    transforms = [
        lambda g: g,
        lambda g: g[::-1, ::-1],
        lambda g: g[::-1, :],
        lambda g: g[:, ::-1],
    ]
    if r == c:
        transforms += [lambda g, t=t: t(np.transpose(g)) for t in list(transforms)]
    flat = grid_img.reshape(-1, 2).astype(np.float64)
    index = np.arange(r * c).reshape(r, c)
    model = model_xy.reshape(-1, 2).astype(np.float64)
    centre = model.mean(axis=0)
    span = float(np.ptp(model, axis=0).max()) or 1.0
    want = -1.0 if z_toward_viewer else 1.0
    e = 1e-3 * span
    probe = np.array([centre, centre + [e, 0.0], centre + [0.0, e]])
    out = []
    first: np.ndarray | None = None
    for t in transforms:
        perm = np.ascontiguousarray(t(index)).ravel()
        if perm.size != model.shape[0]:
            continue
        cand = flat[perm]
        h = None
        if first is not None:
            # A reordering that is a symmetry of the model (an affine map taking each model point to the one
            # it is reordered to) has the first order's homography composed with that map: the least-squares
            # fit of the same pairs (equal to rounding), without a second fit.
            affine = _lattice_symmetry(model.tobytes(), perm.tobytes(), span)
            if affine is not None:
                h = first @ affine
                h = h / h[2, 2]
        if h is None:
            h, _ = cv2.findHomography(model, cand, 0)
            if h is None:
                continue
            if first is None and np.array_equal(perm, index.ravel()):
                first = h
        # Handedness first (three points), then the residual of all.
        p = _apply_h(h, probe)
        det = (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0])
        if not det * want > 0:
            continue
        mapped = _apply_h(h, model)
        rms = float(np.sqrt(np.mean(np.sum((mapped - cand) ** 2, axis=1))))
        if rms <= tolerance_px:
            out.append((perm, h))
    return out


@functools.lru_cache(maxsize=64)
def _lattice_symmetry(model_bytes: bytes, perm_bytes: bytes, span: float) -> np.ndarray | None:
    """The affine map (3, 3) taking every model point k (N, 2 float64, as bytes) to model point perm[k] (N int,
    as bytes), or None if there is none (to 1e-9 of the model's span). Cached: an object's model and orders are
    the same in every image. (Read-only result.)"""
    model = np.frombuffer(model_bytes, dtype=np.float64).reshape(-1, 2)
    perm = np.frombuffer(perm_bytes, dtype=np.intp)
    src = np.column_stack([model, np.ones(len(model))])
    a, *_ = np.linalg.lstsq(src, model[perm], rcond=None)
    if not np.abs(src @ a - model[perm]).max() <= 1e-9 * span:
        return None
    out = np.eye(3)
    out[:2, :] = a.T
    out.setflags(write=False)
    return out


def _apply_h(h: np.ndarray, xy: np.ndarray) -> np.ndarray:
    p = np.column_stack([xy, np.ones(len(xy))]) @ h.T
    return p[:, :2] / p[:, 2:3]


def sample_mean(gray: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    """Mean grey value in a small disc around each image point (x, y); NaN outside the image."""
    h, w = gray.shape
    rad = max(1, int(round(radius)))
    out = np.full(len(points), np.nan)
    yy, xx = np.mgrid[-rad : rad + 1, -rad : rad + 1]
    disc = (xx * xx + yy * yy) <= rad * rad
    dy, dx = yy[disc], xx[disc]
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    finite = np.isfinite(pts).all(axis=1)
    xi = np.zeros(len(pts), dtype=int)
    yi = np.zeros(len(pts), dtype=int)
    xi[finite], yi[finite] = np.rint(pts[finite, 0]), np.rint(pts[finite, 1])
    ok = finite & (xi - rad >= 0) & (yi - rad >= 0) & (xi + rad < w) & (yi + rad < h)
    if ok.any():
        # The disc's pixels in row-major order, one row per point.
        values = gray[yi[ok, None] + dy[None, :], xi[ok, None] + dx[None, :]]
        out[ok] = values.mean(axis=1)
    return out
