"""OpenCV's and ROS's pinhole camera with the (k1, k2, p1, p2, k3) distortion ('plumb_bob').

Pixels ``(x, y) = (u, v)`` as OpenCV; camera-frame points in any length unit (the projection uses x/z, y/z only).
The formulas and valid fields are in docs/camera-models.md (sections 3, 5, 6).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from graphcal.cameras._checks import (
    _as_array,
    _check_planes,
    _focal_pixels,
    _pixel_coordinate,
    _positive,
    _raise_invalid,
    _size,
)
from graphcal.cameras.base import CameraModel
from graphcal.cameras.distortion import FOLD_MARGIN, NEWTON_TOLERANCE, brown, brown_inverse, fold_radius
from graphcal.cameras.halcon_models import DivisionCamera, PolynomialCamera
from graphcal.cameras.parameter_jacobians import pinhole_parameter_jacobian
from graphcal.errors import InputError, UnsupportedModelError

__all__ = ["PinholeCamera", "DEFAULT_PIXEL_SIZE"]

#: Pixel pitch [m] that camera_from_opencv gives a HALCON camera when the caller does not say (OpenCV's K has no
#: pixel size; the choice scales Focus, Sx, Sy and the distortion coefficients together, not the projection).
DEFAULT_PIXEL_SIZE = 5e-6


class PinholeCamera(CameraModel):
    """OpenCV's / ROS's pinhole camera with the (k1, k2, p1, p2, k3) distortion ('plumb_bob').

    Projection as ``cv2.projectPoints``: ``x' = X/Z, y' = Y/Z``, ``r^2 = x'^2 + y'^2``,
    ``x'' = x' (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x' y' + p2 (r^2 + 2 x'^2)``,
    ``y'' = y' (...) + p1 (r^2 + 2 y'^2) + 2 p2 x' y'``, ``u = fx x'' + cx``, ``v = fy y'' + cy``.

    Parameters
    ----------
    K : (3, 3) array_like of float
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels; fx, fy > 0; no skew.
    dist : array_like of float
        Up to five values ``(k1, k2, p1, p2, k3)``; missing values are 0. Longer OpenCV vectors (rational,
        thin-prism, tilt terms) are accepted only if the extra terms are 0.
    width, height : int
        Image size [pixel].

    Notes
    -----
    Pixels ``(x, y) = (u, v)`` as OpenCV. Points project only with z > 0 and inside the valid field (the
    radial map still increasing: a distortion polynomial folds back at large radii, where OpenCV silently
    returns wrong pixels).
    """

    def __init__(self, K, dist, width, height):
        try:
            k = np.array(K, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError("K", f"must be a 3x3 matrix of numbers ({exc})") from None
        if k.shape != (3, 3):
            raise InputError("K", f"must be 3x3, got shape {k.shape}")
        if not np.isfinite(k).all():
            raise InputError("K", "contains a non-finite value")
        if k[0, 0] <= 0 or k[1, 1] <= 0:
            raise InputError("K", f"fx and fy must be > 0, got {k[0, 0]} and {k[1, 1]}")
        _focal_pixels("K", max(k[0, 0], k[1, 1]), "fx" if k[0, 0] >= k[1, 1] else "fy")
        _pixel_coordinate("K", k[0, 2])
        _pixel_coordinate("K", k[1, 2])
        if k[0, 1] != 0.0:
            raise InputError("K", f"skew K[0, 1] must be 0 (cv2.projectPoints ignores it), got {k[0, 1]}")
        if k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
            # The transpose has the form (cx, cy in the last row): a K written row for column.
            transposed = k[0, 1] == k[1, 0] == k[0, 2] == k[1, 2] == 0 and k[2, 2] == 1 and (k[2, 0] or k[2, 1])
            hint = " (transposed? cx and cy belong in the last column: pass K.T)" if transposed else ""
            raise InputError("K", f"must have the form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k.tolist()}{hint}")
        self.K = k
        self.K.setflags(write=False)
        try:
            d = np.array(dist, dtype=np.float64).ravel()
        except (TypeError, ValueError) as exc:
            raise InputError("dist", f"must be a sequence of numbers ({exc})") from None
        if not np.isfinite(d).all():
            raise InputError("dist", f"contains a non-finite value: {d.tolist()}")
        if d.size > 5:
            if np.any(d[5:] != 0):
                raise UnsupportedModelError(
                    "dist",
                    f"OpenCV's rational / thin-prism / tilted terms (values 6..{d.size}) are not supported; "
                    "only (k1, k2, p1, p2, k3)",
                )
            d = d[:5]
        self.dist = np.zeros(5)
        self.dist[: d.size] = d
        self.dist.setflags(write=False)
        self.width = _size("width", width)
        self.height = _size("height", height)
        self.fx, self.fy = float(k[0, 0]), float(k[1, 1])
        self.cx, self.cy = float(k[0, 2]), float(k[1, 2])
        self.k1, self.k2, self.p1, self.p2, self.k3 = (float(v) for v in self.dist)
        self._coeffs = (self.k1, self.k2, self.k3, self.p2, self.p1)  # brown's (k1, k2, k3, a, b)
        self._zero = not any(self._coeffs)
        fold = fold_radius(self.k1, self.k2, self.k3)
        self._fold_n = FOLD_MARGIN * fold  # normalised undistorted radius limit
        if math.isfinite(fold):
            rho = self._fold_n**2
            self._fold_d = self._fold_n * (1.0 + rho * (self.k1 + rho * (self.k2 + rho * self.k3)))
        else:
            self._fold_d = math.inf
        du = max(abs(self.cx + 0.5), abs(self.width - 0.5 - self.cx)) / self.fx
        dv = max(abs(self.cy + 0.5), abs(self.height - 0.5 - self.cy)) / self.fy
        self._plane_radius = math.hypot(du, dv)

    @property
    def is_telecentric(self) -> bool:
        return False

    @staticmethod
    def _fields():
        return ("K", "dist", "width", "height")

    def _key(self):
        return (tuple(self.K.ravel()), tuple(self.dist), self.width, self.height)

    def parameters(self) -> dict:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "k1": self.k1,
            "k2": self.k2,
            "p1": self.p1,
            "p2": self.p2,
            "k3": self.k3,
            "width": self.width,
            "height": self.height,
        }

    parameters.__doc__ = CameraModel.parameters.__doc__

    def with_parameters(self, **changes: Any) -> CameraModel:
        p = self._changed_parameters(changes)
        k = np.array([[p["fx"], 0.0, p["cx"]], [0.0, p["fy"], p["cy"]], [0.0, 0.0, 1.0]])
        return PinholeCamera(k, [p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]], p["width"], p["height"])

    with_parameters.__doc__ = CameraModel.with_parameters.__doc__

    def __repr__(self) -> str:
        return (
            f"PinholeCamera(K={self.K.tolist()!r}, dist={self.dist.tolist()!r}, width={self.width}, "
            f"height={self.height})"
        )

    def _normalised(self, pts):
        x = pts[:, 0]
        y = pts[:, 1]
        z = pts[:, 2]
        zok = z > 0.0
        if zok.all():
            zok = None
        else:
            z = np.where(zok, z, 1.0)
        iz = 1.0 / z
        return x * iz, y * iz, iz, zok

    def _field(self, xn, yn, det=None):
        okm = None
        if math.isfinite(self._fold_n):
            okm = xn * xn + yn * yn < self._fold_n * self._fold_n
        if det is not None:
            okm = det > 0.0 if okm is None else okm & (det > 0.0)
        if okm is None or okm.all():
            return None
        return okm

    def _project(self, points_cam, check: bool, jac: bool):
        pts = _as_array(points_cam, "points_cam", 3)
        xn, yn, iz, zok = self._normalised(pts)
        if check and zok is not None:
            _raise_invalid("points_cam", ~zok, "points are behind the camera (z <= 0)")
        n = pts.shape[0]
        pix = np.empty((n, 2))
        fx, fy = self.fx, self.fy
        if self._zero:
            pix[:, 0] = fx * xn + self.cx
            pix[:, 1] = fy * yn + self.cy
            if not jac:
                return pix, None
            J = np.empty((n, 2, 3))
            fz = fx * iz
            gz = fy * iz
            J[:, 0, 0] = fz
            J[:, 0, 1] = 0.0
            J[:, 0, 2] = -fz * xn
            J[:, 1, 0] = 0.0
            J[:, 1, 1] = gz
            J[:, 1, 2] = -gz * yn
            return pix, J
        xd, yd, j11, j12, j22 = brown(xn, yn, *self._coeffs)
        if check:
            ok = self._field(xn, yn, j11 * j22 - j12 * j12)
            if ok is not None:
                _raise_invalid("points_cam", ~ok, "points lie outside the distortion's valid field (beyond its fold)")
        pix[:, 0] = fx * xd + self.cx
        pix[:, 1] = fy * yd + self.cy
        if not jac:
            return pix, None
        J = np.empty((n, 2, 3))
        A = fx * j11 * iz
        B = fx * j12 * iz
        C = fy * j12 * iz
        D = fy * j22 * iz
        J[:, 0, 0] = A
        J[:, 0, 1] = B
        J[:, 0, 2] = -(A * xn + B * yn)
        J[:, 1, 0] = C
        J[:, 1, 1] = D
        J[:, 1, 2] = -(C * xn + D * yn)
        return pix, J

    def project(self, points_cam: Any, *, check: bool = True) -> np.ndarray:
        return self._project(points_cam, check, False)[0]

    project.__doc__ = CameraModel.project.__doc__

    @property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient (k1, k2, p1, p2, k3) is non-zero."""
        return not self._zero

    def project_with_jacobian(self, points_cam: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        return self._project(points_cam, check, True)

    project_with_jacobian.__doc__ = CameraModel.project_with_jacobian.__doc__

    def parameter_jacobian_planes(self, x, y, z, names) -> np.ndarray | None:
        _check_planes(x, y, z)
        if type(self) is not PinholeCamera:
            return None  # a subclass may project otherwise: its caller takes differences of its own projection
        return pinhole_parameter_jacobian(self, x, y, z, tuple(names))

    parameter_jacobian_planes.__doc__ = CameraModel.parameter_jacobian_planes.__doc__

    def project_planes(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, jacobian: bool = False):
        # The solver's inner loop: the arithmetic of _project and valid_mask (bit for bit), on the planes as they
        # come, the normalised coordinates computed once and the Jacobian laid out (6, K) directly.
        if type(self) is not PinholeCamera:  # a subclass may project otherwise: the generic path calls its own
            return super().project_planes(x, y, z, jacobian)
        _check_planes(x, y, z)
        zok = z > 0.0
        if np.logical_and.reduce(zok):  # (zok.all()'s reduction without the method's wrapper)
            zok = None
        else:
            z = np.where(zok, z, 1.0)
        iz = 1.0 / z
        xn, yn = x * iz, y * iz
        fx, fy = self.fx, self.fy
        pix = np.empty((2, xn.size))
        jac = np.empty((6, xn.size)) if jacobian else None
        valid = zok
        if self._zero:
            np.multiply(fx, xn, out=pix[0])
            pix[0] += self.cx
            np.multiply(fy, yn, out=pix[1])
            pix[1] += self.cy
            if jac is not None:  # (each row written in place: -(f z x) is (-f z) x, negation being exact)
                np.multiply(fx, iz, out=jac[0])
                jac[1] = jac[3] = 0.0
                np.multiply(jac[0], xn, out=jac[2])
                np.negative(jac[2], out=jac[2])
                np.multiply(fy, iz, out=jac[4])
                np.multiply(jac[4], yn, out=jac[5])
                np.negative(jac[5], out=jac[5])
        else:
            xd, yd, j11, j12, j22 = brown(xn, yn, *self._coeffs)
            np.multiply(fx, xd, out=pix[0])
            pix[0] += self.cx
            np.multiply(fy, yd, out=pix[1])
            pix[1] += self.cy
            if jac is not None:  # (each row written in place, the same products and sums)
                a, b, c, d = jac[0], jac[1], jac[3], jac[4]
                np.multiply(fx * j11, iz, out=a)
                np.multiply(fx * j12, iz, out=b)
                np.multiply(fy * j12, iz, out=c)
                np.multiply(fy * j22, iz, out=d)
                for row, p, q in ((2, a, b), (5, c, d)):
                    np.multiply(p, xn, out=jac[row])
                    jac[row] += q * yn
                    np.negative(jac[row], out=jac[row])
            field = self._field(xn, yn, j11 * j22 - j12 * j12)
            if field is not None:
                valid = field if valid is None else field & valid
        return pix, jac, valid

    project_planes.__doc__ = CameraModel.project_planes.__doc__

    def valid_mask(self, points_cam: Any) -> np.ndarray:
        pts = _as_array(points_cam, "points_cam", 3)
        xn, yn, _, zok = self._normalised(pts)
        ok = np.ones(pts.shape[0], dtype=bool)
        if not self._zero:
            _, _, j11, j12, j22 = brown(xn, yn, *self._coeffs)
            field = self._field(xn, yn, j11 * j22 - j12 * j12)
            if field is not None:
                ok &= field
        if zok is not None:
            ok &= zok
        return ok

    valid_mask.__doc__ = CameraModel.valid_mask.__doc__

    def _back_project(self, pixels, check: bool):
        pix = _as_array(pixels, "pixels", 2)
        xd = (pix[:, 0] - self.cx) / self.fx
        yd = (pix[:, 1] - self.cy) / self.fy
        if self._zero:
            return xd, yd
        tol = NEWTON_TOLERANCE * self._plane_radius
        xn, yn, j11, j12, j22, conv = brown_inverse(xd, yd, self._coeffs, tol, self._fold_n)
        okm = conv & (j11 * j22 - j12 * j12 > 0.0)
        if math.isfinite(self._fold_n):
            okm &= xn * xn + yn * yn < self._fold_n * self._fold_n
        if not okm.all():
            if check:
                _raise_invalid("pixels", ~okm, "pixels lie outside the distortion's valid field")
            xn = np.where(okm, xn, 0.0)
            yn = np.where(okm, yn, 0.0)
        return xn, yn

    def line_of_sight(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        xn, yn = self._back_project(pixels, check)
        n = xn.size
        inorm = 1.0 / np.sqrt(xn * xn + yn * yn + 1.0)
        directions = np.empty((n, 3))
        directions[:, 0] = xn * inorm
        directions[:, 1] = yn * inorm
        directions[:, 2] = inorm
        return np.zeros((n, 3)), directions

    line_of_sight.__doc__ = CameraModel.line_of_sight.__doc__

    def line_of_sight_points(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Two points on each line of sight: the projection centre and the point on the plane z = 1.

        Parameters
        ----------
        pixels : (N, 2) array_like of float
            ``(x, y) = (column, row)``.
        check : bool
            As in :meth:`line_of_sight`.

        Returns
        -------
        p, q : (N, 3) ndarray of float
        """
        xn, yn = self._back_project(pixels, check)
        q = np.ones((xn.size, 3))
        q[:, 0] = xn
        q[:, 1] = yn
        return np.zeros((xn.size, 3)), q

    def to_halcon(self, form: str = "legacy") -> list:
        """HALCON tuple of a distortion-free PinholeCamera (exact, with Sx = DEFAULT_PIXEL_SIZE).

        Parameters
        ----------
        form : {'legacy', 'named'}
            As :meth:`CameraModel.to_halcon`.

        Returns
        -------
        list

        Raises
        ------
        UnsupportedModelError
            If the camera has distortion: HALCON has no model for OpenCV's; use :func:`camera_from_opencv`,
            which fits one and reports the residual.
        """
        self._check_form(form)
        if not self._zero:
            raise UnsupportedModelError(
                "camera",
                "a PinholeCamera with OpenCV distortion has no exact HALCON tuple; convert it with "
                "camera_from_opencv(K, dist, width, height, model=..., pixel_size=...), which reports the fit residual",
            )
        return self._distortion_free_halcon("division", DEFAULT_PIXEL_SIZE).to_halcon(form)

    def _distortion_free_halcon(self, model: str, pixel_size: float) -> CameraModel:
        """The exactly equivalent HALCON camera of a camera without distortion (Sx = pixel_size [m])."""
        sx = _positive("pixel_size", pixel_size)
        focus = self.fx * sx
        common = dict(
            focus=focus, sx=sx, sy=focus / self.fy, cx=self.cx, cy=self.cy, width=self.width, height=self.height
        )
        if model == "division":
            return DivisionCamera(kappa=0.0, **common)
        return PolynomialCamera(k1=0.0, k2=0.0, k3=0.0, p1=0.0, p2=0.0, **common)
