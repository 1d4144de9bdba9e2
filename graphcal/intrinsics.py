"""Moved to :mod:`graphcal.engine.terms.intrinsics_marks` (``refinable_parameters``: also
:func:`graphcal.refinable_parameters`); this alias goes in the next release."""

import warnings

from graphcal.engine.terms.intrinsics_marks import IntrinsicsModel, refinable_parameters

__all__ = ["refinable_parameters", "camera_parameters", "camera_with", "IntrinsicsModel"]


def camera_parameters(camera):
    """Deprecated: ``camera.parameters()``."""
    return camera.parameters()


def camera_with(camera, changes: dict):
    """Deprecated: ``camera.with_parameters(**changes)``."""
    return camera.with_parameters(**changes)


warnings.warn(
    "graphcal.intrinsics moved to graphcal.engine.terms.intrinsics_marks: use graphcal.refinable_parameters and the "
    "cameras' parameters() / with_parameters()",
    DeprecationWarning,
    stacklevel=2,
)
