"""Camera models: HALCON's area-scan division and polynomial models (perspective and telecentric) and OpenCV's
pinhole model, with projection, analytic projection Jacobians, validity masks and lines of sight.

Frames and units
----------------
Points are given in the camera frame: x right, y down, z along the optical axis, in the camera's length unit
(metres for a HALCON camera whose Focus, Sx and Sy are in metres). Pixels are ``(x, y) = (column, row)``
with ``(0, 0)`` the centre of the top-left pixel. (The HALCON facade, :mod:`graphcal.halcon.cameras`, speaks
``(row, column)``.) The formulas, the tuple layouts and every inferred convention are in docs/camera-models.md.

Modules
-------
- :mod:`~graphcal.cameras.base`: :class:`CameraModel`, the interface the solver, the plates and the facade use;
- :mod:`~graphcal.cameras.distortion`: the distortion kernels (Brown-Conrady map and its Newton inverse,
  HALCON's division and polynomial models, with Jacobians);
- :mod:`~graphcal.cameras.halcon_models`: the four HALCON models, declared from one table of fields;
- :mod:`~graphcal.cameras.pinhole`: OpenCV's pinhole model;
- :mod:`~graphcal.cameras.parameter_jacobians`: the pixels' analytic Jacobians with respect to the cameras' own
  parameters (what refining the camera in the solve needs);
- :mod:`~graphcal.cameras.halcon_tuples`: HALCON camera-parameter tuples -> models;
- :mod:`~graphcal.cameras.opencv`: conversions to and from OpenCV's K and distortion, with fit residuals.

Speed matters: ``project_with_jacobian`` is the solver's inner loop, so the numerics work on whole columns with
hand-written arithmetic (no per-point Python, no einsum).
"""

from graphcal.cameras.base import CameraModel
from graphcal.cameras.distortion import NEWTON_MAX_ITERATIONS, NEWTON_TOLERANCE
from graphcal.cameras.halcon_models import (
    DivisionCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
)
from graphcal.cameras.halcon_tuples import camera_from_halcon
from graphcal.cameras.opencv import camera_from_opencv, camera_to_opencv
from graphcal.cameras.pinhole import DEFAULT_PIXEL_SIZE, PinholeCamera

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
