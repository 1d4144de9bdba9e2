"""HALCON's procedure ``check_hand_eye_calibration_input_poses``, on flat pose tuples."""

from __future__ import annotations

import numpy as np

from graphcal.input_check import check_input_poses
from graphcal.pose import check_halcon_poses, halcon_pose_to_matrix

__all__ = ["check_hand_eye_calibration_input_poses"]


def check_hand_eye_calibration_input_poses(
    base_H_tool_poses, cam_H_cal_poses, rotation_tolerance=0.05, translation_tolerance=0.005, robot="articulated"
):
    """Check the input poses of a hand-eye calibration; return the warnings (empty list: no problems).

    Parameters
    ----------
    base_H_tool_poses : sequence of float
        7 values per pose (like MRelPoses): the robot tool in the base frame, for both setups.
    cam_H_cal_poses : sequence of float
        7 values per pose: the plate in the camera frame (find_marks_and_pose's pose), same order.
    rotation_tolerance : float
        Radians (HALCON's typical call: 0.05).
    translation_tolerance : float
        In the poses' length unit (typical 0.005 m).
    robot : {'articulated', 'scara'}
        Which kind of robot (HALCON's calibration data model type).

    Returns
    -------
    list of str
        See :func:`graphcal.input_check.check_input_poses` for the algorithm and the messages.
    """
    robot_poses = np.array(
        [halcon_pose_to_matrix(p) for p in check_halcon_poses(base_H_tool_poses, "base_H_tool_poses")]
    )
    plates = np.array([halcon_pose_to_matrix(p) for p in check_halcon_poses(cam_H_cal_poses, "cam_H_cal_poses")])
    return check_input_poses(robot_poses, plates, rotation_tolerance, translation_tolerance, robot)
