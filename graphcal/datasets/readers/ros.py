"""Robot poses from ROS: YAML of geometry_msgs messages, and the text ``ros2 run tf2_ros tf2_echo`` prints.

ROS lengths are metres and quaternions are Hamilton, scalar last (``x, y, z, w``; REP 103, geometry_msgs).

- :func:`read_ros_pose_yaml`: a YAML list (or a ``---``-separated stream, as ``ros2 topic echo`` prints) of
  ``geometry_msgs/Pose`` (``position``, ``orientation``), ``PoseStamped`` (``header``, ``pose``), ``Transform``
  (``translation``, ``rotation``) or ``TransformStamped`` (``header.frame_id``, ``child_frame_id``, ``transform``);
  a ``tf2_msgs/TFMessage`` (``transforms: [...]``) contributes its transforms. A ``TransformStamped`` with
  ``header.frame_id: base_link`` and ``child_frame_id: tool0`` is **base_H_tool** (the child frame's pose in the
  parent frame: it maps child coordinates into the parent frame).
- :func:`read_tf2_echo`: ``tf2_echo SOURCE TARGET`` looks up ``lookupTransform(SOURCE, TARGET)`` and prints the
  pose of the TARGET frame in the SOURCE frame, ``SOURCE_H_TARGET`` (it maps TARGET coordinates into SOURCE):
  ``tf2_echo base_link tool0`` prints **base_H_tool**. Each block starts ``At time ...`` and holds
  ``- Translation: [x, y, z]`` and ``- Rotation: in Quaternion [x, y, z, w]`` (newer releases: ``in Quaternion
  (xyzw) [...]``); the RPY and matrix lines are not needed. tf2_echo prints 3 decimals (1 mm, 0.001 of a
  quaternion), which limits what a calibration from it can reach.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.readers._common import _read_text, _scale, decimal_text
from graphcal.errors import FileFormatError, InputError
from graphcal.io.yaml_text import parse_yaml
from graphcal.robot import from_position_quaternion

__all__ = ["read_ros_pose_yaml", "write_ros_pose_yaml", "read_tf2_echo", "format_tf2_echo"]

# Rounded quaternions: tf2_echo prints 3 decimals (|q| within ~1e-3 of 1); YAML full precision.
_ECHO_NORM_TOL = 5e-3
_YAML_NORM_TOL = 1e-3


def _quaternion_pose(
    p: Path, position: Sequence, xyzw: Sequence, scale: float, what: str, tol: float, line: int | None
) -> np.ndarray:
    q = np.asarray(xyzw, dtype=float)
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) <= tol:
        raise FileFormatError(p, f"{what}: the quaternion [x, y, z, w] = {q.tolist()} has norm {norm:.6g}, not 1", line)
    h = from_position_quaternion(np.asarray(position, dtype=float), q / norm, order="xyzw", unit="m")
    h[:3, 3] *= scale
    return h


# ============================================================================================ YAML messages
def _split_documents(text: str) -> list[tuple[int, str]]:
    """(first line, text) of each YAML document of a ``---``-separated stream (``ros2 topic echo``)."""
    docs, start, lines = [], 0, text.splitlines()
    for k, line in enumerate(lines + ["---"]):
        if line.strip() == "---":
            chunk = lines[start:k]
            if any(s.strip() and not s.strip().startswith("#") for s in chunk):
                docs.append((start + 1, "\n" * start + "\n".join(chunk)))  # line numbers kept
            start = k + 1
    return docs


def _xyz(p: Path, m: Any, keys: str, what: str, line: int) -> list[float]:
    if not isinstance(m, dict):
        raise FileFormatError(p, f"{what} must be a mapping with {', '.join(keys)}, got {m!r}", line)
    out = []
    for key in keys:
        v = m.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise FileFormatError(p, f"{what}.{key} must be a finite number, got {v!r}", line)
        out.append(float(v))
    return out


def _message(p: Path, msg: Any, what: str, line: int) -> tuple[list, list, tuple | None]:
    """(position, quaternion xyzw, (frame_id, child_frame_id) or None) of one message."""
    if not isinstance(msg, dict):
        raise FileFormatError(p, f"{what} must be a Pose or TransformStamped mapping, got {msg!r}", line)
    frames = None
    if "transform" in msg:  # TransformStamped
        header = msg.get("header") or {}
        frames = (
            str(header.get("frame_id", "")) if isinstance(header, dict) else "",
            str(msg.get("child_frame_id", "")),
        )
        msg = msg["transform"]
        what += ".transform"
    elif "pose" in msg:  # PoseStamped, PoseWithCovariance
        msg = msg["pose"]
        what += ".pose"
        if isinstance(msg, dict) and "pose" in msg:
            msg = msg["pose"]
            what += ".pose"
    if isinstance(msg, dict) and "translation" in msg:
        return (
            _xyz(p, msg["translation"], "xyz", f"{what}.translation", line),
            _xyz(p, msg.get("rotation"), "xyzw", f"{what}.rotation", line),
            frames,
        )
    if isinstance(msg, dict) and "position" in msg:
        return (
            _xyz(p, msg["position"], "xyz", f"{what}.position", line),
            _xyz(p, msg.get("orientation"), "xyzw", f"{what}.orientation", line),
            frames,
        )
    raise FileFormatError(
        p,
        f"{what} is neither a geometry_msgs Pose (position, orientation) nor a Transform(Stamped) (translation, "
        f"rotation): keys {sorted(msg) if isinstance(msg, dict) else msg!r}",
        line,
    )


def read_ros_pose_yaml(
    path: Any, *, unit: str = "m", frame_id: str | None = None, child_frame_id: str | None = None
) -> np.ndarray:
    """The poses of a YAML file of geometry_msgs Pose / PoseStamped / Transform / TransformStamped messages.

    Parameters
    ----------
    path : str or os.PathLike
    unit : {'m', 'mm'}
        The length unit (ROS: metres).
    frame_id, child_frame_id : str, optional
        Keep only the TransformStamped messages of this parent / child frame (a recorded ``/tf`` holds many).
        Without them, TransformStamped messages must all name one frame pair.

    Returns
    -------
    (N, 4, 4) float ndarray
        In file order, metres. For ``TransformStamped`` the pose of ``child_frame_id`` in ``header.frame_id``
        (parent_H_child); for ``Pose`` the pose as published (for a robot's tool pose: base_H_tool).

    Raises
    ------
    FileFormatError
        Naming the file and the line of the document: not YAML, a message without position/orientation or
        translation/rotation, a non-number, a quaternion whose norm is not 1, mixed frame pairs, nothing left.
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    found: list[tuple[np.ndarray, tuple | None, int]] = []
    for line, doc in _split_documents(text):
        data = parse_yaml(doc, p)
        items = data if isinstance(data, list) else [data]
        if isinstance(data, dict) and isinstance(data.get("transforms"), list):  # tf2_msgs/TFMessage
            items = data["transforms"]
        if isinstance(data, dict) and isinstance(data.get("poses"), list):  # PoseArray, nav_msgs/Path
            items = data["poses"]
        for msg in items:
            what = f"message {len(found) + 1}"
            pos, q, frames = _message(p, msg, what, line)
            found.append((_quaternion_pose(p, pos, q, scale, what, _YAML_NORM_TOL, line), frames, line))
    if frame_id is not None or child_frame_id is not None:
        found = [
            f
            for f in found
            if f[1] is not None
            and (frame_id is None or f[1][0] == frame_id)
            and (child_frame_id is None or f[1][1] == child_frame_id)
        ]
        if not found:
            raise FileFormatError(
                p, f"holds no TransformStamped from frame_id {frame_id!r} to child_frame_id {child_frame_id!r}"
            )
    pairs = sorted({f[1] for f in found if f[1] is not None})
    if len(pairs) > 1:
        raise FileFormatError(
            p,
            f"holds transforms of {len(pairs)} frame pairs ({', '.join(f'{a} -> {b}' for a, b in pairs[:5])}): "
            "say which one with frame_id and child_frame_id",
        )
    if not found:
        raise FileFormatError(p, "holds no poses (a YAML list of geometry_msgs Pose or TransformStamped)")
    return np.array([f[0] for f in found])


def write_ros_pose_yaml(
    path: Any,
    poses: Any,
    *,
    kind: str = "pose",
    frame_id: str = "base_link",
    child_frame_id: str = "tool0",
    overwrite: bool = False,
) -> Path:
    """Write poses (N, 4, 4, metres) as a YAML list of geometry_msgs ``Pose`` or ``TransformStamped``.

    ``kind='transform_stamped'`` names ``frame_id`` (parent) and ``child_frame_id``: each pose is
    parent_H_child (for robot poses base_H_tool). Numbers have 15 significant digits (``decimal_text``). An
    existing file is replaced only with ``overwrite``.
    """
    from graphcal.io.atomic import write_atomic
    from graphcal.pose import as_transform, rotation_to_quaternion_wxyz

    if kind not in ("pose", "transform_stamped"):
        raise InputError("kind", f"must be 'pose' or 'transform_stamped', got {kind!r}")
    hs = np.asarray(poses, dtype=float)
    if hs.ndim != 3 or hs.shape[1:] != (4, 4) or len(hs) == 0:
        raise InputError("poses", f"must be (N, 4, 4), got shape {hs.shape}")
    out = []
    for k, h in enumerate(hs):
        h = as_transform(h, f"poses[{k}]")
        w, x, y, z = (decimal_text(v) for v in rotation_to_quaternion_wxyz(h[:3, :3]))
        tx, ty, tz = (decimal_text(v) for v in h[:3, 3])
        if kind == "pose":
            out.append(f"- position: {{x: {tx}, y: {ty}, z: {tz}}}\n  orientation: {{x: {x}, y: {y}, z: {z}, w: {w}}}")
        else:
            out.append(
                f"- header: {{stamp: {{sec: {k}, nanosec: 0}}, frame_id: {frame_id}}}\n"
                f"  child_frame_id: {child_frame_id}\n"
                f"  transform:\n    translation: {{x: {tx}, y: {ty}, z: {tz}}}\n"
                f"    rotation: {{x: {x}, y: {y}, z: {z}, w: {w}}}"
            )
    return write_atomic(path, "\n".join(out) + "\n", overwrite=overwrite)


# ============================================================================================ tf2_echo
_NUMBERS = r"\[\s*([^\]]*)\]"
_TRANSLATION = re.compile(r"^\s*-?\s*Translation:\s*" + _NUMBERS)
_QUATERNION = re.compile(r"^\s*-?\s*Rotation:\s*in Quaternion\s*(?:\((\w+)\))?\s*" + _NUMBERS)
_AT_TIME = re.compile(r"^\s*At time\s+(\S+)")


def _bracket_numbers(p: Path, inner: str, n: int, what: str, line: int) -> list[float]:
    words = [w.strip() for w in inner.split(",")]
    try:
        vals = [float(w) for w in words]
    except ValueError:
        raise FileFormatError(p, f"{what} must be {n} numbers in [...], got [{inner}]", line) from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise FileFormatError(p, f"{what} must be {n} finite numbers, got [{inner}]", line)
    return vals


def read_tf2_echo(path: Any, *, unit: str = "m") -> np.ndarray:
    """The poses of saved ``tf2_echo SOURCE TARGET`` output (ROS 2 tf2_ros, or ROS 1 tf/tf2 tf_echo), one per block.

    Parameters
    ----------
    path : str or os.PathLike
    unit : {'m', 'mm'}
        The length unit (tf: metres).

    Returns
    -------
    (N, 4, 4) float ndarray
        ``SOURCE_H_TARGET`` per ``At time`` block, in file order, metres: the pose of the TARGET frame in the SOURCE
        frame (``tf2_echo base_link tool0`` gives base_H_tool). Log lines, "Waiting for transform" notes, RPY and
        matrix lines are skipped.

    Raises
    ------
    FileFormatError
        Naming the file and line: a block without its translation or quaternion, a quaternion printed in another
        order than xyzw, a quaternion whose norm is not 1 (within the rounding of 3 decimals), no block.
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    poses = []
    block: dict = {}

    def close(end_line: int) -> None:
        if not block:
            return
        if "t" not in block or "q" not in block:
            missing = "'- Translation: [...]'" if "t" not in block else "'- Rotation: in Quaternion [...]'"
            raise FileFormatError(p, f"the block starting here has no {missing} line", block["line"])
        poses.append(_quaternion_pose(p, block["t"], block["q"], scale, "quaternion", _ECHO_NORM_TOL, block["qline"]))

    for k, raw in enumerate(text.splitlines(), start=1):
        if _AT_TIME.match(raw):
            close(k)
            block = {"line": k}
            continue
        m = _TRANSLATION.match(raw)
        if m:
            if not block:
                block = {"line": k}
            if "t" in block:
                raise FileFormatError(p, "a second '- Translation' line without 'At time' between them", k)
            block["t"] = _bracket_numbers(p, m.group(1), 3, "Translation", k)
            continue
        m = _QUATERNION.match(raw)
        if m:
            if not block:
                block = {"line": k}
            order = (m.group(1) or "xyzw").lower()
            if order != "xyzw":
                raise FileFormatError(p, f"the quaternion is printed in order ({order}); tf2_echo prints xyzw", k)
            if "q" in block:
                raise FileFormatError(p, "a second '- Rotation: in Quaternion' line without 'At time' between them", k)
            block["q"] = _bracket_numbers(p, m.group(2), 4, "Quaternion [x, y, z, w]", k)
            block["qline"] = k
    close(len(text.splitlines()) + 1)
    if not poses:
        raise FileFormatError(p, "holds no tf2_echo block ('At time ...', '- Translation: [...]', '- Rotation: ...')")
    return np.array(poses)


def format_tf2_echo(poses: Any, *, decimals: int = 3, stamps: Sequence[float] | None = None) -> str:
    """Text in the layout ``tf2_echo`` prints (Humble and later: quaternion, RPY and matrix lines), one block per pose.

    For tests and examples: ``decimals=3`` is what tf2_echo prints; more keep the poses exact. ``poses`` is
    (N, 4, 4) SOURCE_H_TARGET in metres.
    """
    from graphcal.pose import rotation_to_quaternion_wxyz
    from graphcal.robot import euler_angles

    hs = np.asarray(poses, dtype=float)
    if hs.ndim != 3 or hs.shape[1:] != (4, 4):
        raise InputError("poses", f"must be (N, 4, 4), got shape {hs.shape}")

    def fmt(v: Sequence[float]) -> str:
        return ", ".join(f"{float(x):.{decimals}f}" for x in v)

    out = []
    for k, h in enumerate(hs):
        w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
        rpy = euler_angles(h[:3, :3], axes="xyz", intrinsic=False, degrees=False)
        stamp = stamps[k] if stamps is not None else float(k)
        out.append(f"At time {stamp:.9f}")
        out.append(f"- Translation: [{fmt(h[:3, 3])}]")
        out.append(f"- Rotation: in Quaternion [{fmt([x, y, z, w])}]")
        out.append(f"- Rotation: in RPY (radian) [{fmt(rpy)}]")
        out.append(f"- Rotation: in RPY (degree) [{fmt(np.degrees(rpy))}]")
        out.append("- Matrix:")
        out.extend(" " + " ".join(f"{v:{decimals + 4}.{decimals}f}" for v in row) for row in h)
    return "\n".join(out) + "\n"
