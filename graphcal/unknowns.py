"""Moved to :mod:`graphcal.engine.unknowns` (the engine's internals); this alias goes in the next release."""

import warnings

from graphcal.engine.unknowns import *  # noqa: F403
from graphcal.engine.unknowns import __all__  # noqa: F401

warnings.warn("graphcal.unknowns moved to graphcal.engine.unknowns", DeprecationWarning, stacklevel=2)
