"""Moved to :mod:`graphcal.engine.optimizer` (the engine's internals); this alias goes in the next release."""

import warnings

from graphcal.engine.optimizer import *  # noqa: F403
from graphcal.engine.optimizer import __all__  # noqa: F401

warnings.warn("graphcal.optimizer moved to graphcal.engine.optimizer", DeprecationWarning, stacklevel=2)
