"""Recognising the layout of a folder without a manifest, and building the equivalent manifest in memory.

Layouts: Robot Cal Tools, ViSP's hand-eye tutorials and apps, Tabb and Ahmad Yousef, MoveIt calibration,
handeye_calib_camodocal, ETH's hand_eye_calibration. Nothing is written into the folder (it may be read-only).

Recognition reads only the folder's files, never its name: what the files of a layout do not say (the setup
where the layout serves both, a square size, a tag id, which of two intrinsics files, a published reference, a
start guess that depends on the target's frame) must come from a manifest, and a folder that lacks such a fact
raises an InputError naming it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from graphcal.datasets import readers
from graphcal.errors import InputError

__all__ = ["recognise"]

_SETUP = (
    "setup: whether the camera moves with the robot ('moving', eye-in-hand) or stands still ('stationary', eye-to-hand)"
)
_HOW = (
    "in a manifest: a graphcal.yaml in the folder, or load_dataset(folder, manifest=FILE) / "
    "graphcal calibrate DIR --manifest FILE (docs/datasets.md; the manifests of the published sets in "
    "../shared/data are in the repository's examples/datasets/)"
)


def recognise(folder: Any) -> dict:
    """The manifest of a folder without one, when its layout is one graphcal knows and its files say everything.

    Layouts: Robot Cal Tools (``cal_data.yaml``, ``target.yaml``, ``camera_intr*.yaml``, ``pose_guesses.yaml``);
    ViSP hand-eye tutorials/apps (``pose_fPe_*.yaml`` or ``*_pose_rPe_*.yaml`` with images and a camera XML, or
    with ``pose_cPo_*.yaml``); Tabb and Ahmad Yousef (``cali.txt``, ``robot_cali.txt``); MoveIt calibration
    (``pose_samples.json``); handeye_calib_camodocal (``TransformPairsInput.yml``); ETH hand_eye_calibration
    (two CSV streams). The folder's name plays no part.

    Parameters
    ----------
    folder : str or os.PathLike

    Returns
    -------
    dict
        The manifest (not yet checked), with a note naming the layout.

    Raises
    ------
    InputError
        An empty folder, a layout graphcal does not recognise, or a recognised layout whose files do not say
        everything a calibration needs: the message names each missing fact (as its manifest key) and how to
        give it (a graphcal.yaml in the folder, or ``manifest=`` / ``--manifest``).
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError("folder", f"{root} is not a folder")
    names = {p.name for p in root.iterdir()}
    if not names:
        raise InputError("folder", f"{root} is empty: no manifest (graphcal.yaml), images or pose files")
    if "cal_data.yaml" in names and "target.yaml" in names:
        layout, (m, missing) = "Robot Cal Tools", _recognise_rct(root, names)
    elif any(_VISP_ROBOT.match(n) for n in names):
        layout, (m, missing) = "ViSP hand-eye", _recognise_visp(root, names)
    elif {"cali.txt", "robot_cali.txt"} <= names:
        layout, (m, missing) = "Tabb and Ahmad Yousef", _recognise_tabb()
    elif "pose_samples.json" in names:
        layout, (m, missing) = "MoveIt calibration", _recognise_moveit()
    elif "TransformPairsInput.yml" in names:
        layout, (m, missing) = "handeye_calib_camodocal", _recognise_camodocal()
    elif sum(n.endswith(".csv") for n in names) == 2:
        layout, (m, missing) = "ETH hand_eye_calibration", _recognise_ethz(root, names)
    else:
        raise InputError(
            "folder",
            f"{root} has no manifest (graphcal.yaml) and its files ({', '.join(sorted(names)[:8])}"
            f"{', ...' if len(names) > 8 else ''}) are not a layout graphcal recognises; write a graphcal.yaml "
            "naming the setup, robot poses, camera, target and images (docs/datasets.md)",
        )
    if missing:
        raise InputError(
            "folder",
            f"{root} has the layout of {layout} files but no manifest (graphcal.yaml), and its files do not say "
            + "; ".join(f"({k + 1}) {text}" for k, text in enumerate(missing))
            + f"; give {'it' if len(missing) == 1 else 'them'} {_HOW}",
        )
    m.setdefault("name", root.name)
    m["notes"] = [f"recognised layout: {m.pop('_layout')} (no graphcal.yaml in the folder)"] + m.get("notes", [])
    return m


_VISP_ROBOT = re.compile(r"^(?:(.*_))?pose_[fr]Pe_(\d+)\.yaml$")


def _visp_target(root: Path, names: set) -> tuple[dict | None, list[str]]:
    """The plate of ViSP's pattern note (chessboard-data.txt, apriltag-data.txt), or what it does not say."""
    notes = [n for n in ("chessboard-data.txt", "apriltag-data.txt") if n in names]
    if not notes:
        return None, [
            "target: the calibration plate (there is no chessboard-data.txt or apriltag-data.txt), e.g. "
            "{kind: chessboard, cols: 9, rows: 6, square: 0.025, unit: m} (inner corners)"
        ]
    info = readers.read_visp_pattern_text(root / notes[0])
    if info["kind"] == "apriltag":
        return None, [
            f"target.id: the AprilTag's id ({notes[0]} gives only its family {info['family']} and size "
            f"{info['size']:g} m): target: {{kind: apriltag, family: {info['family']}, id: ..., size: "
            f"{info['size']:g}, unit: m}}"
        ]
    return {"kind": "chessboard", "cols": info["cols"], "rows": info["rows"], "square": info["square"], "unit": "m"}, []


def _recognise_visp(root: Path, names: set) -> tuple[dict, list[str]]:
    robot = sorted((n for n in names if _VISP_ROBOT.match(n)), key=lambda n: int(_VISP_ROBOT.match(n).group(2)))
    prefix = _VISP_ROBOT.match(robot[0]).group(1) or ""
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
    if not has_images and all(f"{prefix}pose_cPo_{i}.yaml" in names for i in indices):
        m["target_poses"] = {
            "format": "visp_pose_vector",
            "files": f"{prefix}pose_cPo_{{i}}.yaml",
            "unit": "m",
            "transform": "cam_H_target",
        }
        if frame == "rPe":  # ViSP's apps write rPe + cPo for both setups
            return m, [_SETUP]
        # fPe + cPo are the input of ViSP's tutorial-hand-eye-calibration, which computes eMc: eye-in-hand.
        m["setup"] = "moving"
        m["notes"] = ["setup 'moving': ViSP's tutorial-hand-eye-calibration (fPe + cPo pairs) is eye-in-hand"]
        return m, []
    if not has_images:
        raise InputError("folder", f"{root}: ViSP robot poses without images ({prefix}image-N.png) or cPo poses")
    missing = [_SETUP]  # ViSP's image layouts serve both setups
    m["images"] = f"{prefix}image-{{i}}.png"
    xml = [n for n in sorted(names) if n.endswith(".xml") and "camera" in n]
    if xml:
        m["camera"] = {"format": "visp_xml", "file": xml[0]}
    else:
        missing.append("camera: the intrinsics (there is no camera XML file), e.g. {format: visp_xml, file: ...}")
    target, unsaid = _visp_target(root, names)
    if target is not None:
        m["target"] = target
    return m, missing + unsaid


def _rct_camera(names: set) -> tuple[dict | None, list[str]]:
    files = [n for n in ("camera_intr.yaml", "camera_intr_calibrated.yaml") if n in names]
    if len(files) == 1:
        return {"format": "rct_intrinsics", "file": files[0]}, []
    if files:
        return None, [
            "camera.file: which intrinsics file to use, camera_intr.yaml or camera_intr_calibrated.yaml (both are "
            "in the folder): camera: {format: rct_intrinsics, file: ...}"
        ]
    return None, ["camera: the intrinsics (there is no camera_intr.yaml or camera_intr_calibrated.yaml)"]


def _rct_target(root: Path) -> tuple[dict, list[str]]:
    tf = readers.read_rct_target(root / "target.yaml")
    kind = str(tf["type"])
    if "ModifiedCircleGrid" in kind:
        target = {
            "kind": "modified_circle_grid",
            "rows": tf.get("rows"),
            "cols": tf.get("cols"),
            "spacing": tf.get("spacing"),
            "unit": "m",
        }
        return target, [
            "target.diameter and target.big_dot_diameter: the sizes of the grid's dots and of its big origin dot "
            "(target.yaml gives only rows, cols and spacing)"
        ]
    if "Charuco" in kind:
        target = {
            "kind": "charuco",
            "squares_x": tf.get("cols"),
            "squares_y": tf.get("rows"),
            "square": tf.get("chessboard_dim"),
            "marker": tf.get("aruco_marker_dim"),
            "dictionary": tf.get("dictionary", 10),
            "unit": "m",
        }
        return target, []
    raise InputError(
        "folder", f"{root}: RCT target finder {kind!r} is not supported; write a graphcal.yaml with a target"
    )


def _recognise_rct(root: Path, names: set) -> tuple[dict, list[str]]:
    m: dict = {"_layout": "Robot Cal Tools (cal_data.yaml, poses as xyz + quaternion xyzw = base <- wrist)"}
    missing: list[str] = []
    guesses = readers.read_rct_pose_guesses(root / "pose_guesses.yaml") if "pose_guesses.yaml" in names else {}
    # RCT's guesses name the unknowns of its problem: a wrist <- camera guess means a camera on the wrist.
    if "wrist_to_camera_guess" in guesses:
        m["setup"] = "moving"
    elif "base_to_camera_guess" in guesses:
        m["setup"] = "stationary"
    else:
        missing.append(_SETUP)
    m["pairs"] = {"format": "rct_cal_data", "file": "cal_data.yaml"}
    m["robot_poses"] = {"format": "rct_yaml", "unit": "m", "transform": "base_H_tool"}
    camera, unsaid = _rct_camera(names)
    missing += unsaid
    if camera is not None:
        m["camera"] = camera
    m["target"], unsaid = _rct_target(root)
    missing += unsaid
    # The camera guesses do not depend on the target's frame; the target guesses do, so only a manifest gives them.
    start = {}
    for key, name in (("wrist_to_camera_guess", "tool_H_cam"), ("base_to_camera_guess", "base_H_cam")):
        if key in guesses:
            start[name] = {"format": "rct_pose_guesses", "file": "pose_guesses.yaml", "key": key}
    if start:
        m["start"] = start
    return m, missing


def _recognise_tabb() -> tuple[dict, list[str]]:
    m = {
        "_layout": "Tabb and Ahmad Yousef robot-world hand-eye (cali.txt: cam <- target; robot_cali.txt: gripper <- "
        "base; mm)",
        "setup": "moving",
        "robot_poses": {"format": "tabb_4x4", "file": "robot_cali.txt", "unit": "mm", "transform": "tool_H_base"},
        "target_poses": {"format": "tabb_cali", "file": "cali.txt", "unit": "mm", "transform": "cam_H_target"},
        "notes": ["setup 'moving': Tabb's camera rides on the gripper (A X = Z B with B = gripper <- base)"],
    }
    return m, []


def _recognise_moveit() -> tuple[dict, list[str]]:
    m = {
        "_layout": "MoveIt calibration pose samples ([eef_wrt_world, obj_wrt_sensor] 4x4 JSON, m)",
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
    return m, [_SETUP]  # MoveIt calibration serves both setups; the samples do not say which


def _recognise_camodocal() -> tuple[dict, list[str]]:
    m = {
        "_layout": "handeye_calib_camodocal (OpenCV YAML T1_i = base <- ee, T2_i = camera <- marker, m)",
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
    return m, [_SETUP]  # camodocal solves A X = X B for either setup


def _recognise_ethz(root: Path, names: set) -> tuple[dict, list[str]]:
    csvs = sorted(n for n in names if n.endswith(".csv"))
    robot = [n for n in csvs if "base_link" in n or "hand" in n]
    target = [n for n in csvs if n not in robot]
    if len(robot) != 1 or len(target) != 1:
        raise InputError("folder", f"{root}: two CSV streams, but which is the robot's ({csvs})? Write a graphcal.yaml")
    m = {
        "_layout": "ETH hand_eye_calibration time series (CSV t, x, y, z, qx, qy, qz, qw; B_H = base <- hand, W_E = "
        "target <- camera)",
        # ETH's hand_eye_calibration calibrates an eye (camera) on a hand: the camera moves with the robot.
        "setup": "moving",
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
    return m, []
