"""Robot Cal Tools' files: pose YAML (xyz + quaternion, scalar last), pose guesses, intrinsics, target finder,
the image/pose list ``cal_data.yaml``.

Units: metres (RCT's convention). RCT names a transform ``a_to_b`` for the pose of b in a: graphcal's ``a_H_b``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.readers._common import _key_line, _load_yaml, _number, _read_text
from graphcal.errors import FileFormatError, InputError
from graphcal.robot import from_position_quaternion

__all__ = ["read_rct_pose", "read_rct_pose_guesses", "read_rct_intrinsics", "read_rct_target", "read_rct_cal_data"]


_RCT_POSE_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")


def _rct_pose_from_mapping(p: Path, d: Any, what: str, text: str = "") -> np.ndarray:
    if not isinstance(d, dict):
        raise FileFormatError(p, f"{what} must be a mapping with keys x, y, z, qx, qy, qz, qw")
    missing = [k for k in _RCT_POSE_KEYS if k not in d]
    if missing:
        raise FileFormatError(p, f"{what} misses {', '.join(missing)} (needs x, y, z, qx, qy, qz, qw)")
    vals = {k: _number(p, d[k], f"{what} {k}", _key_line(text, k) if text else None) for k in _RCT_POSE_KEYS}
    try:
        return from_position_quaternion(
            [vals["x"], vals["y"], vals["z"]], [vals["qx"], vals["qy"], vals["qz"], vals["qw"]], order="xyzw", unit="m"
        )
    except InputError as exc:
        raise FileFormatError(p, f"{what}: {exc}") from None


def read_rct_pose(path: Any) -> np.ndarray:
    """A Robot Cal Tools pose YAML (``x, y, z, qx, qy, qz, qw``, keys in any order) as a (4, 4) transform.

    Units: metres (RCT's convention). The quaternion is Hamilton, unit, scalar LAST (RCT builds
    ``Translation3d(x, y, z) * Quaterniond(qw, qx, qy, qz)``). Frames: RCT's ``poses/N.yaml`` hold the wrist
    (tool0) in the robot base, **base_H_tool**.

    Raises
    ------
    FileFormatError
        Not YAML, a missing key, a non-number, a quaternion whose norm is not 1 (to 1e-3).
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    return _rct_pose_from_mapping(p, data, "the pose", text)


def read_rct_pose_guesses(path: Any) -> dict:
    """RCT's ``pose_guesses.yaml``: named poses in the RCT pose layout, as (4, 4) transforms (metres).

    RCT names a transform ``a_to_b`` for the pose of b in a, i.e. graphcal's ``a_H_b``:
    ``wrist_to_camera_guess`` is tool_H_cam, ``base_to_target_guess`` base_H_target, ``base_to_camera_guess``
    base_H_cam, ``wrist_to_target_guess`` tool_H_target.

    Returns
    -------
    dict of str to (4, 4) float ndarray
        By the file's key.
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    if not isinstance(data, dict) or not data:
        raise FileFormatError(p, "must map guess names to poses (x, y, z, qx, qy, qz, qw)")
    return {str(k): _rct_pose_from_mapping(p, v, f"guess {k!r}", "") for k, v in data.items()}


def read_rct_intrinsics(path: Any) -> np.ndarray:
    """RCT's camera intrinsics YAML (``intrinsics: {fx, fy, cx, cy}``, pixels) as the 3 x 3 matrix K.

    RCT's pinhole model has no distortion (RCT assumes undistorted images) and the file no image size.
    """
    p, data = _load_yaml(path)
    _, text = _read_text(p)
    intr = data.get("intrinsics", data) if isinstance(data, dict) else None
    if not isinstance(intr, dict):
        raise FileFormatError(p, "must hold 'intrinsics:' with fx, fy, cx, cy")
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in intr]
    if missing:
        raise FileFormatError(p, f"intrinsics miss {', '.join(missing)}")
    v = {k: _number(p, intr[k], k, _key_line(text, k)) for k in ("fx", "fy", "cx", "cy")}
    if v["fx"] <= 0 or v["fy"] <= 0:
        raise FileFormatError(p, f"fx and fy must be > 0, got {v['fx']}, {v['fy']}")
    return np.array([[v["fx"], 0.0, v["cx"]], [0.0, v["fy"], v["cy"]], [0.0, 0.0, 1.0]])


def read_rct_target(path: Any) -> dict:
    """RCT's ``target.yaml``: the target finder's parameters (``target_finder:`` mapping), lengths in metres.

    Returns
    -------
    dict
        The mapping with ``'type'`` (e.g. ``rct_ros_tools::ModifiedCircleGridTargetFinderPlugin`` with ``rows``,
        ``cols``, ``spacing`` between dot centres; ``...CharucoGridTargetFinderPlugin`` with ``rows``, ``cols``
        (squares), ``chessboard_dim``, ``aruco_marker_dim``, ``dictionary`` (OpenCV's enum value)).
    """
    p, data = _load_yaml(path)
    tf = data.get("target_finder", data) if isinstance(data, dict) else None
    if not isinstance(tf, dict) or "type" not in tf:
        raise FileFormatError(p, "must hold 'target_finder:' with a 'type'")
    return dict(tf)


def read_rct_cal_data(path: Any) -> list[tuple[str, str]]:
    """RCT's ``cal_data.yaml``: the list of ``{pose: ..., image: ...}`` pairs, paths relative to its folder.

    Returns
    -------
    list of (image path, pose path)
        In file order (the pairing order).
    """
    p, data = _load_yaml(path)
    if isinstance(data, dict) and "data" in data:  # industrial_calibration folds it under 'data:'
        data = data["data"]
    if not isinstance(data, list) or not data:
        raise FileFormatError(p, "must be a list of {pose: ..., image: ...} entries")
    out = []
    for k, item in enumerate(data):
        if (
            not isinstance(item, dict)
            or not isinstance(item.get("pose"), str)
            or not isinstance(item.get("image"), str)
        ):
            raise FileFormatError(p, f"entry {k} must have 'pose' and 'image' paths, got {item!r}")
        out.append((item["image"], item["pose"]))
    return out
