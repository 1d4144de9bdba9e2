"""Recognising the layout of a folder without a manifest, and building the equivalent manifest in memory.

Layouts: Robot Cal Tools, ViSP's hand-eye tutorials and apps, Tabb and Ahmad Yousef, MoveIt calibration,
handeye_calib_camodocal, ETH's hand_eye_calibration. Nothing is written into the folder (it may be read-only).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from graphcal.datasets import readers
from graphcal.errors import InputError

__all__ = ["recognise", "KNOWN_SETS"]


def recognise(folder: Any) -> dict:
    """The manifest of a folder without one, when its layout is one graphcal knows.

    Layouts: Robot Cal Tools (``cal_data.yaml``, ``target.yaml``, ``camera_intr*.yaml``, ``pose_guesses.yaml``);
    ViSP hand-eye tutorials/apps (``pose_fPe_*.yaml`` or ``*_pose_rPe_*.yaml`` with images and a camera XML, or
    with ``pose_cPo_*.yaml``); Tabb and Ahmad Yousef (``cali.txt``, ``robot_cali.txt``); MoveIt calibration
    (``pose_samples.json``); handeye_calib_camodocal (``TransformPairsInput.yml``); ETH hand_eye_calibration
    (two CSV streams). Facts the files do not hold (the setup where the layout is ambiguous, a square size
    given only in the data set's documentation) come from the folder's name, or from :data:`KNOWN_SETS` for
    the published sets in ``../shared/data`` (transcribed from their SOURCE.md).

    Raises
    ------
    InputError
        An empty folder, or a layout graphcal does not recognise (write a manifest, docs/datasets.md).
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError("folder", f"{root} is not a folder")
    names = {p.name for p in root.iterdir()}
    if not names:
        raise InputError("folder", f"{root} is empty: no manifest (graphcal.yaml), images or pose files")
    known = KNOWN_SETS.get(root.name, {})
    if "cal_data.yaml" in names and "target.yaml" in names:
        m = _recognise_rct(root, names, known)
    elif any(_VISP_ROBOT.match(n) for n in names):
        m = _recognise_visp(root, names, known)
    elif {"cali.txt", "robot_cali.txt"} <= names:
        m = _recognise_tabb(root, known)
    elif "pose_samples.json" in names:
        m = _recognise_moveit(root, known)
    elif "TransformPairsInput.yml" in names:
        m = _recognise_camodocal(root, names, known)
    elif sum(n.endswith(".csv") for n in names) == 2:
        m = _recognise_ethz(root, names, known)
    else:
        raise InputError(
            "folder",
            f"{root} has no manifest (graphcal.yaml) and its files ({', '.join(sorted(names)[:8])}"
            f"{', ...' if len(names) > 8 else ''}) are not a layout graphcal recognises; write a graphcal.yaml "
            "naming the setup, robot poses, camera, target and images (docs/datasets.md)",
        )
    m.setdefault("name", root.name)
    if "reference" in known:
        m["reference"] = known["reference"]
    m["notes"] = (
        [f"recognised layout: {m.pop('_layout')} (no graphcal.yaml in the folder)"]
        + m.get("notes", [])
        + known.get("notes", [])
    )
    return m


def _setup_from_name(root: Path, known: dict, layout: str) -> str:
    if "setup" in known:
        return known["setup"]
    low = root.name.lower().replace("-", "_")
    if "eye_to_hand" in low or "static_camera" in low or "stationary" in low:
        return "stationary"
    if "eye_in_hand" in low or "on_wrist" in low or "moving" in low:
        return "moving"
    raise InputError(
        "folder",
        f"{root}: a {layout} folder does not say whether the camera moves with the robot (eye-in-hand) or stands "
        "still (eye-to-hand); write a graphcal.yaml with 'setup: moving' or 'setup: stationary' (docs/datasets.md)",
    )


_VISP_ROBOT = re.compile(r"^(?:(.*_))?pose_[fr]Pe_(\d+)\.yaml$")


def _recognise_visp(root: Path, names: set, known: dict) -> dict:
    robot = sorted((n for n in names if _VISP_ROBOT.match(n)), key=lambda n: int(_VISP_ROBOT.match(n).group(2)))
    mm = _VISP_ROBOT.match(robot[0])
    prefix = mm.group(1) or ""
    frame = "fPe" if "fPe" in robot[0] else "rPe"
    indices = [int(_VISP_ROBOT.match(n).group(2)) for n in robot if (_VISP_ROBOT.match(n).group(1) or "") == prefix]
    m: dict = {
        "_layout": "ViSP hand-eye calibration (vpPoseVector YAML: fMe/rMe = base <- tool)",
        "indices": indices,
        "robot_poses": {
            "format": "visp_pose_vector",
            "files": f"{prefix}pose_{frame}_{{i}}.yaml",
            "unit": "m",
            "transform": "base_H_tool",
        },
    }
    images = [f"{prefix}image-{i}.png" for i in indices]
    has_images = any(n in names for n in images)
    cpo = [f"{prefix}pose_cPo_{i}.yaml" for i in indices]
    if not has_images and all(n in names for n in cpo):
        try:
            m["setup"] = _setup_from_name(root, known, "ViSP pose-pair")
        except InputError:
            m["setup"] = "moving"
            m["notes"] = ["setup 'moving': ViSP's tutorial-hand-eye-calibration (fPe + cPo pairs) is eye-in-hand"]
        m["target_poses"] = {
            "format": "visp_pose_vector",
            "files": f"{prefix}pose_cPo_{{i}}.yaml",
            "unit": "m",
            "transform": "cam_H_target",
        }
        return m
    if not has_images:
        raise InputError("folder", f"{root}: ViSP robot poses without images ({prefix}image-N.png) or cPo poses")
    m["setup"] = _setup_from_name(root, known, "ViSP")
    m["images"] = f"{prefix}image-{{i}}.png"
    xml = [n for n in sorted(names) if n.endswith(".xml") and "camera" in n]
    if not xml:
        raise InputError("folder", f"{root}: ViSP images without a camera XML file")
    m["camera"] = known.get("camera", {"format": "visp_xml", "file": xml[0]})
    if "target" in known:
        m["target"] = dict(known["target"])
    else:
        notes = [n for n in ("chessboard-data.txt", "apriltag-data.txt") if n in names]
        if not notes:
            raise InputError(
                "folder",
                f"{root}: the target is not described (no chessboard-data.txt or apriltag-data.txt); write a "
                "graphcal.yaml with a target",
            )
        info = readers.read_visp_pattern_text(root / notes[0])
        if info["kind"] == "apriltag":
            raise InputError(
                "folder",
                f"{root}: {notes[0]} does not give the tag id; write a graphcal.yaml with target: "
                f"{{kind: apriltag, family: 36h11, id: ..., size: {info['size']}, unit: m}}",
            )
        m["target"] = {
            "kind": "chessboard",
            "cols": info["cols"],
            "rows": info["rows"],
            "square": info["square"],
            "unit": "m",
        }
    return m


def _recognise_rct(root: Path, names: set, known: dict) -> dict:
    m: dict = {"_layout": "Robot Cal Tools (cal_data.yaml, poses as xyz + quaternion xyzw = base <- wrist)"}
    guesses = readers.read_rct_pose_guesses(root / "pose_guesses.yaml") if "pose_guesses.yaml" in names else {}
    if "setup" in known:
        m["setup"] = known["setup"]
    elif "wrist_to_camera_guess" in guesses:
        m["setup"] = "moving"
    elif "base_to_camera_guess" in guesses:
        m["setup"] = "stationary"
    else:
        m["setup"] = _setup_from_name(root, known, "Robot Cal Tools")
    m["pairs"] = {"format": "rct_cal_data", "file": "cal_data.yaml"}
    m["robot_poses"] = {"format": "rct_yaml", "unit": "m", "transform": "base_H_tool"}
    if "camera" in known:
        m["camera"] = dict(known["camera"])
    else:
        cam = "camera_intr_calibrated.yaml" if "camera_intr_calibrated.yaml" in names else "camera_intr.yaml"
        m["camera"] = {"format": "rct_intrinsics", "file": cam}
    tf = readers.read_rct_target(root / "target.yaml")
    kind = str(tf["type"])
    if "ModifiedCircleGrid" in kind:
        extra = known.get("target", {})
        m["target"] = {
            "kind": "modified_circle_grid",
            "rows": tf.get("rows"),
            "cols": tf.get("cols"),
            "spacing": tf.get("spacing"),
            "diameter": extra.get("diameter", 0.010),
            "big_dot_diameter": extra.get("big_dot_diameter", 0.020),
            "unit": "m",
        }
    elif "Charuco" in kind:
        m["target"] = {
            "kind": "charuco",
            "squares_x": tf.get("cols"),
            "squares_y": tf.get("rows"),
            "square": tf.get("chessboard_dim"),
            "marker": tf.get("aruco_marker_dim"),
            "dictionary": tf.get("dictionary", 10),
            "unit": "m",
        }
    else:
        raise InputError(
            "folder", f"{root}: RCT target finder {kind!r} is not supported; write a graphcal.yaml with a target"
        )
    start = {}
    # The camera guesses do not depend on the target frame; the target guesses do (see notes).
    for key, name in (("wrist_to_camera_guess", "tool_H_cam"), ("base_to_camera_guess", "base_H_cam")):
        if key in guesses:
            start[name] = {"format": "rct_pose_guesses", "file": "pose_guesses.yaml", "key": key}
    for key, name in known.get("target_guesses", {}).items():
        start[name] = {"format": "rct_pose_guesses", "file": "pose_guesses.yaml", "key": key}
    if start:
        m["start"] = start
    return m


def _recognise_tabb(root: Path, known: dict) -> dict:
    return {
        "_layout": "Tabb and Ahmad Yousef robot-world hand-eye (cali.txt: cam <- target; robot_cali.txt: gripper <- "
        "base; mm)",
        "setup": known.get("setup", "moving"),
        "robot_poses": {"format": "tabb_4x4", "file": "robot_cali.txt", "unit": "mm", "transform": "tool_H_base"},
        "target_poses": {"format": "tabb_cali", "file": "cali.txt", "unit": "mm", "transform": "cam_H_target"},
        "notes": ["setup 'moving': Tabb's camera rides on the gripper (A X = Z B with B = gripper <- base)"],
    }


def _recognise_moveit(root: Path, known: dict) -> dict:
    return {
        "_layout": "MoveIt calibration pose samples ([eef_wrt_world, obj_wrt_sensor] 4x4 JSON, m)",
        "setup": _setup_from_name(root, known, "MoveIt calibration"),
        "robot_poses": {
            "format": "json_4x4",
            "file": "pose_samples.json",
            "select": 0,
            "unit": "m",
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "json_4x4",
            "file": "pose_samples.json",
            "select": 1,
            "unit": "m",
            "transform": "cam_H_target",
        },
    }


def _recognise_camodocal(root: Path, names: set, known: dict) -> dict:
    m = {
        "_layout": "handeye_calib_camodocal (OpenCV YAML T1_i = base <- ee, T2_i = camera <- marker, m)",
        "setup": _setup_from_name(root, known, "camodocal"),
        "robot_poses": {
            "format": "opencv_yaml",
            "file": "TransformPairsInput.yml",
            "matrix": "T1_{i}",
            "unit": "m",
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "opencv_yaml",
            "file": "TransformPairsInput.yml",
            "matrix": "T2_{i}",
            "unit": "m",
            "transform": "cam_H_target",
        },
    }
    return m


def _recognise_ethz(root: Path, names: set, known: dict) -> dict:
    csvs = sorted(n for n in names if n.endswith(".csv"))
    robot = [n for n in csvs if "base_link" in n or "hand" in n]
    target = [n for n in csvs if n not in robot]
    if len(robot) != 1 or len(target) != 1:
        raise InputError("folder", f"{root}: two CSV streams, but which is the robot's ({csvs})? Write a graphcal.yaml")
    return {
        "_layout": "ETH hand_eye_calibration time series (CSV t, x, y, z, qx, qy, qz, qw; B_H = base <- hand, W_E = "
        "target <- camera)",
        "setup": known.get("setup", "moving"),
        "robot_poses": {
            "format": "csv_position_quaternion",
            "file": robot[0],
            "unit": "m",
            "quaternion_order": "xyzw",
            "time_column": True,
            "transform": "base_H_tool",
        },
        "target_poses": {
            "format": "csv_position_quaternion",
            "file": target[0],
            "unit": "m",
            "quaternion_order": "xyzw",
            "time_column": True,
            "transform": "target_H_cam",
        },
    }


def _matrix(rows) -> dict:
    return {"matrix": rows, "unit": "m"}


#: Facts about the published data sets in ../shared/data that their files do not hold, transcribed from each
#: SOURCE.md (folder name -> manifest entries). Only used when a folder has no graphcal.yaml.
KNOWN_SETS: dict = {
    "visp_tutorial_eye_in_hand_2022": {
        "setup": "moving",
        "target": {"kind": "chessboard", "cols": 9, "rows": 6, "square": 0.0262, "unit": "m"},
        "reference": {
            "tool_H_cam": _matrix(
                [
                    [0.9997661247, -0.02056658567, 0.006686659472, -0.03609519439],
                    [0.02054910044, 0.9997852711, 0.002673221616, -0.05872368236],
                    [-0.006740202695, -0.002535191578, 0.9999740709, 0.03030957892],
                    [0, 0, 0, 1],
                ]
            ),
            "source": "ViSP tutorial-calibration-extrinsic.dox (commit b678d104), eMc computed by ViSP (pose-chain "
            "error)",
        },
        "notes": ["target: 9 x 6 inner corners, 0.0262 m squares (the tutorial text; no pattern file ships)"],
    },
    "visp_tutorial_poses_2018": {
        "setup": "moving",
        "reference": {
            "tool_H_cam": _matrix(
                [
                    [-0.005742676471, -0.9978489581, -0.06530297456, 0.05345567035],
                    [0.9993569641, -0.003415469108, -0.03569303616, -0.009516983454],
                    [0.03539321866, -0.06546595596, 0.9972269194, -0.04510223842],
                    [0, 0, 0, 1],
                ]
            ),
            "source": "ViSP tutorial-calibration-extrinsic.dox (commit 88ecd2e7), eMc of tutorial-hand-eye-calibration",
        },
    },
    "visp_franka_eye_in_hand_2025": {"setup": "moving"},
    "visp_franka_eye_to_hand_2025": {
        "setup": "stationary",
        "target": {"kind": "apriltag", "family": "36h11", "id": 10, "size": 0.048, "unit": "m"},
        "notes": [
            "camera: RealSense factory intrinsics of franka_camera.xml (no distortion); the tutorial's run used "
            "ViSP-calibrated ones with distortion (px 601.067, py 602.419, u0 321.392, v0 236.803, kud 0.0566370; "
            "SOURCE.md), not in the folder"
        ],
    },
    "rct_test_set_10x10_eye_in_hand": {
        "setup": "moving",
        "camera": {"format": "rct_intrinsics", "file": "camera_intr.yaml"},
        "target": {"diameter": 0.010, "big_dot_diameter": 0.020},
        "target_guesses": {"base_to_target_guess": "base_H_cal"},
        "notes": [
            "camera: the nominal intrinsics (camera_intr.yaml), as RCT's examples and the successor's unit test use",
            "target: dots 10 mm, big dot 20 mm (the printed sheet); frame as RCT's, so base_to_target_guess applies",
        ],
    },
    "rct_test_set_charuco_static_camera": {
        "setup": "stationary",
        "camera": {"format": "rct_intrinsics", "file": "camera_intr_calibrated.yaml"},
        "notes": [
            "camera: camera_intr_calibrated.yaml, as RCT's examples use",
            "images/2.png shows only 4 ChArUco corners: it is reported and left out",
            "wrist_to_target_guess is not used: RCT's ChArUco frame (older OpenCV) may differ from graphcal's",
        ],
    },
    "tabb_rwhe_dataset1": {"setup": "moving"},
    "moveit_calibration_eye_to_hand_poses": {"setup": "stationary"},
    "camodocal_example_eye_to_hand": {
        "setup": "stationary",
        "notes": [
            "T2 is camera_link <- ar_marker_0 (a ROS camera link, not necessarily the optical frame)",
            "CalibratedTransform.yml (camodocal's output) is not loaded as a reference: SOURCE.md keeps this set's "
            "reference outside the project",
        ],
    },
    "ethz_robot_arm_real_timeseries": {"setup": "moving"},
}
