"""Synthetic images of a calibration object: anti-aliased, through any camera model, with optional blur,
noise and an illumination gradient.

The image is the area average of the object's reflectance over each pixel square (a box-filter sensor): pixel
``(col, row)`` covers ``[col - 0.5, col + 0.5] x [row - 0.5, row + 0.5]`` (``(0, 0)`` is the centre of the
top-left pixel, docs/conventions.md). Each sample is the object's reflectance where the sample's line of sight
meets the object's printed face (:class:`~graphcal.plates._drawing.Drawing`), so any camera model (with
distortion, perspective or telecentric) renders exactly as it projects.

Sampling
--------
1. a first classification of every pixel: the shapes' projected outlines filled in painter's order
   (``cv2.fillPoly`` at 1/16 pixel precision), or, where a shape cannot be projected whole (partly behind
   the camera), one sample at every pixel centre;
2. pixels whose 3 x 3 neighbourhood is not uniform (edges) are computed by ``supersampling`` x
   ``supersampling`` samples inside the pixel, averaged: a sheared grid whose n^2 samples have distinct x
   and distinct y coordinates (edges along the pixel rows and columns are resolved to 1/n^2 of a pixel).
   Only these samples decide the grey values of edge pixels; the first pass only tells uniform pixels from
   edge pixels.
Lines of sight are computed exactly on a knot grid every ``_KNOT_STEP`` pixels and interpolated bilinearly
in between (in ideal image coordinates, before the exact ray-plane intersection): the interpolation error is
that of the distortion's curvature over 4 pixels, below 1e-4 pixel for usual lenses (docs/plates.md).
Features thinner than about one pixel can be missed by the first pass (aliasing of sub-pixel details).

Then, in this order: illumination gain ``1 + gx (x - xc) / W + gy (y - yc) / H`` (a linear gradient over the
whole image), Gaussian blur (``sigma`` pixels), additive Gaussian noise (grey levels), rounding to uint8.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.plates._drawing import Circle, Drawing
from graphcal.pose import as_transform

__all__ = ["render", "DEFAULT_SUPERSAMPLING"]

#: Samples per pixel side at edges.
DEFAULT_SUPERSAMPLING = 8
_KNOT_STEP = 4
_CHUNK = 1 << 21  # samples per batch of the second pass
_CIRCLE_POINTS = 128  # boundary points of a projected circle in the first pass
_EDGE_POINTS = 32  # points per polygon edge in the first pass


def _level(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(name, f"must be a finite number, got {value!r}")
    if not 0.0 <= float(value) <= 255.0:
        raise InputError(name, f"must be a grey level in 0..255, got {value}")
    return float(value)


def _nonneg(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(name, f"must be a finite number, got {value!r}")
    if value < 0:
        raise InputError(name, f"must be >= 0, got {value}")
    return float(value)


class _Rays:
    """Lines of sight of a camera, exact at knots every _KNOT_STEP pixels, bilinear in between.

    A ray is ``(ox, oy, 0) + t (a, b, 1)`` in the camera frame: perspective cameras have o = 0 and (a, b) the
    ideal image coordinates; telecentric ones have (a, b) = 0 and o the point in the plane z = 0.
    """

    def __init__(self, camera: CameraModel):
        w, h = camera.width, camera.height
        s = _KNOT_STEP
        self.nx = int(math.ceil((w + 1.0) / s)) + 1
        self.ny = int(math.ceil((h + 1.0) / s)) + 1
        kx = -1.0 + s * np.arange(self.nx)
        ky = -1.0 + s * np.arange(self.ny)
        gx, gy = np.meshgrid(kx, ky)
        pix = np.column_stack([gx.ravel(), gy.ravel()])
        origins, directions = camera.line_of_sight(pix, check=False)
        dz = directions[:, 2]
        self.fields = np.stack(
            [origins[:, 0], origins[:, 1], directions[:, 0] / dz, directions[:, 1] / dz], axis=0
        ).reshape(4, self.ny, self.nx)

    def at(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interpolated (ox, oy, a, b) at pixels (x, y) and their derivatives along x and y: three (4, N)."""
        s = _KNOT_STEP
        fx = (np.asarray(x, dtype=float) + 1.0) / s
        fy = (np.asarray(y, dtype=float) + 1.0) / s
        ix = np.clip(np.floor(fx).astype(np.int64), 0, self.nx - 2)
        iy = np.clip(np.floor(fy).astype(np.int64), 0, self.ny - 2)
        tx = fx - ix
        ty = fy - iy
        flat = self.fields.reshape(4, -1)
        i00 = iy * self.nx + ix
        v00 = np.take(flat, i00, axis=1)
        v01 = np.take(flat, i00 + 1, axis=1)
        v10 = np.take(flat, i00 + self.nx, axis=1)
        v11 = np.take(flat, i00 + self.nx + 1, axis=1)
        top = v00 + (v01 - v00) * tx
        bottom = v10 + (v11 - v10) * tx
        value = top + (bottom - top) * ty
        dx = ((v01 - v00) * (1 - ty) + (v11 - v10) * ty) / s
        dy = (bottom - top) / s
        return value, dx, dy

    def full(self, width: int, height: int) -> np.ndarray:
        """(4, H, W) interpolated (ox, oy, a, b) at every pixel centre (separable bilinear interpolation)."""
        wx = _interp_matrix(width, self.nx)
        wy = _interp_matrix(height, self.ny)
        return np.einsum("yj,fji,xi->fyx", wy, self.fields, wx, optimize=True)


def _interp_matrix(n: int, knots: int) -> np.ndarray:
    """(n, knots) linear-interpolation weights from knots at -1 + s k to pixel centres 0..n-1."""
    s = _KNOT_STEP
    f = (np.arange(n) + 1.0) / s
    i = np.clip(np.floor(f).astype(np.int64), 0, knots - 2)
    t = f - i
    m = np.zeros((n, knots))
    m[np.arange(n), i] = 1.0 - t
    m[np.arange(n), i + 1] = t
    return m


def _grey(drawing: Drawing, ox, oy, a, b, cam_H_obj: np.ndarray, levels) -> np.ndarray:
    """Grey value of the samples whose rays are (ox, oy, 0) + t (a, b, 1) (camera frame)."""
    white, black, background = levels
    rot = cam_H_obj[:3, :3]
    trans = cam_H_obj[:3, 3]
    n = rot[:, 2]
    p0 = trans + n * drawing.z  # a point of the printed face, camera frame
    denom = n[0] * a + n[1] * b + n[2]
    num = float(n @ p0) - n[0] * ox - n[1] * oy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    ok = np.isfinite(t) & (np.abs(denom) > 1e-12) & (t > 0)
    px = ox + t * a - trans[0]
    py = oy + t * b - trans[1]
    pz = t - trans[2]
    qx = rot[0, 0] * px + rot[1, 0] * py + rot[2, 0] * pz
    qy = rot[0, 1] * px + rot[1, 1] * py + rot[2, 1] * pz
    out = np.full(ox.shape, background, dtype=np.float64)
    if ok.any():
        idx = np.flatnonzero(ok)
        refl = drawing.paint(np.column_stack([qx[idx], qy[idx]]))
        inside = np.isfinite(refl)
        out[idx[inside]] = black + (white - black) * refl[inside]
    return out


def _outline(shape) -> np.ndarray:
    """(K, 2) points along a shape's boundary (object frame), dense enough to project curved edges."""
    if isinstance(shape, Circle):
        ang = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_POINTS, endpoint=False)
        return np.column_stack(
            [shape.centre[0] + shape.radius * np.cos(ang), shape.centre[1] + shape.radius * np.sin(ang)]
        )
    v = shape.vertices
    t = np.linspace(0.0, 1.0, _EDGE_POINTS, endpoint=False)[:, None]
    return np.concatenate([v[k] + t * (v[(k + 1) % len(v)] - v[k]) for k in range(len(v))])


def _forward_pass(drawing: Drawing, camera: CameraModel, pose: np.ndarray, levels, shape_hw) -> np.ndarray | None:
    """First pass by filling the projected shapes at pixel resolution (painter's order); None if a shape
    cannot be projected (behind the camera, outside the distortion model's field): then sample instead."""
    white, black, background = levels
    h, w = shape_hw
    img = np.full((h, w), background, dtype=np.float32)
    rot, trans = pose[:3, :3], pose[:3, 3]
    limit = 8.0 * max(w, h)
    for shape in drawing.shapes:
        xy = _outline(shape)
        pts = np.column_stack([xy, np.full(len(xy), drawing.z)]) @ rot.T + trans
        if not camera.valid_mask(pts).all():
            return None
        px = camera.project(pts, check=False)
        if not np.isfinite(px).all() or np.abs(px).max() > limit:
            return None
        grey = black + (white - black) * shape.value
        cv2.fillPoly(img, [np.rint(px * 16.0).astype(np.int32)], float(grey), cv2.LINE_8, 4)
    return img


def _check_front(drawing: Drawing, camera: CameraModel, pose: np.ndarray) -> None:
    """Refuse views of the back of the printed face (a real sheet shows no pattern there)."""
    rot, trans = pose[:3, :3], pose[:3, 3]
    toward_viewer = -1.0 if drawing.front_y_down else 1.0  # object-frame z of the face's outward normal
    if camera.is_telecentric:
        view = rot[2, :]  # the optical axis (camera +z) in the object frame
        front = view[2] * toward_viewer < 0
    else:
        centre = -rot.T @ trans  # camera centre in the object frame
        front = (centre[2] - drawing.z) * toward_viewer > 0
    if not front:
        raise InputError(
            "cam_H_obj",
            "the camera sees the back of the object's printed face (the object frame's z axis points "
            + ("away from" if toward_viewer > 0 else "toward")
            + " the camera); turn the object by 180 degrees about its x axis",
        )


def render(
    obj: Any,
    camera: CameraModel,
    cam_H_obj: Any,
    *,
    white: float = 220.0,
    black: float = 40.0,
    background: float = 110.0,
    supersampling: int = DEFAULT_SUPERSAMPLING,
    blur_sigma: float = 0.0,
    noise_sigma: float = 0.0,
    illumination: tuple[float, float] = (0.0, 0.0),
    seed: int | None = None,
    quantize: bool = True,
) -> np.ndarray:
    """An anti-aliased grey image of a calibration object seen by a camera.

    Parameters
    ----------
    obj : CalibrationObject or Drawing
        What to render (its ``drawing``: shapes in the object frame, metres).
    camera : CameraModel
        Any graphcal camera (distortion included); gives the image size.
    cam_H_obj : (4, 4) array_like or gtsam.Pose3
        The object's pose in the camera frame [m].
    white, black : float
        Grey levels (0..255) of reflectance 1 (the sheet) and 0 (the marks); values in between are mixed
        linearly.
    background : float
        Grey level where a line of sight misses the object.
    supersampling : int
        Samples per pixel side at edges (1..32; 1 = no anti-aliasing).
    blur_sigma : float
        Standard deviation [pixel] of a Gaussian blur applied after sampling (0 = none).
    noise_sigma : float
        Standard deviation [grey levels] of additive Gaussian noise (0 = none).
    illumination : (float, float)
        Linear illumination gradient (gx, gy): relative gain change across the image width and height
        (``(0.2, 0)`` is 10 % darker at the left edge and 10 % brighter at the right edge).
    seed : int, optional
        Seed of the noise generator (default: fresh entropy).
    quantize : bool
        True: round and clip to uint8. False: return the float64 image (noise included, no clipping).

    Returns
    -------
    (H, W) ndarray of uint8 (or float64)
        Row-major image, ``H = camera.height``, ``W = camera.width``.

    Raises
    ------
    InputError
        Bad levels or options, or a pose from which the camera would see the back of the printed face.
    """
    drawing = obj if isinstance(obj, Drawing) else getattr(obj, "drawing", None)
    if not isinstance(drawing, Drawing):
        raise InputError("obj", f"must be a calibration object or a Drawing, got {type(obj).__name__}")
    if not isinstance(camera, CameraModel):
        raise InputError("camera", f"must be a graphcal.cameras.CameraModel, got {type(camera).__name__}")
    pose = as_transform(cam_H_obj, "cam_H_obj")
    levels = (_level("white", white), _level("black", black), _level("background", background))
    if isinstance(supersampling, (bool, np.bool_)) or not isinstance(supersampling, numbers.Integral):
        raise InputError("supersampling", f"must be an integer, got {supersampling!r}")
    n_ss = int(supersampling)
    if not 1 <= n_ss <= 32:
        raise InputError("supersampling", f"must be in 1..32, got {n_ss}")
    blur = _nonneg("blur_sigma", blur_sigma)
    noise = _nonneg("noise_sigma", noise_sigma)
    try:
        gx, gy = (float(v) for v in illumination)
    except (TypeError, ValueError):
        raise InputError("illumination", f"must be two numbers (gx, gy), got {illumination!r}") from None
    if not (math.isfinite(gx) and math.isfinite(gy)) or abs(gx) >= 2 or abs(gy) >= 2:
        raise InputError("illumination", f"must be two finite numbers in (-2, 2), got {illumination!r}")

    _check_front(drawing, camera, pose)
    w, h = camera.width, camera.height
    rays = _Rays(camera)
    first = _forward_pass(drawing, camera, pose, levels, (h, w))
    if first is None:
        fields = rays.full(w, h)  # (4, H, W)
        img = _grey(drawing, *(f.ravel() for f in fields), pose, levels).reshape(h, w)
        del fields
    else:
        img = first.astype(np.float64)
    if n_ss > 1 or first is not None:
        _supersample_edges(img, drawing, rays, pose, levels, n_ss)
    if gx or gy:
        gain = 1.0 + gx * (np.arange(w) - (w - 1) / 2.0) / w
        gain = gain[None, :] + gy * ((np.arange(h) - (h - 1) / 2.0) / h)[:, None]
        img = img * gain
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), sigmaX=blur, sigmaY=blur, borderType=cv2.BORDER_REPLICATE)
    if noise > 0:
        rng = np.random.default_rng(seed)
        img = img + rng.normal(0.0, noise, img.shape)
    if not quantize:
        return img
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _supersample_edges(img: np.ndarray, drawing: Drawing, rays, pose: np.ndarray, levels, n_ss: int) -> None:
    """Replace, in place, every pixel next to an edge of ``img`` by the mean of ``n_ss`` x ``n_ss`` sub-samples."""
    f32 = img.astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    edge = (cv2.dilate(f32, kernel) - cv2.erode(f32, kernel)) > 0
    ey, ex = np.nonzero(edge)
    if not ey.size:
        return
    # Sub-samples from the pixel-centre rays and their first derivatives (the interpolated rays are linear in x
    # and y to far below the sampling step).
    n_ss = max(n_ss, 1)
    # A sheared n x n grid ("n-rooks"): all n^2 samples have distinct x and distinct y coordinates, evenly spaced
    # by 1/n^2, so edges along the pixel rows or columns are resolved to 1/n^2 too.
    i, j = np.meshgrid(np.arange(n_ss), np.arange(n_ss))
    ox = ((i + (j + 0.5) / n_ss) / n_ss - 0.5).ravel()
    oy = ((j + (i + 0.5) / n_ss) / n_ss - 0.5).ravel()
    per = ox.size
    step = max(1, _CHUNK // per)
    sums = np.empty(ey.size)
    for start in range(0, ey.size, step):
        sl = slice(start, start + step)
        f0, fx, fy = rays.at(ex[sl], ey[sl])
        sub = f0[:, :, None] + fx[:, :, None] * ox[None, None, :] + fy[:, :, None] * oy[None, None, :]
        sub = sub.reshape(4, -1)
        sums[sl] = _grey(drawing, *sub, pose, levels).reshape(-1, per).mean(axis=1)
    img[ey, ex] = sums
