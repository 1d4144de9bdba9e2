"""Compatibility module: the camera models live in :mod:`graphcal.cameras` (one module per concept).

Every public name this module had is re-exported here unchanged (the same objects); new code imports
``graphcal.cameras``.
"""

import warnings

from graphcal.cameras import (
    DEFAULT_PIXEL_SIZE,
    NEWTON_MAX_ITERATIONS,
    NEWTON_TOLERANCE,
    CameraModel,
    DivisionCamera,
    PinholeCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
    camera_from_halcon,
    camera_from_opencv,
    camera_to_opencv,
)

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

warnings.warn(
    "graphcal.camera moved to graphcal.cameras: import from graphcal.cameras (this alias goes in the next release)",
    DeprecationWarning,
    stacklevel=2,
)
