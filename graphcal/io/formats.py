"""Compatibility module: the third-party readers moved to :mod:`graphcal.datasets.readers` (re-exported here)."""

import warnings

from graphcal.datasets.readers import (
    opencv_transforms,
    orthonormalise,
    read_json_matrices,
    read_opencv_matrices,
    read_pose_csv,
    read_rct_cal_data,
    read_rct_intrinsics,
    read_rct_pose,
    read_rct_pose_guesses,
    read_rct_target,
    read_tabb_camera_poses,
    read_tabb_robot_poses,
    read_visp_camera_xml,
    read_visp_pattern_text,
    read_visp_pose_vector,
    theta_u_to_matrix,
)

__all__ = [
    "read_visp_pose_vector",
    "read_visp_camera_xml",
    "read_visp_pattern_text",
    "read_rct_pose",
    "read_rct_pose_guesses",
    "read_rct_intrinsics",
    "read_rct_target",
    "read_rct_cal_data",
    "read_json_matrices",
    "read_opencv_matrices",
    "opencv_transforms",
    "read_tabb_camera_poses",
    "read_tabb_robot_poses",
    "read_pose_csv",
    "orthonormalise",
    "theta_u_to_matrix",
]

warnings.warn(
    "graphcal.io.formats moved to graphcal.datasets.readers: import from graphcal.datasets.readers (this alias goes "
    "in the next release)",
    DeprecationWarning,
    stacklevel=2,
)
