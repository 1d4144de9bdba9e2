"""The camera model interface: what the solver, the plates and the HALCON facade ask of a camera."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from graphcal.cameras._checks import _as_array, _check_planes
from graphcal.errors import InputError, UnsupportedModelError

__all__ = ["CameraModel"]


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

    def parameter_jacobian(self, points_cam: Any, names) -> np.ndarray | None:
        """The analytic Jacobian of the pixels with respect to some of the camera's own parameters.

        Parameters
        ----------
        points_cam : (N, 3) array_like of float
            Points in the camera frame, in the camera's length unit.
        names : sequence of str
            Parameter names of :meth:`parameters` (k of them).

        Returns
        -------
        (N, 2, k) ndarray of float or None
            ``jacobian[i, j, l] = d pixels[i, j] / d names[l]``, in pixels per the parameter's unit; points that
            cannot be projected get finite meaningless values (as ``project(check=False)``). None when the model
            has no analytic form for one of the names (the base class: always): callers then take differences
            of :meth:`with_parameters` (:mod:`graphcal.engine.terms.intrinsics_marks` does).

        Raises
        ------
        InputError
            ``points_cam`` not (N, 3) finite numbers, or a name that is not one of the model's continuous
            parameters (:meth:`parameters` without ``width``, ``height``).
        """
        pts = _as_array(points_cam, "points_cam", 3)
        names = tuple(names)
        try:
            known = self.parameters()
        except UnsupportedModelError:
            return None  # (a model that does not list its parameters has no derivatives by name either)
        unknown = [n for n in names if n not in known or n in ("width", "height")]
        if unknown:
            raise InputError("names", f"{type(self).__name__} has no continuous parameter {', '.join(unknown)}")
        planes = self.parameter_jacobian_planes(pts[:, 0], pts[:, 1], pts[:, 2], names)
        return None if planes is None else np.ascontiguousarray(planes.transpose(2, 1, 0))

    def parameter_jacobian_planes(self, x: np.ndarray, y: np.ndarray, z: np.ndarray, names) -> np.ndarray | None:
        """:meth:`parameter_jacobian` in the solver's batch layout.

        Parameters
        ----------
        x, y, z : (K,) ndarray of float
            Camera-frame coordinates of K points (may be strided views), in the camera's length unit.
        names : sequence of str
            As :meth:`parameter_jacobian`.

        Returns
        -------
        (k, 2, K) ndarray of float or None
            ``out[l, j, i] = d pixel_j(point i) / d names[l]``; None as in :meth:`parameter_jacobian` (the base
            class has no analytic form: a subclass with one overrides this method).
        """
        return None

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

    def parameters(self) -> dict:
        """All parameters of the camera by name.

        Returns
        -------
        dict
            Parameter name -> value, in the model's own units: the keyword names of the HALCON models'
            constructors (``focus`` or ``magnification`` [length unit / unitless], distortion coefficients,
            ``sx``, ``sy`` [length unit], ``cx``, ``cy`` [pixel], ``width``, ``height`` [pixel, int]);
            ``fx, fy, cx, cy`` [pixel], ``k1, k2, p1, p2, k3`` (unitless) and ``width, height`` for a
            :class:`PinholeCamera`. :meth:`with_parameters` takes the same names.

        Raises
        ------
        UnsupportedModelError
            For a camera model that does not list its parameters (a subclass that does not override this).
        """
        raise UnsupportedModelError("camera", f"{type(self).__name__} does not list its parameters")

    def with_parameters(self, **changes: Any) -> CameraModel:
        """A camera of the same model with some parameters changed (the camera itself is not modified).

        Parameters
        ----------
        **changes
            New values by the names :meth:`parameters` uses, in the same units; the others are kept.

        Returns
        -------
        CameraModel
            A new camera of the same class, validated as its constructor validates.

        Raises
        ------
        InputError
            A name the model does not have, or a value its constructor refuses (naming the parameter).
        UnsupportedModelError
            For a camera model that does not list its parameters.
        """
        raise UnsupportedModelError("camera", f"{type(self).__name__} does not list its parameters")

    def _changed_parameters(self, changes: dict) -> dict:
        """:meth:`parameters` updated with ``changes``, or InputError for a name the model does not have."""
        values = self.parameters()
        unknown = [name for name in changes if name not in values]
        if unknown:
            raise InputError(
                ", ".join(unknown),
                f"{type(self).__name__} has no such parameter; its parameters are {', '.join(values)}",
            )
        values.update(changes)
        return values

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        names = self._fields()  # type: ignore[attr-defined]
        args = ", ".join(f"{n}={getattr(self, n)!r}" for n in names)
        return f"{type(self).__name__}({args})"
