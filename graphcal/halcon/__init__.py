"""The HALCON facade: operators by their HALCON names, with HALCON's argument order and semantics.

A thin translation layer over graphcal's Pythonic API (no numerics of its own). Tuples are flat Python lists,
poses are 7-value lists ``[Tx, Ty, Tz, Rx, Ry, Rz, Type]`` with angles in degrees, and lengths are in the
caller's unit, as in HALCON. Outputs are returned (HALCON's output control parameters), in HALCON's order.
"""

from graphcal.halcon.cameras import *  # noqa: F401,F403
from graphcal.halcon.checks import *  # noqa: F401,F403
from graphcal.halcon.hand_eye import *  # noqa: F401,F403
from graphcal.halcon.plates import *  # noqa: F401,F403
from graphcal.halcon.poses import *  # noqa: F401,F403
