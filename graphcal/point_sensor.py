"""Moved to :mod:`graphcal.extensions.point_sensor` (import from :mod:`graphcal.extensions`); goes next release."""

import warnings

from graphcal.extensions.point_sensor import PointSensor

__all__ = ["PointSensor"]

warnings.warn(
    "graphcal.point_sensor moved to graphcal.extensions: import PointSensor from graphcal.extensions",
    DeprecationWarning,
    stacklevel=2,
)
