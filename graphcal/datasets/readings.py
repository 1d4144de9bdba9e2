"""A data set's inputs in the chain test's words: the manifest's keys, and its robot poses read the other ways.

:func:`graphcal.mistakes.diagnose` re-reads the loaded robot poses itself where a mistake shows in the matrices
(their direction, the setup, a length unit, the pairing). A rotation convention needs the numbers as the files hold
them; :func:`alternative_readings` gives those readings of a data set's pose files:

* HALCON pose files (``halcon_pose``): the three rotation values in radians rather than degrees (offered only
  when every value lies within +-2 pi); the other Euler order (HALCON's ``gba`` <-> ``abg``, type 0 <-> 2); the
  three values in reverse order, in either Euler order (KUKA's A, B, C written as HALCON's type 0 is the last).
* Controller tables (``kuka``, ``fanuc``, ``yaskawa``): the three angles in the other order (KUKA's A, B, C for
  FANUC's W, P, R and back), and radians for degrees (only when every angle lies within +-2 pi); ``abb``: the
  quaternion scalar last; ``ur``: roll, pitch, yaw (the teach pendant's) for the rotation vector; ``euler``:
  intrinsic for extrinsic and back, and the other Tait-Bryan axis orders (``xyz`` ... ``zyx``), each intrinsic and
  extrinsic (KUKA's A, B, C read as ``axes: xyz, intrinsic: true`` close as ``zyx``).
* CSV quaternions (``csv_position_quaternion``): the other ``quaternion_order``. A quaternion's components are
  recovered exactly from its matrix, so this one needs no second read of the file. Stream data sets test the
  target stream's too (:func:`target_quaternion_order_reading`, :mod:`graphcal.datasets.stream_mistakes`).

:func:`manifest_keys` says which keys the messages name (``target.square`` or ``target.mark_dist``, ``pairs`` or
``indices``) and what the manifest declares now. Lengths in metres, angles in degrees where HALCON files hold them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from graphcal.datasets.keys import ManifestPlace
from graphcal.datasets.pairing import pairing
from graphcal.datasets.pose_formats import default_unit
from graphcal.errors import GraphcalError
from graphcal.explanations import ManifestKeys, Reading
from graphcal.pose import PoseType, invert, pose_params_to_matrix, quaternion_wxyz_to_rotation
from graphcal.robot import UNITS
from graphcal.transforms import rotation_to_quaternion_wxyz

__all__ = [
    "alternative_readings",
    "manifest_keys",
    "halcon_readings",
    "quaternion_order_reading",
    "target_quaternion_order_reading",
    "controller_readings",
]

_FILES_KEY = "robot_poses.files"


def manifest_keys(dataset) -> ManifestKeys:
    """The keys of ``dataset``'s manifest that the chain test's messages name, and what they declare now."""
    m = dataset.manifest if isinstance(dataset.manifest, dict) else {}
    rp = m.get("robot_poses") or {}
    tp = m.get("target_poses")
    if "pairs" in m:
        pairing_key = "pairs"
    elif "indices" in m:
        pairing_key = "the pairing (indices, images, robot_poses.files)"
    else:
        pairing_key = "the pairing (images, robot_poses.files)"
    keys = ManifestKeys(
        transform=str(rp.get("transform", "base_H_tool")),
        robot_unit=rp.get("unit", default_unit(str(rp.get("format")))),
        pairing=pairing_key,
    )
    if isinstance(tp, dict):
        return replace(keys, pose_pairs=True, target_transform=tp.get("transform"), target_unit=tp.get("unit"))
    return _with_plate(keys, m.get("target"), dataset.target)


def _with_plate(keys: ManifestKeys, spec, target) -> ManifestKeys:
    """The plate's length key: its file when a file gives the lengths, else its first length key with its value."""
    if not isinstance(spec, dict):
        return keys
    if spec.get("file") is not None:
        return replace(keys, plate_key=f"target.file ({spec['file']}: its lengths)")
    lengths = getattr(type(target), "manifest_lengths", ())
    if not lengths or spec.get(lengths[0]) is None:
        return keys
    value = spec[lengths[0]]
    length = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    return replace(keys, plate_key=f"target.{lengths[0]}", plate_length=length, plate_unit=spec.get("unit"))


def alternative_readings(dataset) -> tuple[Reading, ...]:
    """The robot poses of ``dataset`` (every data-set image, in pairing order) read under the other rotation
    conventions its pose format allows (module docstring); empty for the other formats.

    A file that cannot be read again (it changed since loading) gives no readings: the test goes on without them.
    """
    m = dataset.manifest if isinstance(dataset.manifest, dict) else {}
    rp = m.get("robot_poses") or {}
    transform = rp.get("transform", "base_H_tool")
    if rp.get("format") == "csv_position_quaternion" and rp.get("quaternion_order") in ("wxyz", "xyzw"):
        return (quaternion_order_reading(dataset.base_H_tool, rp["quaternion_order"], transform),)
    if rp.get("format") in _CONTROLLERS:
        try:
            rows, unit, euler = _controller_rows(m, rp, dataset.folder)
        except (GraphcalError, OSError):
            return ()
        if len(rows) != len(dataset.base_H_tool):
            return ()
        return tuple(controller_readings(rows, rp["format"], unit, transform, euler))
    if rp.get("format") == "halcon_pose" and rp.get("unit") in UNITS:
        try:
            values = _halcon_values(m, dataset.folder)
        except (GraphcalError, OSError):
            return ()
        if values is None or len(values) != len(dataset.base_H_tool):
            return ()
        return tuple(halcon_readings(values, rp["unit"], transform))
    return ()


_CONTROLLERS = ("kuka", "fanuc", "yaskawa", "abb", "ur", "euler")
_FORMAT_KEY = "robot_poses.format"
_ROW_NAMES = {
    "kuka": "KUKA's X Y Z A B C (R = Rz(A) Ry(B) Rx(C))",
    "fanuc": "FANUC's X Y Z W P R (R = Rz(R) Ry(P) Rx(W))",
    "yaskawa": "Yaskawa's X Y Z Rx Ry Rz (R = Rz(Rz) Ry(Ry) Rx(Rx))",
}


def _controller_rows(m: dict, rp: dict, root):
    """(rows as the files hold them (M, 6 or 7), unit, Euler convention or None) of a controller-format entry."""
    from graphcal.datasets.pose_formats import euler_convention
    from graphcal.datasets.readers.controllers import read_controller_rows

    f = rp["format"]
    unit = rp.get("unit", default_unit(f))
    euler = euler_convention(rp, ManifestPlace(None), "robot_poses.") if f == "euler" else None
    if "file" in rp:
        return read_controller_rows(root / rp["file"], f, unit=unit, euler=euler), unit, euler
    _, files, _ = pairing(m, root, ManifestPlace(None))
    rows = [read_controller_rows(root / name, f, unit=unit, euler=euler) for name in files or []]
    if not rows or any(len(r) != 1 for r in rows):
        raise GraphcalError("not one row per file")
    return np.concatenate(rows), unit, euler


def controller_readings(rows, fmt: str, unit: str, transform: str = "base_H_tool", euler=None) -> list[Reading]:
    """A controller table's rows read the other ways (module docstring).

    Parameters
    ----------
    rows : (M, 6) or (M, 7) float
        The numbers as the file holds them, in the format's column order.
    fmt : {'kuka', 'fanuc', 'yaskawa', 'abb', 'ur', 'euler'}
    unit : {'m', 'mm'}
        The lengths' unit (``robot_poses.unit`` or the controller's default).
    transform : {'base_H_tool', 'tool_H_base'}
    euler : EulerConvention, required for ``euler``

    Returns
    -------
    list of Reading
        Their ``base_H_tool`` in metres.
    """
    from graphcal.datasets.readers.controllers import EulerConvention, controller_matrix

    rows = np.asarray(rows, dtype=float)

    def poses(f: str, values: np.ndarray, conv=None) -> np.ndarray:
        hs = [controller_matrix(f, v, unit=unit, euler=conv) for v in values]
        return np.array([invert(h) if transform == "tool_H_base" else h for h in hs])

    out = []
    if fmt in _ROW_NAMES:
        other = "fanuc" if fmt == "kuka" else "kuka"
        reverse = rows.copy()
        reverse[:, 3:6] = rows[:, 3:6][:, ::-1]
        out.append(Reading(
            "euler-order", _FORMAT_KEY,
            f"the rows look like {_ROW_NAMES[other]}, the three angles in the other order, not {_ROW_NAMES[fmt]}",
            f"set robot_poses.format: {other}", poses(fmt, reverse),
        ))  # fmt: skip
        if np.all(np.abs(rows[:, 3:6]) <= 2 * math.pi + 1e-6):
            degrees = rows.copy()
            degrees[:, 3:6] = np.degrees(rows[:, 3:6])
            out.append(Reading(
                "angles-radians", _FORMAT_KEY,
                f"the angles look like radians (format {fmt} reads degrees)",
                "write them in degrees, or read them as format: euler with degrees: false", poses(fmt, degrees),
            ))  # fmt: skip
    elif fmt == "abb":
        scalar_last = rows[:, [0, 1, 2, 6, 3, 4, 5]]  # q1..q4 written as x, y, z, w
        out.append(Reading(
            "quaternion-order", _FORMAT_KEY,
            "the quaternions look like x y z w (scalar last), not ABB's q1..q4 = w x y z",
            "put the columns in the order x y z qw qx qy qz, or name them in a header line (x,y,z,qx,qy,qz,qw)",
            poses("abb", scalar_last),
        ))  # fmt: skip
    elif fmt == "ur":
        out.append(Reading(
            "euler-order", _FORMAT_KEY,
            "the rows look like roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll), as the teach pendant shows them), "
            "not the rotation vector of p[...]",
            "export the TCP pose as p[...] / actual_TCP_pose, or read the rows as format: euler, axes: xyz, "
            "intrinsic: false, degrees: false",
            poses("euler", rows, EulerConvention("xyz", False, False)),
        ))  # fmt: skip
    elif fmt == "euler" and euler is not None:
        flipped = EulerConvention(euler.axes, not euler.intrinsic, euler.degrees)
        kind = "intrinsic (about the turned axes)" if flipped.intrinsic else "extrinsic (about the fixed axes)"
        out.append(Reading(
            "euler-order", "robot_poses.intrinsic", f"the angles look like {kind} turns",
            f"set robot_poses.intrinsic: {'true' if flipped.intrinsic else 'false'}", poses("euler", rows, flipped),
        ))  # fmt: skip
        out += _other_euler_axes(rows, euler, lambda conv: poses("euler", rows, conv))
    return out


# The Tait-Bryan axis orders a controller's Euler angles use (KUKA's A, B, C are axes: zyx, intrinsic: true).
_TAIT_BRYAN = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def _other_euler_axes(rows, euler, poses) -> list[Reading]:
    """The ``euler`` format's rows under the other Tait-Bryan axis orders, each intrinsic and extrinsic (the
    declared axes with the other ``intrinsic`` are the reading before this)."""
    from graphcal.datasets.readers.controllers import EulerConvention

    out = []
    for axes in _TAIT_BRYAN:
        if axes == euler.axes:
            continue
        for intrinsic in (True, False):
            conv = EulerConvention(axes, intrinsic, euler.degrees)
            flag = "true" if intrinsic else "false"
            out.append(Reading(
                "euler-order", "robot_poses.axes",
                f"the angles look like another Euler order: axes {axes}, intrinsic {flag} (read as axes "
                f"{euler.axes}, intrinsic {'true' if euler.intrinsic else 'false'})",
                f"set robot_poses.axes: {axes} and robot_poses.intrinsic: {flag}", poses(conv),
            ))  # fmt: skip
    return out


def _halcon_values(m: dict, root) -> np.ndarray | None:
    """(M, 7) the HALCON pose files' values as stored (translation in the manifest's unit, angles in degrees)."""
    from graphcal.io.pose_files import read_halcon_pose_file

    _, files, _ = pairing(m, root, ManifestPlace(None))
    if files is None:
        return None
    return np.array([read_halcon_pose_file(root / name) for name in files], dtype=float)


def halcon_readings(values, unit: str, transform: str = "base_H_tool") -> list[Reading]:
    """The HALCON pose files' values read the other ways (module docstring).

    Parameters
    ----------
    values : (M, 7) float
        ``[Tx, Ty, Tz, R1, R2, R3, Type]`` per file, as stored.
    unit : {'m', 'mm'}
        The translations' unit (``robot_poses.unit``).
    transform : {'base_H_tool', 'tool_H_base'}
        What the files hold (``robot_poses.transform``).

    Returns
    -------
    list of Reading
        Their ``base_H_tool`` in metres.
    """
    values = np.asarray(values, dtype=float)
    codes = {int(c) for c in values[:, 6]}
    if len(codes) != 1:
        return []
    pose_type = PoseType.from_code(codes.pop())
    if pose_type.order_of_rotation == "rodriguez":
        return []
    swapped = PoseType(pose_type.order_of_transform, "abg" if pose_type.order_of_rotation == "gba" else "gba",
                       pose_type.view_of_transform)  # fmt: skip
    declared = _product(pose_type.order_of_rotation, False)
    out = []
    r = values[:, 3:6]
    if np.all(np.abs(r) <= 2 * math.pi + 1e-6):
        out.append(Reading(
            "angles-radians", _FILES_KEY,
            "the rotation values in the HALCON pose files look like radians (HALCON pose files hold degrees)",
            "write them in degrees (times 180 / pi)",
            _poses(values, np.degrees(r), pose_type, unit, transform),
        ))  # fmt: skip
    out.append(Reading(
        "euler-order", _FILES_KEY,
        f"the rotation values look like R = {_product(swapped.order_of_rotation, False)} (HALCON pose type "
        f"{swapped.code}), not the files' type {pose_type.code} (R = {declared})",
        f"write type {swapped.code} in the files' f line",
        _poses(values, r, swapped, unit, transform),
    ))  # fmt: skip
    for kind in (pose_type, swapped):
        out.append(Reading(
            "euler-order", _FILES_KEY,
            f"the rotation values look like R = {_product(kind.order_of_rotation, True)}, not the files' type "
            f"{pose_type.code} (R = {declared}): the three values in reverse order"
            + (" (a KUKA A, B, C?)" if kind.order_of_rotation == "abg" else ""),
            f"write them as type {kind.code} with r1 and r3 swapped" + (
                " (graphcal convert --kuka X Y Z A B C --write FILE.dat writes such a file)"
                if kind.order_of_rotation == "abg" else ""),
            _poses(values, r[:, ::-1], kind, unit, transform),
        ))  # fmt: skip
    return out


def quaternion_order_reading(base_H_tool, declared: str, transform: str = "base_H_tool") -> Reading:
    """The robot poses as if their quaternions' four numbers were in the other order than ``declared``.

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        The robot poses as loaded (metres).
    declared : {'wxyz', 'xyzw'}
        The manifest's ``quaternion_order``.
    transform : {'base_H_tool', 'tool_H_base'}
        What the file holds (the quaternions are the file's, before any inversion).
    """
    other = "wxyz" if declared == "xyzw" else "xyzw"
    return Reading(
        "quaternion-order", "robot_poses.quaternion_order",
        f"the robot poses' quaternions look like {other} ({_SCALAR[other]}), not {declared}",
        f"set robot_poses.quaternion_order: {other}", _reordered(base_H_tool, declared, transform == "tool_H_base"),
    )  # fmt: skip


def target_quaternion_order_reading(base_H_tool, cam_H_target, declared: str, transform: str = "cam_H_target"):
    """The measured target poses as if their quaternions' four numbers were in the other order than ``declared``
    (the robot poses as given).

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        The robot poses paired with them (metres).
    cam_H_target : (M, 4, 4) float
        The target poses as loaded (metres).
    declared : {'wxyz', 'xyzw'}
        The manifest's ``target_poses.quaternion_order``.
    transform : {'cam_H_target', 'target_H_cam'}
        What the file holds (``target_poses.transform``).
    """
    other = "wxyz" if declared == "xyzw" else "xyzw"
    return Reading(
        "quaternion-order", "target_poses.quaternion_order",
        f"the target poses' quaternions look like {other} ({_SCALAR[other]}), not {declared}",
        f"set target_poses.quaternion_order: {other}", np.asarray(base_H_tool, dtype=float),
        _reordered(cam_H_target, declared, transform == "target_H_cam"),
    )  # fmt: skip


_SCALAR = {"wxyz": "scalar first", "xyzw": "scalar last"}


def _reordered(poses, declared: str, inverted: bool) -> np.ndarray:
    """(M, 4, 4) ``poses`` (as loaded; ``inverted``: the file holds their inverses) with the file's quaternion
    numbers read in the other order than ``declared`` (a quaternion is recovered exactly from its matrix)."""
    other = "wxyz" if declared == "xyzw" else "xyzw"
    files = np.asarray(poses, dtype=float)
    if inverted:
        files = np.array([invert(h) for h in files])
    out = []
    for h in files:
        q = rotation_to_quaternion_wxyz(h[:3, :3])
        raw = q if declared == "wxyz" else np.r_[q[1:], q[0]]  # the four numbers as the file holds them
        wxyz = raw if other == "wxyz" else np.r_[raw[3], raw[:3]]
        g = h.copy()
        g[:3, :3] = quaternion_wxyz_to_rotation(wxyz)
        out.append(g)
    result = np.array(out)
    return np.array([invert(h) for h in result]) if inverted else result


def _poses(values, r_deg, pose_type: PoseType, unit: str, transform: str) -> np.ndarray:
    """base_H_tool (M, 4, 4), metres, of translations ``values[:, :3]`` (in ``unit``) and rotation values."""
    out = []
    for t, r in zip(values[:, :3], r_deg):
        h = pose_params_to_matrix(np.r_[t, r], pose_type.code)
        h[:3, 3] *= UNITS[unit]
        out.append(invert(h) if transform == "tool_H_base" else h)
    return np.array(out)


def _product(order: str, reverse: bool) -> str:
    """The rotation product of an Euler order, in the files' values r1, r2, r3."""
    a, b, g = ("r3", "r2", "r1") if reverse else ("r1", "r2", "r3")
    return f"Rx({a}) Ry({b}) Rz({g})" if order == "gba" else f"Rz({g}) Ry({b}) Rx({a})"
