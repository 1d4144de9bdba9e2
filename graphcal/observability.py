"""Moved to :mod:`graphcal.engine.observability` (the engine's internals); this alias goes in the next release."""

import warnings

from graphcal.engine.observability import *  # noqa: F403
from graphcal.engine.observability import __all__  # noqa: F401

warnings.warn("graphcal.observability moved to graphcal.engine.observability", DeprecationWarning, stacklevel=2)
