"""HALCON's four area-scan camera models, declared from one table of fields.

The table (:data:`HALCON_MODELS`) says, per model, its HALCON name, whether it is telecentric and its fields in
HALCON's tuple order: the keyword and attribute name, HALCON's label and how the value reads in a legacy
telecentric tuple. The classes' attributes, equality, ``repr``, :meth:`~CameraModel.parameters`, both tuple forms
of :meth:`~CameraModel.to_halcon` and :func:`graphcal.cameras.camera_from_halcon` all come from it.

Projection chain (docs/camera-models.md, section 2): camera point -> undistorted image plane
(``u = focus x / z`` or ``u = magnification x``) -> distorted image plane (:mod:`graphcal.cameras.distortion`)
-> pixel ``col = ud / sx + cx``, ``row = vd / sy + cy``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from graphcal.cameras._checks import (
    _as_array,
    _check_planes,
    _combine_masks,
    _focal_pixels,
    _number,
    _pixel_coordinate,
    _positive,
    _raise_invalid,
    _size,
)
from graphcal.cameras.base import CameraModel
from graphcal.cameras.distortion import (
    NEWTON_TOLERANCE,
    division_distort,
    division_undistort,
    division_valid,
    polynomial_distort,
    polynomial_fold,
    polynomial_undistort,
    polynomial_valid,
)
from graphcal.cameras.parameter_jacobians import halcon_parameter_jacobian
from graphcal.errors import InputError

__all__ = [
    "HalconField",
    "HalconModel",
    "HALCON_MODELS",
    "halcon_model",
    "DivisionCamera",
    "PolynomialCamera",
    "TelecentricDivisionCamera",
    "TelecentricPolynomialCamera",
]


# =============================================================================================== the table
@dataclass(frozen=True)
class HalconField:
    """One parameter of a HALCON camera model.

    Attributes
    ----------
    name : str
        Keyword of the constructor and attribute of the camera (``'focus'``, ``'kappa'``, ``'sx'``, ...).
    label : str
        HALCON's name of the value in a camera-parameter tuple (``'Focus'``, ``'Kappa'``, ``'Sx'``, ...).
    to_legacy : callable or None
        ``(value, magnification) -> value`` of a telecentric camera's field in the legacy tuple (Focus = 0,
        object-side coordinates ``u = x``); None: the value is the same. The scale field itself becomes 0.
    doc : str
        Docstring of the scale field's read-only property.
    """

    name: str
    label: str
    to_legacy: Callable[[float, float], float] | None = None
    doc: str = ""


@dataclass(frozen=True)
class HalconModel:
    """One of HALCON's area-scan camera models: its name, projection and fields in tuple order.

    Attributes
    ----------
    name : str
        HALCON's model name, the first value of a named tuple (``'area_scan_division'``, ...).
    telecentric : bool
        Parallel projection (``u = magnification * x``) instead of perspective (``u = focus * x / z``).
    fields : tuple of HalconField
        In HALCON's tuple order; the first is the scale (focus or magnification).
    """

    name: str
    telecentric: bool
    fields: tuple[HalconField, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The fields' keyword names, in tuple order."""
        return tuple(f.name for f in self.fields)

    @property
    def labels(self) -> tuple[str, ...]:
        """HALCON's labels of the fields, in tuple order (``('Focus', 'Kappa', 'Sx', ...)``)."""
        return tuple(f.label for f in self.fields)


# Legacy telecentric tuples work on object-side coordinates (u = x): the exact equivalent of magnification m
# scales each coefficient by the power of m of its unit (kappa, K1 in 1/unit^2, ..., P1 in 1/unit, Sx in unit).
_FOCUS = HalconField("focus", "Focus", doc="Focal length [length unit].")
_MAGNIFICATION = HalconField("magnification", "Magnification", doc="Lens magnification.")
_DIVISION = (HalconField("kappa", "Kappa", lambda v, m: v * m * m),)
_POLYNOMIAL = (
    HalconField("k1", "K1", lambda v, m: v * (m * m)),
    HalconField("k2", "K2", lambda v, m: v * (m * m) * (m * m)),
    HalconField("k3", "K3", lambda v, m: v * (m * m) * (m * m) * (m * m)),
    HalconField("p1", "P1", lambda v, m: v * m),
    HalconField("p2", "P2", lambda v, m: v * m),
)
_SENSOR = (
    HalconField("sx", "Sx", lambda v, m: v / m),
    HalconField("sy", "Sy", lambda v, m: v / m),
    HalconField("cx", "Cx"),
    HalconField("cy", "Cy"),
    HalconField("width", "ImageWidth"),
    HalconField("height", "ImageHeight"),
)

#: The four models, in the order HALCON's documentation lists them (and error messages name them).
HALCON_MODELS = (
    HalconModel("area_scan_division", False, (_FOCUS, *_DIVISION, *_SENSOR)),
    HalconModel("area_scan_polynomial", False, (_FOCUS, *_POLYNOMIAL, *_SENSOR)),
    HalconModel("area_scan_telecentric_division", True, (_MAGNIFICATION, *_DIVISION, *_SENSOR)),
    HalconModel("area_scan_telecentric_polynomial", True, (_MAGNIFICATION, *_POLYNOMIAL, *_SENSOR)),
)
_BY_NAME = {m.name: m for m in HALCON_MODELS}
_CLASSES: dict[str, type] = {}  # model name -> class, filled as the classes below are declared


def halcon_model(name: str) -> tuple[HalconModel, type]:
    """The table row of a HALCON model name and the class that implements it.

    Parameters
    ----------
    name : str
        One of the names of :data:`HALCON_MODELS`.

    Returns
    -------
    (HalconModel, type)

    Raises
    ------
    InputError
        For any other name.
    """
    if name not in _BY_NAME:
        raise InputError("model", f"unknown HALCON camera model {name!r}; expected one of {', '.join(_BY_NAME)}")
    return _BY_NAME[name], _CLASSES[name]


def _scale_property(field: HalconField) -> property:
    return property(lambda self: self._scale, doc=field.doc)


# =============================================================================================== shared pipeline
class _HalconCamera(CameraModel):
    """Shared pipeline of HALCON's area-scan models: image-plane mapping, distortion, pixel grid.

    A subclass names its row of the table as ``_model``; its scale property (``focus`` or ``magnification``),
    whether it is telecentric and its place in :func:`halcon_model` follow from the row.
    """

    _model: ClassVar[HalconModel]
    _telecentric = False
    _scale_name = "focus"  # 'focus' or 'magnification'

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        model = cls.__dict__.get("_model")
        if model is None:
            return
        scale = model.fields[0]
        cls._telecentric = model.telecentric
        cls._scale_name = scale.name
        setattr(cls, scale.name, _scale_property(scale))
        _CLASSES[model.name] = cls

    def _init_common(self, scale, sx, sy, cx, cy, width, height) -> None:
        self._scale = _positive(self._scale_name, scale)
        self.sx = _positive("sx", sx)
        self.sy = _positive("sy", sy)
        self.cx = _pixel_coordinate("cx", cx)
        self.cy = _pixel_coordinate("cy", cy)
        self.width = _size("width", width)
        self.height = _size("height", height)
        if not self._telecentric:
            _focal_pixels(self._scale_name, self._scale / min(self.sx, self.sy), f"{self._scale_name} / sx")
        self._isx = 1.0 / self.sx
        self._isy = 1.0 / self.sy
        # Image-plane half-diagonal: the scale of the Newton tolerance.
        du = max(abs(self.cx + 0.5), abs(self.width - 0.5 - self.cx)) * self.sx
        dv = max(abs(self.cy + 0.5), abs(self.height - 0.5 - self.cy)) * self.sy
        self._plane_radius = math.hypot(du, dv)

    @property
    def is_telecentric(self) -> bool:
        return self._telecentric

    # ------------------------------------------------------------------------------------------ the table's fields
    @classmethod
    def _fields(cls) -> tuple[str, ...]:
        return cls._model.names

    def _key(self) -> tuple:
        return tuple(getattr(self, n) for n in self._fields())

    def parameters(self) -> dict:
        return dict(zip(self._fields(), self._key()))

    parameters.__doc__ = CameraModel.parameters.__doc__

    def with_parameters(self, **changes: Any) -> CameraModel:
        return type(self)(**self._changed_parameters(changes))

    with_parameters.__doc__ = CameraModel.with_parameters.__doc__

    def to_halcon(self, form: str = "legacy") -> list:
        model = self._model
        values = list(self._key())
        if self._check_form(form) == "named":
            return [model.name, *values]
        if not model.telecentric:
            return values
        m = self._scale
        legacy = [v if f.to_legacy is None else f.to_legacy(v, m) for f, v in zip(model.fields[1:], values[1:])]
        return [0.0, *legacy]

    to_halcon.__doc__ = CameraModel.to_halcon.__doc__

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

    def parameter_jacobian_planes(self, x, y, z, names) -> np.ndarray | None:
        _check_planes(x, y, z)
        if type(self) not in _CLASSES.values():
            return None  # a subclass may project otherwise: its caller takes differences of its own projection
        return halcon_parameter_jacobian(self, x, y, z, tuple(names))

    parameter_jacobian_planes.__doc__ = CameraModel.parameter_jacobian_planes.__doc__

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


# =============================================================================================== distortion
class _DivisionMixin:
    """HALCON's division model: undistorted = distorted / (1 + kappa r_d^2); its inverse in closed form."""

    _field_text = "points lie outside the division model's valid field (1 - 4 kappa r^2 <= 0)"

    def _init_kappa(self, kappa) -> None:
        self.kappa = _number("kappa", kappa)

    def _distortion_valid(self, u, v):
        return division_valid(u, v, self.kappa)

    def _distort(self, u, v, jac: bool):
        return division_distort(u, v, self.kappa, jac)

    def _undistort(self, ud, vd):
        return division_undistort(ud, vd, self.kappa)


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
        # distorted-plane radius of the fold, and the undistorted radius of FOLD_MARGIN times it
        self._fold_d, self._fold_u = polynomial_fold(self.k1, self.k2, self.k3)

    def _distortion_valid(self, u, v):
        return polynomial_valid(u, v, self._fold_u)

    def _distort(self, u, v, jac: bool):
        tol = NEWTON_TOLERANCE * self._plane_radius  # type: ignore[attr-defined]
        return polynomial_distort(u, v, self._coeffs, self._fold_d, tol, jac)

    def _undistort(self, ud, vd):
        return polynomial_undistort(ud, vd, self._coeffs, self._fold_d)


# =============================================================================================== the four models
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

    _model = _BY_NAME["area_scan_division"]

    def __init__(self, *, focus, kappa, sx, sy, cx, cy, width, height):
        self._init_common(focus, sx, sy, cx, cy, width, height)
        self._init_kappa(kappa)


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

    _model = _BY_NAME["area_scan_polynomial"]

    def __init__(self, *, focus, k1, k2, k3, p1, p2, sx, sy, cx, cy, width, height):
        self._init_common(focus, sx, sy, cx, cy, width, height)
        self._init_poly(k1, k2, k3, p1, p2)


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

    _model = _BY_NAME["area_scan_telecentric_division"]

    def __init__(self, *, magnification, kappa, sx, sy, cx, cy, width, height):
        self._init_common(magnification, sx, sy, cx, cy, width, height)
        self._init_kappa(kappa)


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

    _model = _BY_NAME["area_scan_telecentric_polynomial"]

    def __init__(self, *, magnification, k1, k2, k3, p1, p2, sx, sy, cx, cy, width, height):
        self._init_common(magnification, sx, sy, cx, cy, width, height)
        self._init_poly(k1, k2, k3, p1, p2)
