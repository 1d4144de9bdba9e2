"""Readers for the pose, camera and target files of third-party hand-eye data sets.

Every reader returns translations in METRES and rigid transforms as (4, 4) float arrays named by their frames
(``a_H_b`` maps b coordinates into a: ``p_a = a_H_b @ p_b``). Where a format does not fix its length unit the
reader takes a REQUIRED ``unit`` ('m' or 'mm'); where it does (ViSP's vpPoseVector and RCT's YAML are metres by
definition) the reader says so. Malformed input raises :class:`graphcal.errors.FileFormatError` naming the file
and, where known, the 1-based line.

Which transform a file holds is the data set's business, not the format's: the readers return what the file
stores, and say in their docstrings what the files of the known data sets mean (docs/datasets.md has the
table).

Formats
-------
- ViSP ``vpPoseVector`` YAML (theta-u): :func:`read_visp_pose_vector`
- ViSP camera XML (``vpXmlParserCamera``): :func:`read_visp_camera_xml`
- RCT pose YAML (xyz + quaternion, scalar last): :func:`read_rct_pose`; guesses: :func:`read_rct_pose_guesses`;
  intrinsics: :func:`read_rct_intrinsics`; target finder: :func:`read_rct_target`; image/pose list:
  :func:`read_rct_cal_data`
- JSON nested 4 x 4 lists (MoveIt calibration): :func:`read_json_matrices`
- OpenCV FileStorage YAML/XML ``!!opencv-matrix`` nodes (camodocal): :func:`read_opencv_matrices`
- Tabb and Ahmad Yousef's text files (mm): :func:`read_tabb_camera_poses`, :func:`read_tabb_robot_poses`
- CSV time series ``t, x, y, z, q...`` (ETH hand_eye_calibration): :func:`read_pose_csv`
- Robot-controller poses (one pose, or a table: UR, KUKA, FANUC, Yaskawa, ABB, generic Euler):
  :func:`read_controller_poses`; writer :func:`write_controller_table`
- ROS: YAML of geometry_msgs Pose / TransformStamped :func:`read_ros_pose_yaml`, saved ``tf2_echo`` text
  :func:`read_tf2_echo`
- Plain-text pattern descriptions of ViSP's apps (``chessboard-data.txt``, ``apriltag-data.txt``):
  :func:`read_visp_pattern_text`
"""

from typing import TYPE_CHECKING

from graphcal._lazy import lazy_names

# Each reader's module imported on first use (PEP 562): a data set loads only the readers of its own formats
# (docs/architecture.md, "Imports follow the work").
_LAZY = {
    **dict.fromkeys(("orthonormalise", "theta_u_to_matrix"), "graphcal.datasets.readers._common"),
    **dict.fromkeys(
        ("CONTROLLER_FORMATS", "EulerConvention", "read_controller_poses", "write_controller_table"),
        "graphcal.datasets.readers.controllers",
    ),
    **dict.fromkeys(
        ("opencv_transforms", "read_json_matrices", "read_opencv_matrices"), "graphcal.datasets.readers.matrices"
    ),
    **dict.fromkeys(("HeaderContradiction", "read_pose_csv"), "graphcal.datasets.readers.pose_csv"),
    **dict.fromkeys(
        ("read_rct_cal_data", "read_rct_intrinsics", "read_rct_pose", "read_rct_pose_guesses", "read_rct_target"),
        "graphcal.datasets.readers.rct",
    ),
    **dict.fromkeys(("read_ros_pose_yaml", "read_tf2_echo", "write_ros_pose_yaml"), "graphcal.datasets.readers.ros"),
    **dict.fromkeys(("read_tabb_camera_poses", "read_tabb_robot_poses"), "graphcal.datasets.readers.tabb"),
    **dict.fromkeys(
        ("read_visp_camera_xml", "read_visp_pattern_text", "read_visp_pose_vector"), "graphcal.datasets.readers.visp"
    ),
}

if TYPE_CHECKING:
    from graphcal.datasets.readers._common import orthonormalise, theta_u_to_matrix
    from graphcal.datasets.readers.controllers import (
        CONTROLLER_FORMATS,
        EulerConvention,
        read_controller_poses,
        write_controller_table,
    )
    from graphcal.datasets.readers.matrices import opencv_transforms, read_json_matrices, read_opencv_matrices
    from graphcal.datasets.readers.pose_csv import HeaderContradiction, read_pose_csv
    from graphcal.datasets.readers.rct import (
        read_rct_cal_data,
        read_rct_intrinsics,
        read_rct_pose,
        read_rct_pose_guesses,
        read_rct_target,
    )
    from graphcal.datasets.readers.ros import read_ros_pose_yaml, read_tf2_echo, write_ros_pose_yaml
    from graphcal.datasets.readers.tabb import read_tabb_camera_poses, read_tabb_robot_poses
    from graphcal.datasets.readers.visp import read_visp_camera_xml, read_visp_pattern_text, read_visp_pose_vector

__getattr__, __dir__ = lazy_names("graphcal.datasets.readers", globals(), _LAZY)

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
    "HeaderContradiction",
    "CONTROLLER_FORMATS",
    "EulerConvention",
    "read_controller_poses",
    "write_controller_table",
    "read_ros_pose_yaml",
    "write_ros_pose_yaml",
    "read_tf2_echo",
    "orthonormalise",
    "theta_u_to_matrix",
]
