"""Camera models: HALCON's area-scan division and polynomial models (perspective and telecentric) and OpenCV's
pinhole model, with projection, analytic projection Jacobians, validity masks and lines of sight.

Frames and units
----------------
Points are given in the camera frame: x right, y down, z along the optical axis, in the camera's length unit
(metres for a HALCON camera whose Focus, Sx and Sy are in metres). Pixels are ``(x, y) = (column, row)``
with ``(0, 0)`` the centre of the top-left pixel. (The HALCON facade, :mod:`graphcal.halcon.cameras`, speaks
``(row, column)``.) The formulas, the tuple layouts and every inferred convention are in docs/camera-models.md.

Projection chain of a HALCON camera
-----------------------------------
1. camera point -> undistorted image plane [length unit]: ``u = focus * x / z`` (perspective) or
   ``u = magnification * x`` (telecentric); ``v`` likewise;
2. undistorted -> distorted image plane: division model in closed form, polynomial model (defined distorted ->
   undistorted) by Newton iteration;
3. distorted image plane -> pixel: ``col = u_d / sx + cx``, ``row = v_d / sy + cy``.

Speed matters: ``project_with_jacobian`` is the solver's inner loop, so the numerics below work on whole
columns with hand-written arithmetic (no per-point Python, no einsum).
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from graphcal.errors import InputError, ProjectionError, UnsupportedModelError

__all__ = [
    "CameraModel",
    "DivisionCamera",
    "PolynomialCamera",
    "TelecentricDivisionCamera",
    "TelecentricPolynomialCamera",
    "PinholeCamera",
    "camera_from_halcon",
    "camera_to_opencv",
    "camera_from_opencv",
    "NEWTON_TOLERANCE",
    "NEWTON_MAX_ITERATIONS",
    "DEFAULT_PIXEL_SIZE",
]

#: Newton iterations (polynomial projection, OpenCV back-projection) stop when the last step is at most this
#: fraction of the image-plane half-diagonal (the distance of the farthest image corner from the principal
#: point, in image-plane units). For a 1000-pixel image that is about 1e-9 pixel.
NEWTON_TOLERANCE = 1e-12
#: Points whose Newton iteration has not met the tolerance after this many steps are outside the valid field.
NEWTON_MAX_ITERATIONS = 30
#: Pixel pitch [m] that camera_from_opencv gives a HALCON camera when the caller does not say (OpenCV's K has no
#: pixel size; the choice scales Focus, Sx, Sy and the distortion coefficients together, not the projection).
DEFAULT_PIXEL_SIZE = 5e-6
# Fraction of the fold radius up to which the polynomial models count as valid: at the fold the Jacobian is
# singular and beyond it the mapping is no longer one-to-one.
_FOLD_MARGIN = 0.999

_HALCON_NAMES = (
    "area_scan_division",
    "area_scan_polynomial",
    "area_scan_telecentric_division",
    "area_scan_telecentric_polynomial",
)


# =============================================================================================== validation
def _number(parameter: str, value: Any) -> float:
    """A finite float, or InputError naming the parameter."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputError(parameter, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(parameter, f"must be finite, got {v}")
    return v


def _positive(parameter: str, value: Any) -> float:
    v = _number(parameter, value)
    if v <= 0.0:
        raise InputError(parameter, f"must be > 0, got {v}")
    return v


def _size(parameter: str, value: Any) -> int:
    """A positive integer pixel count (an integral float such as 652.0 is accepted)."""
    v = _number(parameter, value)
    if v != int(v) or v <= 0:
        raise InputError(parameter, f"must be a positive integer, got {value!r}")
    return int(v)


def _as_array(values: Any, parameter: str, columns: int) -> np.ndarray:
    """An (N, columns) float64 array of finite values, or InputError."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(parameter, f"must be an (N, {columns}) array of numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise InputError(parameter, f"must have shape (N, {columns}), got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        row = int(np.argmin(finite.all(axis=1)))
        raise InputError(parameter, f"contains a non-finite value (first in row {row}: {arr[row].tolist()})")
    return arr


def _check_planes(x, y, z) -> None:
    """project_planes' input: three 1-D float arrays of one length, or InputError (values are not checked: hot path)."""
    arrays = (x, y, z)
    if not all(isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == np.float64 for a in arrays):
        got = [getattr(a, "shape", type(a).__name__) for a in arrays]
        raise InputError("x, y, z", f"must be three 1-D float64 arrays (one coordinate each), got {got}")
    if not x.shape == y.shape == z.shape:
        raise InputError("x, y, z", f"must have one length, got {x.size}, {y.size}, {z.size}")


def _raise_invalid(parameter: str, bad: np.ndarray, what: str) -> None:
    n_bad = int(bad.sum())
    first = int(np.argmax(bad))
    raise ProjectionError(parameter, f"{n_bad} of {bad.size} {what}; the first at index {first}")


# =============================================================================================== numerics
def _brown_into(x, y, k1, k2, k3, a, b, buf):
    """The Brown-Conrady map ``F(x, y)`` and its symmetric Jacobian ``[[j11, j12], [j12, j22]]``, into buffers.

    ``F_x = x R + a (r^2 + 2 x^2) + 2 b x y`` and ``F_y = y R + 2 a x y + b (r^2 + 2 y^2)`` with
    ``R = 1 + k1 r^2 + k2 r^4 + k3 r^6``. HALCON's polynomial model (distorted -> undistorted) is ``F`` with
    ``(a, b) = (P1, P2)``; OpenCV's distortion (undistorted -> distorted) is ``F`` with ``(a, b) = (p2, p1)``.
    ``buf`` is a (9, N) scratch block; rows 0..4 receive fx, fy, j11, j12, j22. All arithmetic writes into it:
    this is the inner loop of the polynomial projection, and fresh temporaries cost more than the arithmetic.
    """
    fx, fy, j11, j12, j22, r2, rad, d2, t = buf
    np.multiply(x, x, out=j11)  # x^2, until j11 is formed
    np.multiply(y, y, out=j22)  # y^2
    np.multiply(x, y, out=j12)  # x y
    np.add(j11, j22, out=r2)
    # R = 1 + r2 (k1 + r2 (k2 + r2 k3)),  2 dR/d(r^2) = 2 k1 + r2 (4 k2 + 6 k3 r2)
    np.multiply(r2, k3, out=rad)
    rad += k2
    rad *= r2
    rad += k1
    rad *= r2
    rad += 1.0
    np.multiply(r2, 6.0 * k3, out=d2)
    d2 += 4.0 * k2
    d2 *= r2
    d2 += 2.0 * k1
    np.multiply(x, rad, out=fx)
    np.multiply(y, rad, out=fy)
    if a or b:
        np.multiply(j11, 2.0, out=t)
        t += r2
        t *= a
        fx += t  # a (r^2 + 2 x^2)
        np.multiply(j12, 2.0 * b, out=t)
        fx += t  # 2 b x y
        np.multiply(j22, 2.0, out=t)
        t += r2
        t *= b
        fy += t  # b (r^2 + 2 y^2)
        np.multiply(j12, 2.0 * a, out=t)
        fy += t  # 2 a x y
    # j11 = R + 2 R' x^2 + 6 a x + 2 b y,  j22 = R + 2 R' y^2 + 2 a x + 6 b y,  j12 = 2 R' x y + 2 (a y + b x)
    j11 *= d2
    j11 += rad
    j22 *= d2
    j22 += rad
    j12 *= d2
    if a or b:
        np.multiply(x, 6.0 * a, out=t)
        j11 += t
        np.multiply(y, 2.0 * b, out=t)
        j11 += t
        np.multiply(x, 2.0 * a, out=t)
        j22 += t
        np.multiply(y, 6.0 * b, out=t)
        j22 += t
        np.multiply(y, 2.0 * a, out=t)
        j12 += t
        np.multiply(x, 2.0 * b, out=t)
        j12 += t
    return fx, fy, j11, j12, j22


def _brown(x, y, k1, k2, k3, a, b):
    """:func:`_brown_into` with a fresh buffer: ``(fx, fy, j11, j12, j22)``."""
    return _brown_into(x, y, k1, k2, k3, a, b, np.empty((9, x.size)))


def _fold_radius(k1: float, k2: float, k3: float) -> float:
    """Smallest radius ``r > 0`` where the radial map ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` stops increasing.

    That is the smallest positive root ``rho = r^2`` of ``1 + 3 k1 rho + 5 k2 rho^2 + 7 k3 rho^3``; ``inf`` if
    the map increases for ever.
    """
    roots = np.roots([7.0 * k3, 5.0 * k2, 3.0 * k1, 1.0]) if (k1 or k2 or k3) else np.array([])
    rho = [r.real for r in np.atleast_1d(roots) if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)) and r.real > 0]
    return math.sqrt(min(rho)) if rho else math.inf


def _brown_inverse(tx, ty, coeffs, tol: float, start_limit: float):
    """Solve ``F(x, y) = (tx, ty)`` for (x, y) by Newton's method, vectorised over all points.

    Parameters
    ----------
    tx, ty : (N,) float
        Targets.
    coeffs : tuple
        ``(k1, k2, k3, a, b)`` of :func:`_brown`.
    tol : float
        A point has converged when its last Newton step is at most ``tol`` in both coordinates (absolute,
        same unit as tx); at most NEWTON_MAX_ITERATIONS steps.
    start_limit : float
        The start value (see the code), pulled in to at most this radius (inside the fold) so that the
        iteration starts on the invertible side of the map.

    Returns
    -------
    x, y, j11, j12, j22, converged
        The solution, the Jacobian of F at it and whether each point met the tolerance. The Jacobian is the one
        of the last Newton evaluation, at most ``tol`` away from the solution (a relative error of about
        NEWTON_TOLERANCE). Points that did not converge get finite placeholders (the target, identity Jacobian).
    """
    k1, k2, k3, a, b = coeffs
    n = tx.size
    # Start at the radial-only fixed-point step t / R(|t|^2) (saves about one Newton step), or at t itself
    # where R is small or negative (strong distortion).
    r2 = tx * tx
    r2 += ty * ty
    rad = r2 * k3
    rad += k2
    rad *= r2
    rad += k1
    rad *= r2
    rad += 1.0
    rad[rad < 0.5] = 1.0
    x = tx / rad
    y = ty / rad
    if math.isfinite(start_limit):
        r2 = x * x + y * y
        lim2 = start_limit * start_limit
        far = r2 > lim2
        if far.any():
            scale = np.sqrt(lim2 / r2[far])
            x[far] *= scale
            y[far] *= scale
    buf = np.empty((9, n))
    j11, j12, j22 = buf[2], buf[3], buf[4]  # the Jacobian of the last evaluation of every point
    converged = np.zeros(n, dtype=bool)
    active = None  # None: all points; else the indices still iterating
    xa, ya, txa, tya = x, y, tx, ty
    with np.errstate(all="ignore"):
        for it in range(NEWTON_MAX_ITERATIONS):
            fx, fy, b11, b12, b22 = _brown_into(xa, ya, k1, k2, k3, a, b, buf)
            if active is not None:
                j11[active] = b11
                j12[active] = b12
                j22[active] = b22
            _, _, _, _, _, det, dx, dy, tmp = buf
            ex = np.subtract(txa, fx, out=fx)
            ey = np.subtract(tya, fy, out=fy)
            np.multiply(b11, b22, out=det)
            np.multiply(b12, b12, out=tmp)
            det -= tmp
            np.multiply(b22, ex, out=dx)
            np.multiply(b12, ey, out=tmp)
            dx -= tmp
            dx /= det
            np.multiply(b11, ey, out=dy)
            np.multiply(b12, ex, out=tmp)
            dy -= tmp
            dy /= det
            xa += dx
            ya += dy
            np.abs(dx, out=dx)
            np.abs(dy, out=dy)
            np.maximum(dx, dy, out=dx)
            ok = dx <= tol  # False for NaN
            if active is None:
                converged = ok
                if ok.all():
                    break
                if it >= 2 and (ok.mean() > 0.5 or it >= 5):
                    # Most points are done: iterate on the stragglers only (x, y already hold every point).
                    active = np.flatnonzero(~ok)
                    xa, ya, txa, tya = x[active], y[active], tx[active], ty[active]
                    j11, j12, j22 = j11.copy(), j12.copy(), j22.copy()
                    buf = np.empty((9, active.size))
            else:
                x[active] = xa
                y[active] = ya
                if ok.all():
                    converged[active] = True
                    break
                converged[active[ok]] = True
                keep = ~ok
                active = active[keep]
                xa, ya, txa, tya = xa[keep], ya[keep], txa[keep], tya[keep]
                buf = np.empty((9, active.size))
        if not converged.all():
            converged &= np.isfinite(x) & np.isfinite(y)
            bad = ~converged
            x[bad] = tx[bad]
            y[bad] = ty[bad]
            j11[bad] = 1.0
            j12[bad] = 0.0
            j22[bad] = 1.0
    return x, y, j11, j12, j22, converged


def _combine_masks(a, b):
    """Logical and of two validity masks where None means all valid."""
    if a is None:
        return b
    return a if b is None else a & b


# =============================================================================================== base class
class CameraModel(ABC):
    """A camera: projects camera-frame points to pixels and back-projects pixels to lines of sight.

    Attributes
    ----------
    width, height : int
        Image size in pixels.

    Notes
    -----
    Pixels are ``(x, y) = (column, row)``, ``(0, 0)`` the centre of the top-left pixel. Points are in the camera
    frame (x right, y down, z along the optical axis), in the camera's length unit.
    """

    width: int
    height: int

    @property
    @abstractmethod
    def is_telecentric(self) -> bool:
        """True for telecentric (parallel-projection) lenses."""

    @abstractmethod
    def project(self, points_cam: Any, *, check: bool = True) -> np.ndarray:
        """Project camera-frame points to pixels.

        Parameters
        ----------
        points_cam : (N, 3) array_like of float
            Points in the camera frame, in the camera's length unit.
        check : bool
            True: points that cannot be projected (z <= 0 for perspective cameras, outside the distortion
            model's valid field) raise :class:`~graphcal.errors.ProjectionError` naming how many and the first
            index. False: no exception and no NaN; such points get finite meaningless values (mask them with
            :meth:`valid_mask`).

        Returns
        -------
        (N, 2) ndarray of float
            Pixels ``(x, y) = (column, row)``.
        """

    @abstractmethod
    def project_with_jacobian(self, points_cam: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Project camera-frame points and return the analytic Jacobian d pixel / d point.

        Parameters
        ----------
        points_cam : (N, 3) array_like of float
            Points in the camera frame, in the camera's length unit.
        check : bool
            As in :meth:`project`; with False, invalid points get finite values and finite Jacobians.

        Returns
        -------
        pixels : (N, 2) ndarray of float
            ``(x, y) = (column, row)``.
        jacobian : (N, 2, 3) ndarray of float
            ``jacobian[i, j, k] = d pixels[i, j] / d points_cam[i, k]``, in pixels per length unit.
        """

    def project_planes(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, jacobian: bool = False):
        """Project points given as coordinate arrays (the layout of the solver's batch), without projection checks.

        Parameters
        ----------
        x, y, z : (K,) ndarray of float
            Camera-frame coordinates of K points (may be strided views), in the camera's length unit.
        jacobian : bool
            Also return d pixel / d point.

        Returns
        -------
        pixels : (2, K) ndarray of float
            Rows x (column) and y (row).
        jacobian : (6, K) ndarray of float or None
            Rows d px/dx, d px/dy, d px/dz, d py/dx, d py/dy, d py/dz (pixels per length unit).
        valid : (K,) ndarray of bool or None
            As :meth:`valid_mask`; None when every point is valid. Invalid points get finite meaningless values.
        """
        _check_planes(x, y, z)
        pts = np.stack((x, y, z), axis=1)
        if jacobian:
            pix, jac = self.project_with_jacobian(pts, check=False)
            jac = jac.reshape(-1, 6).T
        else:
            pix, jac = self.project(pts, check=False), None
        valid = self.valid_mask(pts)
        return pix.T, jac, (None if valid.all() else valid)

    @abstractmethod
    def valid_mask(self, points_cam: Any) -> np.ndarray:
        """Which points can be projected.

        Parameters
        ----------
        points_cam : (N, 3) array_like of float
            Points in the camera frame.

        Returns
        -------
        (N,) ndarray of bool
            False for points behind the camera (perspective: z <= 0) or outside the valid field.
        """

    @abstractmethod
    def line_of_sight(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Back-project pixels to lines of sight in the camera frame.

        Parameters
        ----------
        pixels : (N, 2) array_like of float
            ``(x, y) = (column, row)``.
        check : bool
            True: pixels without a line of sight (outside the distortion model's valid field) raise
            ProjectionError. False: they get the optical axis's line.

        Returns
        -------
        origins : (N, 3) ndarray of float
            A point on each line: the projection centre (0, 0, 0) for perspective cameras, the point in the
            plane z = 0 for telecentric ones.
        directions : (N, 3) ndarray of float
            Unit directions, pointing into the scene (z > 0); (0, 0, 1) for telecentric cameras.
        """

    @abstractmethod
    def line_of_sight_points(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Two points on each line of sight, as HALCON's ``get_line_of_sight`` returns them.

        Parameters
        ----------
        pixels : (N, 2) array_like of float
            ``(x, y) = (column, row)``.
        check : bool
            As in :meth:`line_of_sight`.

        Returns
        -------
        p, q : (N, 3) ndarray of float
            Perspective: ``p`` the projection centre (0, 0, 0) and ``q`` the point on the undistorted image
            plane ``z = focus``. Telecentric: ``p`` in the plane z = 0 and ``q`` one length unit further
            (z = 1).
        """

    @abstractmethod
    def to_halcon(self, form: str = "legacy") -> list:
        """The camera as a HALCON camera-parameter tuple.

        Parameters
        ----------
        form : {'legacy', 'named'}
            'legacy': HALCON <= 12's 8 (division) or 12 (polynomial) values, telecentric with Focus = 0.
            'named': HALCON >= 13's form, the model name first (e.g. ``['area_scan_division', focus, kappa,
            sx, sy, cx, cy, width, height]``).

        Returns
        -------
        list
            Floats, with integer image width and height.
        """

    @staticmethod
    def _check_form(form: Any) -> str:
        if form not in ("legacy", "named"):
            raise InputError("form", f"must be 'legacy' or 'named', got {form!r}")
        return form

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        names = self._fields()  # type: ignore[attr-defined]
        args = ", ".join(f"{n}={getattr(self, n)!r}" for n in names)
        return f"{type(self).__name__}({args})"


# =============================================================================================== HALCON models
class _HalconCamera(CameraModel):
    """Shared pipeline of HALCON's area-scan models: image-plane mapping, distortion, pixel grid."""

    _telecentric = False
    _scale_name = "focus"  # 'focus' or 'magnification'

    def _init_common(self, scale, sx, sy, cx, cy, width, height) -> None:
        self._scale = _positive(self._scale_name, scale)
        self.sx = _positive("sx", sx)
        self.sy = _positive("sy", sy)
        self.cx = _number("cx", cx)
        self.cy = _number("cy", cy)
        self.width = _size("width", width)
        self.height = _size("height", height)
        self._isx = 1.0 / self.sx
        self._isy = 1.0 / self.sy
        # Image-plane half-diagonal: the scale of the Newton tolerance.
        du = max(abs(self.cx + 0.5), abs(self.width - 0.5 - self.cx)) * self.sx
        dv = max(abs(self.cy + 0.5), abs(self.height - 0.5 - self.cy)) * self.sy
        self._plane_radius = math.hypot(du, dv)

    @property
    def is_telecentric(self) -> bool:
        return self._telecentric

    # distortion hooks (implemented by the division / polynomial mixins)
    def _distort(self, u, v, jac: bool):  # -> ud, vd, (a, b, c, d) or None, valid or None
        raise NotImplementedError

    def _undistort(self, ud, vd):  # -> u, v, valid or None
        raise NotImplementedError

    def _distortion_valid(self, u, v):  # -> (N,) bool or None (None: all valid)
        raise NotImplementedError

    _field_text = "points lie outside the distortion model's valid field"

    # ------------------------------------------------------------------------------------------ projection
    def _plane(self, x, y, z):
        """Undistorted image-plane coordinates (u, v), 1/z (None if telecentric) and the z mask (None: all ok)."""
        if self._telecentric:
            m = self._scale
            return m * x, m * y, None, None
        zok = z > 0.0
        if zok.all():
            zok = None
        else:
            z = np.where(zok, z, 1.0)  # finite placeholder for points behind the camera
        iz = 1.0 / z
        fz = self._scale * iz
        return x * fz, y * fz, iz, zok

    def _project_into(self, x, y, z, check: bool, pix_x, pix_y, jac_rows):
        """The projection of points given by their coordinate arrays, written into the given output arrays.

        ``x, y, z`` (K,) and the outputs ``pix_x, pix_y`` (K,) may be strided views; ``jac_rows`` is None or the six
        (K,) outputs d(px, py)/d(x, y, z) in row-major order. Both layouts ((N, 3) points, coordinate planes) share
        this code. Returns the undistorted image-plane coordinates u, v and the z mask, as ``_plane`` gives them.
        """
        u, v, iz, zok = self._plane(x, y, z)
        if check and zok is not None:
            _raise_invalid("points_cam", ~zok, "points are behind the camera (z <= 0)")
        jac = jac_rows is not None
        ud, vd, d, dok = self._distort(u, v, jac)
        if check and dok is not None:
            _raise_invalid("points_cam", ~dok, self._field_text)
        isx, isy = self._isx, self._isy
        np.multiply(ud, isx, out=pix_x)
        pix_x += self.cx
        np.multiply(vd, isy, out=pix_y)
        pix_y += self.cy
        if not jac:
            return u, v, zok
        # d(distorted)/d(undistorted) = [[a, b], [c, e]]; the mixins hand over arrays we may overwrite
        # (a and e distinct; b may be c).
        a, b, c, e = d
        j00, j01, j02, j10, j11, j12 = jac_rows
        if self._telecentric:
            m = self._scale
            np.multiply(a, m * isx, out=j00)
            np.multiply(b, m * isx, out=j01)
            j02[...] = 0.0
            np.multiply(c, m * isy, out=j10)
            np.multiply(e, m * isy, out=j11)
            j12[...] = 0.0
            return u, v, zok
        # pixel = diag(1/sx, 1/sy) D (u, v) and d(u, v)/d(x, y, z) = [[f/z, 0, -u/z], [0, f/z, -v/z]]
        fz = self._scale * iz
        A = np.multiply(a, isx, out=a)
        B = b * isx
        C = np.multiply(c, isy, out=c)
        D = np.multiply(e, isy, out=e)
        np.multiply(A, fz, out=j00)
        np.multiply(B, fz, out=j01)
        np.multiply(C, fz, out=j10)
        np.multiply(D, fz, out=j11)
        A *= u
        B *= v
        A += B
        A *= iz
        np.negative(A, out=j02)
        C *= u
        D *= v
        C += D
        C *= iz
        np.negative(C, out=j12)
        return u, v, zok

    def _project(self, points_cam, check: bool, jac: bool):
        pts = _as_array(points_cam, "points_cam", 3)
        n = pts.shape[0]
        pix = np.empty((n, 2))
        J = np.empty((n, 2, 3)) if jac else None
        rows = (J[:, 0, 0], J[:, 0, 1], J[:, 0, 2], J[:, 1, 0], J[:, 1, 1], J[:, 1, 2]) if jac else None
        self._project_into(pts[:, 0], pts[:, 1], pts[:, 2], check, pix[:, 0], pix[:, 1], rows)
        return pix, J

    def project_planes(self, x, y, z, jacobian: bool = False):
        _check_planes(x, y, z)
        pix = np.empty((2, x.size))
        jac = np.empty((6, x.size)) if jacobian else None
        u, v, zok = self._project_into(x, y, z, False, pix[0], pix[1], None if jac is None else tuple(jac))
        valid = _combine_masks(self._distortion_valid(u, v), zok)
        return pix, jac, valid

    project_planes.__doc__ = CameraModel.project_planes.__doc__

    def project(self, points_cam: Any, *, check: bool = True) -> np.ndarray:
        return self._project(points_cam, check, False)[0]

    project.__doc__ = CameraModel.project.__doc__

    def project_with_jacobian(self, points_cam: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        return self._project(points_cam, check, True)

    project_with_jacobian.__doc__ = CameraModel.project_with_jacobian.__doc__

    def valid_mask(self, points_cam: Any) -> np.ndarray:
        pts = _as_array(points_cam, "points_cam", 3)
        u, v, _, zok = self._plane(pts[:, 0], pts[:, 1], pts[:, 2])
        ok = self._distortion_valid(u, v)
        if ok is None:
            ok = np.ones(pts.shape[0], dtype=bool)
        if zok is not None:
            ok &= zok
        return ok

    valid_mask.__doc__ = CameraModel.valid_mask.__doc__

    # ------------------------------------------------------------------------------------------ back-projection
    def _back_project(self, pixels, check: bool):
        pix = _as_array(pixels, "pixels", 2)
        ud = (pix[:, 0] - self.cx) * self.sx
        vd = (pix[:, 1] - self.cy) * self.sy
        u, v, ok = self._undistort(ud, vd)
        if ok is not None:
            if check:
                _raise_invalid("pixels", ~ok, "pixels lie outside the distortion model's valid field")
            u = np.where(ok, u, 0.0)
            v = np.where(ok, v, 0.0)
        return u, v

    def line_of_sight(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        u, v = self._back_project(pixels, check)
        n = u.size
        origins = np.zeros((n, 3))
        directions = np.zeros((n, 3))
        if self._telecentric:
            origins[:, 0] = u / self._scale
            origins[:, 1] = v / self._scale
            directions[:, 2] = 1.0
        else:
            f = self._scale
            inorm = 1.0 / np.sqrt(u * u + v * v + f * f)
            directions[:, 0] = u * inorm
            directions[:, 1] = v * inorm
            directions[:, 2] = f * inorm
        return origins, directions

    line_of_sight.__doc__ = CameraModel.line_of_sight.__doc__

    def line_of_sight_points(self, pixels: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        u, v = self._back_project(pixels, check)
        n = u.size
        p = np.zeros((n, 3))
        q = np.empty((n, 3))
        if self._telecentric:
            p[:, 0] = q[:, 0] = u / self._scale
            p[:, 1] = q[:, 1] = v / self._scale
            q[:, 2] = 1.0
        else:
            q[:, 0] = u
            q[:, 1] = v
            q[:, 2] = self._scale
        return p, q

    line_of_sight_points.__doc__ = CameraModel.line_of_sight_points.__doc__


class _DivisionMixin:
    """HALCON's division model: undistorted = distorted / (1 + kappa r_d^2); its inverse in closed form."""

    _field_text = "points lie outside the division model's valid field (1 - 4 kappa r^2 <= 0)"

    def _init_kappa(self, kappa) -> None:
        self.kappa = _number("kappa", kappa)

    def _distortion_valid(self, u, v):
        k = self.kappa
        if k <= 0.0:
            return None
        ok = 1.0 - 4.0 * k * (u * u + v * v) > 0.0
        return None if ok.all() else ok

    def _distort(self, u, v, jac: bool):
        k = self.kappa
        if k == 0.0:
            if not jac:
                return u, v, None, None
            zero = np.zeros_like(u)
            return u, v, (np.ones_like(u), zero, zero, np.ones_like(u)), None
        r2 = u * u
        t = v * v
        r2 += t
        disc = np.multiply(r2, -4.0 * k, out=r2)
        disc += 1.0
        ok = None
        if k > 0.0:
            okm = disc > 0.0
            if not okm.all():
                ok = okm
                disc[~okm] = 1.0  # finite placeholder outside the valid field
        s = np.sqrt(disc, out=disc)
        g = s + 1.0
        np.divide(2.0, g, out=g)  # g(r^2) = 2 / (1 + sqrt(1 - 4 k r^2))
        ud = g * u
        vd = g * v
        if not jac:
            return ud, vd, None, ok
        # 2 dg/d(r^2) = 2 k g^2 / s
        gp2 = np.multiply(g, g, out=t)
        gp2 *= 2.0 * k
        gp2 /= s
        uv = u * v
        uv *= gp2
        a = np.multiply(u, u, out=s)
        a *= gp2
        a += g
        e = v * v
        e *= gp2
        e += g
        return ud, vd, (a, uv, uv, e), ok

    def _undistort(self, ud, vd):
        k = self.kappa
        if k == 0.0:
            return ud, vd, None
        kr2 = k * (ud * ud + vd * vd)
        # |kappa| r_d^2 < 1: for kappa < 0, 1 + kappa r^2 > 0; for kappa > 0, the distorted point lies on the
        # branch that the closed-form projection returns (beyond it, projecting back gives another pixel).
        okm = np.abs(kr2) < 1.0
        ok = None if okm.all() else okm
        if ok is not None:
            kr2 = np.where(okm, kr2, 0.0)
        w = 1.0 / (1.0 + kr2)
        return ud * w, vd * w, ok


class _PolynomialMixin:
    """HALCON's polynomial model, defined distorted -> undistorted (Brown-Conrady form, P1 with r^2 + 2u^2)."""

    _field_text = "points lie outside the polynomial model's valid field (beyond the fold of the radial map)"

    def _init_poly(self, k1, k2, k3, p1, p2) -> None:
        self.k1 = _number("k1", k1)
        self.k2 = _number("k2", k2)
        self.k3 = _number("k3", k3)
        self.p1 = _number("p1", p1)
        self.p2 = _number("p2", p2)
        self._coeffs = (self.k1, self.k2, self.k3, self.p1, self.p2)
        self._zero = not any(self._coeffs)
        fold = _fold_radius(self.k1, self.k2, self.k3)
        self._fold_d = fold  # distorted-plane radius of the fold
        if math.isfinite(fold):
            rd = _FOLD_MARGIN * fold
            rho = rd * rd
            self._fold_u = rd * (1.0 + rho * (self.k1 + rho * (self.k2 + rho * self.k3)))  # its undistorted radius
        else:
            self._fold_u = math.inf

    def _distortion_valid(self, u, v):
        if not math.isfinite(self._fold_u):
            return None
        ok = u * u + v * v < self._fold_u * self._fold_u
        return None if ok.all() else ok

    def _distort(self, u, v, jac: bool):
        if self._zero:
            if not jac:
                return u, v, None, None
            zero = np.zeros_like(u)
            return u, v, (np.ones_like(u), zero, zero, np.ones_like(u)), None
        tol = NEWTON_TOLERANCE * self._plane_radius
        ud, vd, j11, j12, j22, conv = _brown_inverse(u, v, self._coeffs, tol, _FOLD_MARGIN * self._fold_d)
        okm = conv
        if math.isfinite(self._fold_d):
            okm = okm & (ud * ud + vd * vd < (_FOLD_MARGIN * self._fold_d) ** 2)
        det = j11 * j22 - j12 * j12
        okm = okm & (det > 0.0)
        ok = None if okm.all() else okm
        if not jac:
            return ud, vd, None, ok
        if ok is not None:
            # Finite placeholder Jacobians outside the valid field.
            j11 = np.where(okm, j11, 1.0)
            j12 = np.where(okm, j12, 0.0)
            j22 = np.where(okm, j22, 1.0)
            det = np.where(okm, det, 1.0)
        # d(distorted)/d(undistorted) = inverse of the Jacobian of the distorted -> undistorted map.
        idet = np.divide(1.0, det, out=det)
        a = np.multiply(j22, idet, out=j22)
        b = np.multiply(j12, idet, out=j12)
        np.negative(b, out=b)
        e = np.multiply(j11, idet, out=j11)
        return ud, vd, (a, b, b, e), ok

    def _undistort(self, ud, vd):
        if self._zero:
            return ud, vd, None
        u, v, j11, j12, j22 = _brown(ud, vd, *self._coeffs)
        okm = j11 * j22 - j12 * j12 > 0.0
        if math.isfinite(self._fold_d):
            okm &= ud * ud + vd * vd < (_FOLD_MARGIN * self._fold_d) ** 2
        ok = None if okm.all() else okm
        return u, v, ok


class DivisionCamera(_DivisionMixin, _HalconCamera):
    """HALCON 'area_scan_division': a perspective area-scan camera with the division distortion model.

    Parameters
    ----------
    focus : float
        Focal length [length unit, m], > 0.
    kappa : float
        Division distortion coefficient [1 / length unit^2]; negative = barrel.
    sx, sy : float
        Pixel pitch (width, height of a sensor cell) [length unit], > 0.
    cx, cy : float
        Principal point: column (cx) and row (cy) [pixel].
    width, height : int
        Image size [pixel], > 0.
    """

    def __init__(self, *, focus, kappa, sx, sy, cx, cy, width, height):
        self._init_common(focus, sx, sy, cx, cy, width, height)
        self._init_kappa(kappa)

    @property
    def focus(self) -> float:
        """Focal length [length unit]."""
        return self._scale

    @staticmethod
    def _fields():
        return ("focus", "kappa", "sx", "sy", "cx", "cy", "width", "height")

    def _key(self):
        return tuple(getattr(self, n) for n in self._fields())

    def to_halcon(self, form: str = "legacy") -> list:
        values = [self.focus, self.kappa, self.sx, self.sy, self.cx, self.cy, self.width, self.height]
        return values if self._check_form(form) == "legacy" else ["area_scan_division", *values]

    to_halcon.__doc__ = CameraModel.to_halcon.__doc__


class PolynomialCamera(_PolynomialMixin, _HalconCamera):
    """HALCON 'area_scan_polynomial': a perspective area-scan camera with the polynomial distortion model.

    Parameters
    ----------
    focus : float
        Focal length [length unit, m], > 0.
    k1, k2, k3 : float
        Radial coefficients [1/unit^2, 1/unit^4, 1/unit^6] of the distorted -> undistorted map.
    p1, p2 : float
        Decentring coefficients [1/unit].
    sx, sy : float
        Pixel pitch [length unit], > 0.
    cx, cy : float
        Principal point column and row [pixel].
    width, height : int
        Image size [pixel].
    """

    def __init__(self, *, focus, k1, k2, k3, p1, p2, sx, sy, cx, cy, width, height):
        self._init_common(focus, sx, sy, cx, cy, width, height)
        self._init_poly(k1, k2, k3, p1, p2)

    @property
    def focus(self) -> float:
        """Focal length [length unit]."""
        return self._scale

    @staticmethod
    def _fields():
        return ("focus", "k1", "k2", "k3", "p1", "p2", "sx", "sy", "cx", "cy", "width", "height")

    def _key(self):
        return tuple(getattr(self, n) for n in self._fields())

    def to_halcon(self, form: str = "legacy") -> list:
        values = [
            self.focus, self.k1, self.k2, self.k3, self.p1, self.p2,
            self.sx, self.sy, self.cx, self.cy, self.width, self.height,
        ]  # fmt: skip
        return values if self._check_form(form) == "legacy" else ["area_scan_polynomial", *values]

    to_halcon.__doc__ = CameraModel.to_halcon.__doc__


class TelecentricDivisionCamera(_DivisionMixin, _HalconCamera):
    """HALCON 'area_scan_telecentric_division': parallel projection ``u = magnification * x``, division model.

    Parameters
    ----------
    magnification : float
        Lens magnification (image size / object size), > 0.
    kappa : float
        Division coefficient on the image plane [1 / length unit^2].
    sx, sy : float
        Pixel pitch on the sensor [length unit], > 0.
    cx, cy : float
        Principal point column and row [pixel].
    width, height : int
        Image size [pixel].

    Notes
    -----
    Points project whatever their z (no "behind the camera" for a telecentric lens). A legacy tuple with
    Focus = 0 is this model with magnification 1: its Sx, Sy and Kappa are object-side values.
    """

    _telecentric = True
    _scale_name = "magnification"

    def __init__(self, *, magnification, kappa, sx, sy, cx, cy, width, height):
        self._init_common(magnification, sx, sy, cx, cy, width, height)
        self._init_kappa(kappa)

    @property
    def magnification(self) -> float:
        """Lens magnification."""
        return self._scale

    @staticmethod
    def _fields():
        return ("magnification", "kappa", "sx", "sy", "cx", "cy", "width", "height")

    def _key(self):
        return tuple(getattr(self, n) for n in self._fields())

    def to_halcon(self, form: str = "legacy") -> list:
        if self._check_form(form) == "named":
            return [
                "area_scan_telecentric_division", self.magnification, self.kappa,
                self.sx, self.sy, self.cx, self.cy, self.width, self.height,
            ]  # fmt: skip
        # Legacy telecentric works on object-side coordinates (u = x): the exact equivalent has
        # kappa * m^2 and pixel sizes / m.
        m = self.magnification
        if m == 1.0:
            return [0.0, self.kappa, self.sx, self.sy, self.cx, self.cy, self.width, self.height]
        return [0.0, self.kappa * m * m, self.sx / m, self.sy / m, self.cx, self.cy, self.width, self.height]

    to_halcon.__doc__ = CameraModel.to_halcon.__doc__


class TelecentricPolynomialCamera(_PolynomialMixin, _HalconCamera):
    """HALCON 'area_scan_telecentric_polynomial': parallel projection ``u = magnification * x``, polynomial model.

    Parameters
    ----------
    magnification : float
        Lens magnification, > 0.
    k1, k2, k3, p1, p2 : float
        Polynomial coefficients on the image plane (as :class:`PolynomialCamera`).
    sx, sy : float
        Pixel pitch on the sensor [length unit], > 0.
    cx, cy : float
        Principal point column and row [pixel].
    width, height : int
        Image size [pixel].
    """

    _telecentric = True
    _scale_name = "magnification"

    def __init__(self, *, magnification, k1, k2, k3, p1, p2, sx, sy, cx, cy, width, height):
        self._init_common(magnification, sx, sy, cx, cy, width, height)
        self._init_poly(k1, k2, k3, p1, p2)

    @property
    def magnification(self) -> float:
        """Lens magnification."""
        return self._scale

    @staticmethod
    def _fields():
        return ("magnification", "k1", "k2", "k3", "p1", "p2", "sx", "sy", "cx", "cy", "width", "height")

    def _key(self):
        return tuple(getattr(self, n) for n in self._fields())

    def to_halcon(self, form: str = "legacy") -> list:
        rest = [self.sx, self.sy, self.cx, self.cy, self.width, self.height]
        m = self.magnification
        if self._check_form(form) == "named":
            return ["area_scan_telecentric_polynomial", m, self.k1, self.k2, self.k3, self.p1, self.p2, *rest]
        if m == 1.0:
            return [0.0, self.k1, self.k2, self.k3, self.p1, self.p2, *rest]
        m2 = m * m
        return [
            0.0, self.k1 * m2, self.k2 * m2 * m2, self.k3 * m2 * m2 * m2, self.p1 * m, self.p2 * m,
            self.sx / m, self.sy / m, self.cx, self.cy, self.width, self.height,
        ]  # fmt: skip

    to_halcon.__doc__ = CameraModel.to_halcon.__doc__


# =============================================================================================== OpenCV pinhole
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
        if k[0, 1] != 0.0:
            raise InputError("K", f"skew K[0, 1] must be 0 (cv2.projectPoints ignores it), got {k[0, 1]}")
        if k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
            raise InputError("K", f"must have the form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k.tolist()}")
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
        self._coeffs = (self.k1, self.k2, self.k3, self.p2, self.p1)  # _brown's (k1, k2, k3, a, b)
        self._zero = not any(self._coeffs)
        fold = _fold_radius(self.k1, self.k2, self.k3)
        self._fold_n = _FOLD_MARGIN * fold  # normalised undistorted radius limit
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
        xd, yd, j11, j12, j22 = _brown(xn, yn, *self._coeffs)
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

    def project_with_jacobian(self, points_cam: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        return self._project(points_cam, check, True)

    project_with_jacobian.__doc__ = CameraModel.project_with_jacobian.__doc__

    def valid_mask(self, points_cam: Any) -> np.ndarray:
        pts = _as_array(points_cam, "points_cam", 3)
        xn, yn, _, zok = self._normalised(pts)
        ok = np.ones(pts.shape[0], dtype=bool)
        if not self._zero:
            _, _, j11, j12, j22 = _brown(xn, yn, *self._coeffs)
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
        xn, yn, j11, j12, j22, conv = _brown_inverse(xd, yd, self._coeffs, tol, self._fold_n)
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
        cam, _ = camera_from_opencv(self.K, self.dist, self.width, self.height, model="division")
        return cam.to_halcon(form)


# =============================================================================================== HALCON tuples
def _tuple_values(cam_param: Any, name: str) -> list:
    if isinstance(cam_param, np.ndarray):
        cam_param = cam_param.tolist()
    if isinstance(cam_param, (str, bytes)) or not hasattr(cam_param, "__len__"):
        raise InputError(name, f"must be a HALCON camera-parameter tuple (a list), got {type(cam_param).__name__}")
    return list(cam_param)


def _legacy_numbers(values: list, name: str, labels: tuple[str, ...]) -> list[float]:
    out = []
    for i, (label, v) in enumerate(zip(labels, values)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
            raise InputError(name, f"{label} (value {i}) must be a number, got {v!r}")
        f = float(v)
        if not math.isfinite(f):
            raise InputError(name, f"{label} (value {i}) must be finite, got {f}")
        out.append(f)
    return out


def _check_tuple_values(vals: list[float], labels: tuple[str, ...], name: str, scale_label: str, telecentric_ok: bool):
    """Range checks shared by the legacy and named forms; messages read ``cam_param: Sx must be > 0, got 0.0``."""
    lab = dict(zip(labels, vals))
    for key in ("Sx", "Sy"):
        if lab[key] <= 0.0:
            raise InputError(name, f"{key} must be > 0, got {lab[key]}")
    for key in ("ImageWidth", "ImageHeight"):
        v = lab[key]
        if v != int(v) or v <= 0:
            raise InputError(name, f"{key} must be a positive integer, got {v}")
    s = lab[scale_label]
    if s < 0.0 or (s == 0.0 and not telecentric_ok):
        raise InputError(name, f"{scale_label} must be > 0, got {s}")


_DIV_LABELS = ("Focus", "Kappa", "Sx", "Sy", "Cx", "Cy", "ImageWidth", "ImageHeight")
_POLY_LABELS = ("Focus", "K1", "K2", "K3", "P1", "P2", "Sx", "Sy", "Cx", "Cy", "ImageWidth", "ImageHeight")


def camera_from_halcon(cam_param: Any, name: str = "cam_param") -> CameraModel:
    """A camera model from a HALCON camera-parameter tuple (legacy or named form).

    Parameters
    ----------
    cam_param : list or CameraModel
        Legacy (HALCON <= 12): 8 values ``[Focus, Kappa, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (division)
        or 12 values ``[Focus, K1, K2, K3, P1, P2, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (polynomial);
        ``Focus = 0`` means telecentric (u = x: magnification 1, object-side Sx, Sy, Kappa). Named (HALCON >=
        13): the model name first: 'area_scan_division', 'area_scan_polynomial',
        'area_scan_telecentric_division', 'area_scan_telecentric_polynomial' (telecentric: Magnification in
        place of Focus). Lengths in the caller's unit (m), Cx = column and Cy = row of the principal point.
        A CameraModel is returned unchanged.
    name : str
        The parameter's name for error messages.

    Returns
    -------
    CameraModel
        DivisionCamera, PolynomialCamera, TelecentricDivisionCamera or TelecentricPolynomialCamera.

    Raises
    ------
    UnsupportedModelError
        Tilt (10 or 14 values, 'area_scan_tilt_*'), line-scan (11 values, 'line_scan*') and hypercentric
        ('area_scan_hypercentric_*') cameras.
    InputError
        Any other length, unknown model names, non-numbers, NaN, Sx or Sy <= 0, Focus < 0, non-integral or
        non-positive image size.
    """
    if isinstance(cam_param, CameraModel):
        return cam_param
    values = _tuple_values(cam_param, name)
    if values and isinstance(values[0], str):
        return _from_named(values, name)
    n = len(values)
    if n in (10, 14):
        raise UnsupportedModelError(
            name, f"{n} values is a legacy tilt-lens camera (area_scan_tilt_*), which graphcal does not support"
        )
    if n == 11:
        raise UnsupportedModelError(
            name, "11 values is a legacy line-scan camera ('line_scan'), which graphcal does not support"
        )
    if n not in (8, 12):
        raise InputError(
            name, f"must have 8 (division) or 12 (polynomial) values, or start with a model name; got {n} values"
        )
    labels = _DIV_LABELS if n == 8 else _POLY_LABELS
    vals = _legacy_numbers(values, name, labels)
    _check_tuple_values(vals, labels, name, "Focus", telecentric_ok=True)
    focus = vals[0]
    tail = dict(zip(("sx", "sy", "cx", "cy", "width", "height"), vals[-6:]))
    if n == 8:
        if focus == 0.0:
            return TelecentricDivisionCamera(magnification=1.0, kappa=vals[1], **tail)
        return DivisionCamera(focus=focus, kappa=vals[1], **tail)
    poly = dict(zip(("k1", "k2", "k3", "p1", "p2"), vals[1:6]))
    if focus == 0.0:
        return TelecentricPolynomialCamera(magnification=1.0, **poly, **tail)
    return PolynomialCamera(focus=focus, **poly, **tail)


def _from_named(values: list, name: str) -> CameraModel:
    model = values[0]
    if (
        model.startswith("area_scan_tilt")
        or model.startswith("line_scan")
        or model.startswith("area_scan_hypercentric")
    ):
        kind = "tilt-lens" if "tilt" in model else ("line-scan" if model.startswith("line_scan") else "hypercentric")
        raise UnsupportedModelError(name, f"camera model {model!r} ({kind}) is not supported")
    if model not in _HALCON_NAMES:
        raise InputError(name, f"unknown camera model {model!r}; expected one of {', '.join(_HALCON_NAMES)}")
    poly = "polynomial" in model
    tele = "telecentric" in model
    labels = _POLY_LABELS if poly else _DIV_LABELS
    if tele:
        labels = ("Magnification",) + labels[1:]
    if len(values) != len(labels) + 1:
        raise InputError(name, f"{model!r} needs {len(labels)} values after the name, got {len(values) - 1}")
    vals = _legacy_numbers(values[1:], name, labels)
    _check_tuple_values(vals, labels, name, labels[0], telecentric_ok=False)
    tail = dict(zip(("sx", "sy", "cx", "cy", "width", "height"), vals[-6:]))
    scale = {"magnification": vals[0]} if tele else {"focus": vals[0]}
    if poly:
        coeffs = dict(zip(("k1", "k2", "k3", "p1", "p2"), vals[1:6]))
        cls = TelecentricPolynomialCamera if tele else PolynomialCamera
        return cls(**scale, **coeffs, **tail)
    cls = TelecentricDivisionCamera if tele else DivisionCamera
    return cls(**scale, kappa=vals[1], **tail)


# =============================================================================================== OpenCV conversion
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
    common = dict(focus=focus, sx=sx, sy=sy, cx=cv.cx, cy=cv.cy, width=cv.width, height=cv.height)
    if cv._zero:
        if model == "division":
            return DivisionCamera(kappa=0.0, **common), 0.0
        return PolynomialCamera(k1=0.0, k2=0.0, k3=0.0, p1=0.0, p2=0.0, **common), 0.0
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
