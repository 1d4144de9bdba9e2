"""Conversions between HALCON's camera models and OpenCV's pinhole model (K and (k1, k2, p1, p2, k3)).

HALCON's models map distorted to undistorted, OpenCV's undistorted to distorted: with distortion there is no exact
equivalent either way, so each conversion fits over a grid of pixels covering the image and reports the RMS pixel
residual of the fit (docs/camera-models.md, section 10).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from graphcal.cameras._checks import _positive
from graphcal.cameras.base import CameraModel
from graphcal.cameras.halcon_models import DivisionCamera, PolynomialCamera, _HalconCamera
from graphcal.cameras.halcon_tuples import camera_from_halcon
from graphcal.cameras.pinhole import DEFAULT_PIXEL_SIZE, PinholeCamera
from graphcal.errors import InputError, UnsupportedModelError

__all__ = ["camera_to_opencv", "camera_from_opencv"]


def _grid_pixels(width: int, height: int, nx: int = 41, ny: int = 31) -> np.ndarray:
    """(nx * ny, 2) pixels (x, y) on a regular grid from pixel 0 to the last pixel, corners included."""
    xs = np.linspace(0.0, width - 1.0, nx)
    ys = np.linspace(0.0, height - 1.0, ny)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def _rms_px(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1)))) if len(d) else 0.0


def camera_to_opencv(camera: CameraModel) -> tuple[np.ndarray, np.ndarray, float]:
    """OpenCV's K and (k1, k2, p1, p2, k3) for a camera, with the RMS pixel residual of the approximation.

    Parameters
    ----------
    camera : CameraModel or HALCON tuple
        A perspective camera (a HALCON tuple is converted with :func:`camera_from_halcon`).

    Returns
    -------
    K : (3, 3) ndarray
        ``[[focus / sx, 0, cx], [0, focus / sy, cy], [0, 0, 1]]`` (same pixel convention, no shift).
    dist : (5,) ndarray
        ``(k1, k2, p1, p2, k3)``: zeros for a distortion-free camera; otherwise the linear least-squares fit
        over a 41 x 31 grid of pixels covering the image (K held fixed). HALCON's models map distorted to
        undistorted, OpenCV's undistorted to distorted, so a distorted HALCON camera has no exact equivalent.
    residual_px : float
        RMS over the grid of the distance [pixel] between ``cv2.projectPoints`` with (K, dist) of points on
        the grid pixels' lines of sight and the grid pixels themselves; 0.0 when exact (no distortion, or a
        PinholeCamera).

    Raises
    ------
    UnsupportedModelError
        For telecentric cameras (OpenCV has no telecentric model).
    """
    camera = camera_from_halcon(camera, "camera")
    if isinstance(camera, PinholeCamera):
        return np.array(camera.K), np.array(camera.dist), 0.0
    if camera.is_telecentric:
        raise UnsupportedModelError("camera", "OpenCV's pinhole model has no telecentric equivalent")
    assert isinstance(camera, _HalconCamera)
    f = camera.focus  # type: ignore[attr-defined]
    fx, fy = f / camera.sx, f / camera.sy
    K = np.array([[fx, 0.0, camera.cx], [0.0, fy, camera.cy], [0.0, 0.0, 1.0]])
    dist = np.zeros(5)
    if (isinstance(camera, DivisionCamera) and camera.kappa == 0.0) or (
        isinstance(camera, PolynomialCamera) and camera._zero
    ):
        return K, dist, 0.0
    grid = _grid_pixels(camera.width, camera.height)
    ud = (grid[:, 0] - camera.cx) * camera.sx
    vd = (grid[:, 1] - camera.cy) * camera.sy
    u, v, okd = camera._undistort(ud, vd)  # grid pixels without a line of sight are left out
    ok = np.ones(len(grid), bool) if okd is None else okd
    xn = u[ok] / f
    yn = v[ok] / f
    xt = (grid[ok, 0] - camera.cx) / fx
    yt = (grid[ok, 1] - camera.cy) / fy
    r2 = xn * xn + yn * yn
    # Rows for (k1, k2, p1, p2, k3); each residual weighted by fx or fy, so the fit minimises pixel errors.
    ax = np.column_stack([xn * r2, xn * r2 * r2, 2 * xn * yn, r2 + 2 * xn * xn, xn * r2**3]) * fx
    ay = np.column_stack([yn * r2, yn * r2 * r2, r2 + 2 * yn * yn, 2 * xn * yn, yn * r2**3]) * fy
    a = np.vstack([ax, ay])
    rhs = np.concatenate([(xt - xn) * fx, (yt - yn) * fy])
    dist = np.linalg.lstsq(a, rhs, rcond=None)[0]
    fitted = PinholeCamera(K, dist, camera.width, camera.height)
    pts = np.column_stack([xn, yn, np.ones_like(xn)])  # points on the grid pixels' lines of sight
    residual = _rms_px(fitted.project(pts, check=False), grid[ok])
    return K, dist, residual


def camera_from_opencv(
    K: Any,
    dist: Any,
    width: int,
    height: int,
    *,
    model: str = "division",
    pixel_size: float = DEFAULT_PIXEL_SIZE,
) -> tuple[CameraModel, float]:
    """A HALCON camera (division or polynomial) from OpenCV's K and distortion, with the fit's RMS residual.

    Parameters
    ----------
    K : (3, 3) array_like of float
        OpenCV camera matrix [pixel], no skew.
    dist : array_like of float
        ``(k1, k2, p1, p2, k3)`` (shorter vectors are padded with 0).
    width, height : int
        Image size [pixel].
    model : {'division', 'polynomial'}
        The HALCON distortion model to fit.
    pixel_size : float
        Sx [m] (OpenCV has no pixel size). Focus = fx * Sx, Sy = Focus / fy. Default DEFAULT_PIXEL_SIZE (5 um).

    Returns
    -------
    camera : DivisionCamera or PolynomialCamera
        Exact (kappa / K1..P2 = 0) when dist is all zero; otherwise the least-squares fit of the distortion
        coefficients (focus and principal point held at OpenCV's), over a 41 x 31 grid of pixels covering the
        image.
    residual_px : float
        RMS over the grid [pixel] of the distance between the HALCON camera's projection of points on OpenCV's
        lines of sight through the grid pixels and the grid pixels; 0.0 when exact.
    """
    if model not in ("division", "polynomial"):
        raise InputError("model", f"must be 'division' or 'polynomial', got {model!r}")
    sx = _positive("pixel_size", pixel_size)
    cv = PinholeCamera(K, dist, width, height)
    focus = cv.fx * sx
    sy = focus / cv.fy
    if cv._zero:
        return cv._distortion_free_halcon(model, sx), 0.0
    common = dict(focus=focus, sx=sx, sy=sy, cx=cv.cx, cy=cv.cy, width=cv.width, height=cv.height)
    grid = _grid_pixels(cv.width, cv.height)
    xn, yn = cv._back_project(grid, check=False)
    ok = cv.valid_mask(np.column_stack([xn, yn, np.ones_like(xn)]))
    grid, xn, yn = grid[ok], xn[ok], yn[ok]
    rays = np.column_stack([xn, yn, np.ones_like(xn)])
    # Linear start in the undistorted plane, in focal-length units (well conditioned), then a pixel-space refit.
    ud = (grid[:, 0] - cv.cx) / cv.fx  # distorted image plane / focus
    vd = (grid[:, 1] - cv.cy) / cv.fy
    r2 = ud * ud + vd * vd
    if model == "division":
        # u = u_d / (1 + kappa r_d^2)  =>  kappa' r_d^2 u = u_d - u
        a = np.concatenate([r2 * xn, r2 * yn])[:, None]
    else:
        a = np.vstack(
            [
                np.column_stack([ud * r2, ud * r2 * r2, ud * r2**3, r2 + 2 * ud * ud, 2 * ud * vd]),
                np.column_stack([vd * r2, vd * r2 * r2, vd * r2**3, 2 * ud * vd, r2 + 2 * vd * vd]),
            ]
        )
    rhs = np.concatenate([ud - xn, vd - yn]) if model == "division" else np.concatenate([xn - ud, yn - vd])
    start = np.linalg.lstsq(a, rhs, rcond=None)[0]
    f2 = focus * focus
    scale = (
        np.array([1 / f2]) if model == "division" else np.array([1 / f2, 1 / f2**2, 1 / f2**3, 1 / focus, 1 / focus])
    )

    def build(p_norm):
        c = p_norm * scale
        if model == "division":
            return DivisionCamera(kappa=c[0], **common)
        return PolynomialCamera(k1=c[0], k2=c[1], k3=c[2], p1=c[3], p2=c[4], **common)

    def residuals(p_norm):
        return (build(p_norm).project(rays, check=False) - grid).ravel()

    from scipy.optimize import least_squares

    fit = least_squares(residuals, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    camera = build(fit.x)
    return camera, _rms_px(camera.project(rays, check=False), grid)
