"""HALCON's procedure ``check_hand_eye_calibration_input_poses``, on flat pose tuples."""

from __future__ import annotations

import numpy as np

from graphcal.input_check import HALCON_CODES, input_pose_diagnostics
from graphcal.pose import check_halcon_poses, halcon_pose_to_matrix

__all__ = ["check_hand_eye_calibration_input_poses"]


def check_hand_eye_calibration_input_poses(
    base_H_tool_poses, cam_H_cal_poses, rotation_tolerance=0.05, translation_tolerance=0.005, robot="articulated"
):
    """Check the input poses of a hand-eye calibration; return the warnings (empty list: no problems).

    HALCON's semantics: the tolerances are used as given (HALCON's procedure has no data-driven default; graphcal's
    :func:`graphcal.input_check.input_pose_diagnostics` has), and only HALCON's warnings are returned (not the
    images graphcal names).

    Parameters
    ----------
    base_H_tool_poses : sequence of float
        7 values per pose (like MRelPoses): the robot tool in the base frame, for both setups; metres.
    cam_H_cal_poses : sequence of float
        7 values per pose: the plate in the camera frame (find_marks_and_pose's pose), same order; metres.
    rotation_tolerance : float
        Radians (HALCON's typical call: 0.05).
    translation_tolerance : float
        Metres (typical 0.005).
    robot : {'articulated', 'scara'}
        Which kind of robot (HALCON's calibration data model type).

    Returns
    -------
    list of str
        See :func:`graphcal.input_check.input_pose_diagnostics` for the algorithm and the messages (differences in
        deg and mm).
    """
    robot_poses = np.array(
        [halcon_pose_to_matrix(p) for p in check_halcon_poses(base_H_tool_poses, "base_H_tool_poses")]
    )
    plates = np.array([halcon_pose_to_matrix(p) for p in check_halcon_poses(cam_H_cal_poses, "cam_H_cal_poses")])
    diagnostics = input_pose_diagnostics(robot_poses, plates, rotation_tolerance, translation_tolerance, robot)
    return [d.message for d in diagnostics if d.code in HALCON_CODES]
