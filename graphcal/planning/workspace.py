"""Where the robot may go: a box for the flange position and, optionally, a cone of tool z axis directions.

A candidate ``base_H_tool`` (metres, base frame) is reachable when its flange position (the translation) is inside
the box (min and max corner, inclusive) and, with a cone, the angle between its tool z axis and the nominal
orientation's is at most the cone's half-angle (the roll about the tool z axis is free: a 6-axis robot's last
joint). The rough setup's ``workspace`` and ``orientation`` keys are one (docs/planning.md); ``graphcal plan DATASET
--next N --box ...`` or ``--setup ROUGH.yaml`` gives one to the next poses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal.errors import InputError

__all__ = ["Workspace", "MAX_CELL_DISTANCE", "box_from_bounds"]

#: A workspace corner (or a plate, a camera) farther than this from the robot base (metres) is a unit mistake.
MAX_CELL_DISTANCE = 20.0


@dataclass(frozen=True)
class Workspace:
    """Attributes: ``box`` (2, 3) min and max flange position, base frame, metres; ``nominal`` (3, 3) the nominal
    flange rotation (``base_H_tool``) and ``cone`` the largest tool z axis angle from it, radians (None: any)."""

    box: np.ndarray
    nominal: np.ndarray | None = None
    cone: float | None = None

    def contains(self, base_H_tool: np.ndarray) -> np.ndarray:
        """(K,) bool: which poses (K, 4, 4) have the flange in the box and the tool z axis within the cone."""
        return self.in_box(base_H_tool) & (
            self.cone_angles(base_H_tool) <= (math.pi if self.cone is None else self.cone)
        )

    def in_box(self, base_H_tool: np.ndarray) -> np.ndarray:
        """(K,) bool: the flange position inside the box."""
        t = base_H_tool[:, :3, 3]
        return np.all((t >= self.box[0]) & (t <= self.box[1]), axis=1)

    def cone_angles(self, base_H_tool: np.ndarray) -> np.ndarray:
        """(K,) radians between each pose's tool z axis and the nominal one's (0 without a nominal)."""
        if self.nominal is None:
            return np.zeros(len(base_H_tool))
        return np.arccos(np.clip(base_H_tool[:, :3, 2] @ self.nominal[:, 2], -1.0, 1.0))

    def describe(self) -> str:
        """``x 0.20..0.90 m, y ..., z ...`` (and the cone): the workspace in words."""
        text = describe_box(*self.box)
        return text if self.cone is None else f"{text}, tool z within {math.degrees(self.cone):.0f} deg"


def describe_box(lo: np.ndarray, hi: np.ndarray) -> str:
    """``x 0.2..0.9 m, y ..., z ...``: a box (min and max corner, metres) in words, 3 significant digits."""
    return ", ".join(f"{axis} {a:.3g}..{b:.3g} m" for axis, a, b in zip("xyz", lo, hi))


def box_from_bounds(values, name: str = "--box") -> np.ndarray:
    """(2, 3) min and max corner from ``XMIN XMAX YMIN YMAX ZMIN ZMAX`` (metres, base frame); InputError naming
    ``name`` when a bound is not finite, a min is not below its max, or a corner lies beyond
    :data:`MAX_CELL_DISTANCE` (millimetres given as metres)."""
    v = np.asarray(values, dtype=float)
    if v.shape != (6,) or not np.isfinite(v).all():
        raise InputError(name, f"needs 6 finite numbers XMIN XMAX YMIN YMAX ZMIN ZMAX (metres), got {values!r}")
    lo, hi = v[0::2], v[1::2]
    for axis, a, b in zip("xyz", lo, hi):
        if not a < b:
            raise InputError(name, f"min must be below max on every axis ({axis}: min {a:g}, max {b:g})")
    far = float(np.abs(v).max())
    if far > MAX_CELL_DISTANCE:
        raise InputError(name, f"reaches {far:.3g} m from the robot base; a robot cell is at most "
                         f"{MAX_CELL_DISTANCE:g} m: the box is in metres (millimetres? divide by 1000)")  # fmt: skip
    return np.stack([lo, hi])
