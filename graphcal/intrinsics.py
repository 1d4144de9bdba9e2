"""Moved to :mod:`graphcal.engine.terms.intrinsics_marks` (``refinable_parameters`` also from :mod:`graphcal.engine`);
this alias goes in the next release."""

import warnings

from graphcal.engine.terms.intrinsics_marks import (
    IntrinsicsModel,
    camera_parameters,
    camera_with,
    refinable_parameters,
)

__all__ = ["refinable_parameters", "camera_parameters", "camera_with", "IntrinsicsModel"]

warnings.warn(
    "graphcal.intrinsics moved to graphcal.engine.terms.intrinsics_marks: import refinable_parameters from "
    "graphcal.engine",
    DeprecationWarning,
    stacklevel=2,
)
