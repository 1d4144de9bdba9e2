"""The other readings of robot poses handed to the library as ``base_H_tool`` arrays.

The data-set layer (:mod:`graphcal.datasets.readings`) re-reads a pose file's raw numbers under the conventions its
manifest may have meant. Arrays carry no raw numbers, but a quaternion is recovered exactly from its rotation
matrix (up to a sign that changes no rotation), so the quaternion order, the usual mix-up of ROS (xyzw) and most
robot controllers (wxyz), can be tested from the matrices alone: each pose's quaternion re-read in the other order,
both ways (:func:`quaternion_readings`). The chain test (:func:`graphcal.mistakes.diagnose`) tries them with the
others. (Euler angles cannot be recovered so: :mod:`graphcal.robot` refuses instead angles passed as radians
beyond two turns, which are degrees.)

Frames and units: ``base_H_tool`` (M, 4, 4) maps tool coordinates into the robot base, metres.
"""

from __future__ import annotations

import numpy as np

from graphcal.explanations import Reading
from graphcal.transforms import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz

__all__ = ["quaternion_readings"]

_SCALAR = {"wxyz": "scalar first", "xyzw": "scalar last"}


def quaternion_readings(base_H_tool) -> list[Reading]:
    """Two :class:`graphcal.mistakes.Reading` of ``base_H_tool`` (M, 4, 4), metres: built from xyzw quaternions
    read as wxyz, and from wxyz read as xyzw (code ``'quaternion-order'``, key ``base_H_tool``)."""
    poses = np.asarray(base_H_tool, dtype=float)
    out = []
    for read_as, meant in (("wxyz", "xyzw"), ("xyzw", "wxyz")):
        reordered = []
        for h in poses:
            q = rotation_to_quaternion_wxyz(h[:3, :3])
            raw = q if read_as == "wxyz" else np.r_[q[1:], q[0]]  # the four numbers as the caller had them
            g = h.copy()
            g[:3, :3] = quaternion_wxyz_to_rotation(raw if meant == "wxyz" else np.r_[raw[3], raw[:3]])
            reordered.append(g)
        out.append(
            Reading(
                "quaternion-order",
                "base_H_tool",
                f"the robot poses' rotations look built from {meant} quaternions ({_SCALAR[meant]}) read as "
                f"{read_as} ({_SCALAR[read_as]})",
                f"build base_H_tool with order='{meant}' (graphcal.robot.from_position_quaternion; "
                f"robot_poses.quaternion_order: {meant} in a manifest)",
                np.array(reordered),
            )  # fmt: skip
        )
    return out
