"""Moved to :mod:`graphcal.extensions.multi_camera` (import from :mod:`graphcal.extensions`); goes next release."""

import warnings

from graphcal.extensions.multi_camera import AdditionalCamera

__all__ = ["AdditionalCamera"]

warnings.warn(
    "graphcal.multi_camera moved to graphcal.extensions: import AdditionalCamera from graphcal.extensions",
    DeprecationWarning,
    stacklevel=2,
)
