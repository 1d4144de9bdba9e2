"""A calibrated result's poses as the files other tools read: ROS 2, easy_handeye2, MoveIt Calibration, OpenCV,
HALCON.

Every file holds the calibrated camera pose in the direction its consumer expects. A tf transform from parent to
child is the child's pose in the parent: ``p_parent = parent_H_child @ p_child``. So the moving camera (eye-in-hand)
is published as the child of the tool frame with ``tool_H_cam`` (the inverse of the calibrated ``cam_H_tool``), the
stationary camera as the child of the base frame with ``base_H_cam`` (the inverse of ``cam_H_base``). Lengths are
metres, quaternions unit and in ROS's order ``x y z w`` with ``w >= 0``. docs/exports.md says which file is for which
consumer and where each format is taken from.

==================  =================================  ==========================================================
format              file                               consumer
==================  =================================  ==========================================================
``ros2-static``     ``static_transform_publisher.sh``  ``ros2 run tf2_ros static_transform_publisher`` (flags)
``ros2-launch``     ``camera_tf.launch.py``            ``ros2 launch`` (launch_ros Node of tf2_ros)
``easy-handeye2``   ``graphcal_handeye.calib``         easy_handeye2 ``publish.launch.py name:=graphcal_handeye``
``moveit``          ``moveit_camera_pose.launch``      ROS 1 ``roslaunch``, MoveIt Calibration's saved layout
``opencv``          ``opencv.yaml``                    ``cv2.FileStorage``: every pose 4 x 4, rvec and tvec
``halcon``          ``<pose name>.dat``                HALCON ``read_pose`` (type 0, metres and degrees)
==================  =================================  ==========================================================
"""

from __future__ import annotations

import math
import os
import shlex
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graphcal.errors import InputError
from graphcal.io.atomic import OutputExistsError, write_atomic
from graphcal.io.frame_names import FrameNames
from graphcal.io.pose_files import write_halcon_pose_file
from graphcal.pose import invert, matrix_to_halcon_pose, rotation_to_quaternion_wxyz

__all__ = [
    "EXPORT_FORMATS",
    "TEXT_FORMATS",
    "EASY_HANDEYE2_NAME",
    "ExportPoses",
    "export_files",
    "export_texts",
    "write_exports",
    "static_transform_arguments",
    "rotation_vector",
    "urdf_rpy",
]

#: Per format, the file it writes (HALCON: one file per pose, named by the pose).
EXPORT_FORMATS = {
    "ros2-static": "static_transform_publisher.sh",
    "ros2-launch": "camera_tf.launch.py",
    "easy-handeye2": "graphcal_handeye.calib",
    "moveit": "moveit_camera_pose.launch",
    "opencv": "opencv.yaml",
    "halcon": "<pose name>.dat",
}
#: The formats that are one text file each (HALCON's pose files are written by graphcal.io.pose_files).
TEXT_FORMATS = ("ros2-static", "ros2-launch", "easy-handeye2", "moveit", "opencv")
#: The calibration's name for easy_handeye2 (its file stem: ``publish.launch.py name:=graphcal_handeye``).
EASY_HANDEYE2_NAME = "graphcal_handeye"
_CAMERA_POSE = {"moving": ("cam_H_tool", "tool_H_cam"), "stationary": ("cam_H_base", "base_H_cam")}
_SETUP_WORDS = {"moving": "EYE-IN-HAND (moving camera)", "stationary": "EYE-TO-HAND (stationary camera)"}


def _number(value: float) -> str:
    """The shortest decimal that reads back as the same double (Python's repr; no precision is lost)."""
    value = float(value)
    if not math.isfinite(value):
        raise InputError("pose", f"holds a non-finite number {value!r}")
    return repr(value + 0.0)  # + 0.0: no '-0.0'


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """(3,) axis times angle (radians, angle in [0, pi]) of a (3, 3) rotation: what ``cv2.Rodrigues`` gives."""
    w, x, y, z = rotation_to_quaternion_wxyz(rotation)
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-300:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (angle / s)


@dataclass(frozen=True)
class ExportPoses:
    """What the exports are made of: the result's poses by name and the frame names.

    Attributes
    ----------
    setup : {'moving', 'stationary'}
    poses : dict of str to (4, 4) float
        Every pose result.json names (both calibrated poses, then the camera's own pose), metres. ``cam_H_tool``
        maps tool coordinates into the camera frame.
    frames : FrameNames
    verdict : dict or None
        result.json's verdict (status, exit_code, meaning); the files say when it is not 'calibrated'.
    version : str
        The graphcal that made the result (named in the files).
    camera_files : tuple of str
        When the calibration refined the camera: the results folder's files that hold the refined camera, with
        which alone the poses hold (the files say so); empty when the camera was held.
    """

    setup: str
    poses: dict
    frames: FrameNames = field(default_factory=FrameNames)
    verdict: dict | None = None
    version: str = ""
    camera_files: tuple = ()

    @classmethod
    def from_result(cls, result, frames: FrameNames, verdict: Mapping | None = None) -> ExportPoses:
        """From a :class:`graphcal.Result` (the camera's own pose computed as result.json computes it)."""
        from graphcal._version import __version__

        poses = {name: np.asarray(result.poses[name], dtype=float) for name in result.unknown_names}
        poses[result.derived_name] = invert(result.poses[result.unknown_names[0]])
        cameras: tuple = ()
        if result.refined_intrinsics is not None:  # (graphcal.camera_changes.refined_camera: result.camera)
            from graphcal.io.camera_exports import exact_camera_files

            cameras = exact_camera_files(result.camera)
        return cls(result.setup, poses, frames, None if verdict is None else dict(verdict), __version__, cameras)

    @classmethod
    def from_result_file(cls, saved, frames: FrameNames) -> ExportPoses:
        """From a result read back (:class:`graphcal.io.results.ResultFile`)."""
        poses = dict(saved.poses)
        if saved.document.get("derived"):
            poses.update(saved.derived)
        else:  # (every result.json graphcal wrote has it; a hand-made one may not)
            poses[_CAMERA_POSE[saved.setup][1]] = invert(poses[_CAMERA_POSE[saved.setup][0]])
        version = str((saved.document.get("versions") or {}).get("graphcal", ""))
        refined = saved.document.get("refined_camera") or {}
        cameras = tuple(f["file"] for f in refined.get("files", []) if f.get("written") and f.get("exact"))
        return cls(saved.setup, poses, frames, saved.verdict, version, cameras)

    @property
    def camera_pose_name(self) -> str:
        """``tool_H_cam`` (moving camera) or ``base_H_cam``: the camera's pose in its parent frame."""
        return _CAMERA_POSE[self.setup][1]

    @property
    def parent_H_camera(self) -> np.ndarray:
        """(4, 4) the camera's pose in its parent frame (tool or base), metres: the tf transform parent -> camera."""
        name, derived = _CAMERA_POSE[self.setup]
        if derived in self.poses:
            return np.asarray(self.poses[derived], dtype=float)
        return invert(self.poses[name])

    @property
    def parent_frame(self) -> str:
        return self.frames.parent(self.setup)

    def header(self) -> list[str]:
        """Comment lines every text file starts with (without a comment sign)."""
        parent, child = self.parent_frame, self.frames.camera
        lines = [
            f"Hand-eye calibration by graphcal {self.version}: {_SETUP_WORDS[self.setup]}.",
            f"Transform {parent} -> {child} is {self.camera_pose_name}, the camera's pose in the {parent} frame "
            f"(p_{parent} = {self.camera_pose_name} @ p_camera); metres, quaternion x y z w.",
        ]
        return lines + self.notes()

    def notes(self) -> list[str]:
        """The comment lines every file with comments carries (without a comment sign): :meth:`warning`, and
        :meth:`camera_note`."""
        return self.warning() + self.camera_note()

    def camera_note(self) -> list[str]:
        """When the camera was refined: that the poses hold with the refined camera only (a ROS user who keeps the
        old camera_info gets a wrong transform); none when the camera was held."""
        if not self.camera_files:
            return []
        return [
            "The calibration refined the camera: this transform holds with the refined camera only ("
            + " or ".join(self.camera_files)
            + ", beside result.json), not with the camera file it started from; give the camera's driver "
            "(camera_info) that camera too."
        ]

    def warning(self) -> list[str]:
        """The comment line of an untrusted result's files (without a comment sign); none for a trusted one."""
        verdict = self.verdict or {}
        if verdict.get("status") in (None, "calibrated"):
            return []
        return [
            f"WARNING: graphcal's verdict on this result is {verdict.get('status')!r}: "
            f"{verdict.get('meaning', '')}. Do not use it before the errors in result.json are fixed."
        ]


def static_transform_arguments(exp: ExportPoses) -> list[str]:
    """The arguments of ROS 2 ``static_transform_publisher`` (tf2_ros flag syntax) for the camera transform.

    The transform is the camera's pose in its parent frame, ``tool_H_cam`` (moving camera) or ``base_H_cam``
    (stationary): ``--x --y --z`` its translation in metres, ``--qx --qy --qz --qw`` its unit quaternion (scalar
    last, ``qw >= 0``), ``--frame-id`` the parent (tool or base frame), ``--child-frame-id`` the camera frame.
    """
    h = exp.parent_H_camera
    w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
    values = {"--x": h[0, 3], "--y": h[1, 3], "--z": h[2, 3], "--qx": x, "--qy": y, "--qz": z, "--qw": w}
    args: list[str] = []
    for flag, value in values.items():
        args += [flag, _number(value)]
    return args + ["--frame-id", exp.parent_frame, "--child-frame-id", exp.frames.camera]


def _ros2_static(exp: ExportPoses) -> str:
    command = ["ros2", "run", "tf2_ros", "static_transform_publisher"] + static_transform_arguments(exp)
    lines = ["#!/bin/sh"] + [f"# {line}" for line in exp.header()]
    return "\n".join(lines + ["exec " + " ".join(shlex.quote(a) for a in command)]) + "\n"


def _ros2_launch(exp: ExportPoses) -> str:
    args = static_transform_arguments(exp)
    pairs = "".join(f"                    {args[i]!r}, {args[i + 1]!r},\n" for i in range(0, len(args), 2))
    head = "".join(f"# {line}\n" for line in exp.header())
    return (
        f'"""Static transform publisher of the camera pose from graphcal hand-eye calibration."""\n'
        f"# {_SETUP_WORDS[exp.setup]}: {exp.parent_frame} -> {exp.frames.camera}\n{head}"
        "from launch import LaunchDescription\n"
        "from launch_ros.actions import Node\n\n\n"
        "def generate_launch_description() -> LaunchDescription:\n"
        "    return LaunchDescription(\n"
        "        [\n"
        "            Node(\n"
        '                package="tf2_ros",\n'
        '                executable="static_transform_publisher",\n'
        '                name="graphcal_camera_tf",\n'
        '                output="log",\n'
        f"                arguments=[\n{pairs}"
        "                ],\n"
        "            ),\n"
        "        ]\n"
        "    )\n"
    )


def _yaml_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def _easy_handeye2(exp: ExportPoses) -> str:
    h = exp.parent_H_camera
    w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
    f = exp.frames
    parameters = {
        "name": EASY_HANDEYE2_NAME,
        "calibration_type": "eye_in_hand" if exp.setup == "moving" else "eye_on_base",
        "robot_base_frame": f.base,
        "robot_effector_frame": f.tool,
        "tracking_base_frame": f.camera,
        "tracking_marker_frame": f.target,
    }
    lines = [f"# {line}" for line in exp.header()]
    lines.append(f"# Copy to ~/.ros2/easy_handeye2/calibrations/ and run publish.launch.py name:={EASY_HANDEYE2_NAME}")
    lines.append("parameters:")
    lines += [f"  {key}: {_yaml_string(value)}" for key, value in parameters.items()]
    lines += ["  freehand_robot_movement: true", "  move_group_namespace: '/'", "  move_group: 'manipulator'"]
    lines += ["transform:", "  translation:"]
    lines += [f"    {axis}: {_number(v)}" for axis, v in zip("xyz", h[:3, 3])]
    lines += ["  rotation:"] + [f"    {k}: {_number(v)}" for k, v in zip("xyzw", (x, y, z, w))]
    return "\n".join(lines) + "\n"


def urdf_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw (radians) of a (3, 3) rotation: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:  # pitch +-90 deg: roll and yaw share one axis; put it all in yaw
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def _xml_comment(text: str) -> str:
    return "  <!-- " + text.replace("--", "- -") + " -->"


def _moveit(exp: ExportPoses) -> str:
    h = exp.parent_H_camera
    w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
    t = " ".join(_number(v) for v in h[:3, 3])
    rpy = " ".join(_number(v) for v in urdf_rpy(h[:3, :3]))
    args = f"{t}   {' '.join(_number(v) for v in (x, y, z, w))} {exp.parent_frame} {exp.frames.camera}"
    lines = ["<launch>"] + [_xml_comment(line) for line in exp.header()]
    lines.append(
        _xml_comment(f'URDF origin of the same transform: xyz="{t}" rpy="{rpy}" (R = Rz(yaw) Ry(pitch) Rx(roll))')
    )
    lines.append('  <node pkg="tf2_ros" type="static_transform_publisher" name="camera_link_broadcaster"')
    lines.append(f'      args="{args}" />')
    return "\n".join(lines + ["</launch>"]) + "\n"


def _opencv_matrix(name: str, m: np.ndarray) -> list[str]:
    rows, cols = m.shape
    data = ", ".join(_number(v) for v in m.reshape(-1))
    return [f"{name}: !!opencv-matrix", f"   rows: {rows}", f"   cols: {cols}", "   dt: d", f"   data: [ {data} ]"]


def _opencv(exp: ExportPoses) -> str:
    lines = ["%YAML:1.0", "---"] + [f"# {line}" for line in exp.header()]
    lines.append("# Per pose a_H_b: the 4 x 4 matrix (p_a = a_H_b @ p_b), a_H_b_rvec (Rodrigues, rad), a_H_b_tvec (m).")
    lines.append(f'setup: "{exp.setup}"')
    for key, name in exp.frames.as_dict().items():
        lines.append(f'{key}_frame: "{name}"')
    for name, h in exp.poses.items():
        h = np.asarray(h, dtype=float)
        lines += _opencv_matrix(name, h)
        lines += _opencv_matrix(f"{name}_rvec", rotation_vector(h[:3, :3]).reshape(3, 1))
        lines += _opencv_matrix(f"{name}_tvec", h[:3, 3].reshape(3, 1))
    return "\n".join(lines) + "\n"


_WRITERS = {
    "ros2-static": _ros2_static,
    "ros2-launch": _ros2_launch,
    "easy-handeye2": _easy_handeye2,
    "moveit": _moveit,
    "opencv": _opencv,
}


def _check_formats(formats: Iterable[str]) -> list[str]:
    chosen: list[str] = []
    for f in formats:
        if f == "all":
            chosen += [g for g in EXPORT_FORMATS if g not in chosen]
        elif f not in EXPORT_FORMATS:
            raise InputError("--format", f"{f!r} is not an export format ({', '.join(EXPORT_FORMATS)}, all)")
        elif f not in chosen:
            chosen.append(f)
    if not chosen:
        raise InputError("--format", f"names no format ({', '.join(EXPORT_FORMATS)}, all)")
    return chosen


def export_texts(exp: ExportPoses, formats: Sequence[str] = TEXT_FORMATS) -> dict[str, str]:
    """The text files of ``formats`` (not 'halcon'), by file name: what :func:`write_exports` writes."""
    return {EXPORT_FORMATS[f]: _WRITERS[f](exp) for f in _check_formats(formats) if f != "halcon"}


def export_files(exp: ExportPoses, formats: Sequence[str]) -> list[str]:
    """The file names ``formats`` write for these poses, in writing order."""
    names: list[str] = []
    for f in _check_formats(formats):
        names += [f"{name}.dat" for name in exp.poses] if f == "halcon" else [EXPORT_FORMATS[f]]
    return names


def write_exports(
    folder: Path, exp: ExportPoses, formats: Sequence[str] = TEXT_FORMATS, *, force: bool = False
) -> list[str]:
    """Write the exports of ``formats`` into ``folder`` (an existing folder); returns the file names written.

    Every target is checked before any is written: without ``force`` an existing file (or symbolic link) is never
    replaced, and nothing is written (:class:`graphcal.io.atomic.OutputExistsError` names the files in the way).
    Each file is written atomically (:func:`graphcal.io.atomic.write_atomic`).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("--out", f"{folder} is not a folder")
    names = export_files(exp, formats)
    if not force:
        taken = [n for n in names if os.path.lexists(folder / n)]
        if taken:
            raise OutputExistsError(
                folder,
                f"already holds {', '.join(taken)}; pass --force to replace {'it' if len(taken) == 1 else 'them'}, "
                "or choose another --out",
            )
    texts = export_texts(exp, formats)
    for name in names:
        if name in texts:
            # mode 0o666 less the umask, as every file graphcal writes: the .sh runs as `sh FILE`
            write_atomic(folder / name, texts[name], overwrite=force, parameter="--out")
        else:  # a HALCON pose file: type 0, metres and degrees
            pose = exp.poses[name.removesuffix(".dat")]
            write_halcon_pose_file(matrix_to_halcon_pose(pose, 0), folder / name, overwrite=force, notes=exp.notes())
    return names
