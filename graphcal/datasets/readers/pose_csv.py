"""CSV pose streams ``[t,] x, y, z, q1..q4`` (ETH's hand_eye_calibration time series)."""

from __future__ import annotations

from typing import Any

import numpy as np

from graphcal.datasets.readers._common import _floats, _read_text, _scale
from graphcal.errors import FileFormatError, InputError
from graphcal.robot import from_position_quaternion

__all__ = ["read_pose_csv"]


def read_pose_csv(
    path: Any, *, unit: str, quaternion_order: str, time_column: bool = True
) -> tuple[np.ndarray | None, np.ndarray]:
    """A CSV pose stream: one pose per line, ``[t,] x, y, z, q1, q2, q3, q4`` (no header; '#' comments).

    ETH's hand_eye_calibration streams are ``t [s], x, y, z [m], qx, qy, qz, qw`` (Hamilton, scalar last):
    ``*_base_link_sr300_hinge.csv`` = base_H_tool, ``*_target_ir.csv`` = target_H_cam (the camera in the target
    frame). The streams of a recording are NOT synchronised: pair them only after time alignment.

    Parameters
    ----------
    unit : {'m', 'mm'}
        Position unit, REQUIRED.
    quaternion_order : {'wxyz', 'xyzw'}
        REQUIRED. Quaternions are normalised (the ETH files are printed with rounding).
    time_column : bool
        The first column is a time stamp in seconds.

    Returns
    -------
    times : (N,) float ndarray or None
    poses : (N, 4, 4) float ndarray
        Metres.
    """
    p, text = _read_text(path)
    _scale(unit, p)
    if quaternion_order not in ("wxyz", "xyzw"):
        raise InputError("quaternion_order", f"must be 'wxyz' or 'xyzw', got {quaternion_order!r}")
    want = 8 if time_column else 7
    times, poses = [], []
    for k, raw in enumerate(text.splitlines()):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        words = [w.strip() for w in s.split(",")]
        if len(words) != want:
            raise FileFormatError(p, f"expected {want} comma-separated values, got {len(words)}", line=k + 1)
        vals = _floats(p, words, k + 1)
        if time_column:
            times.append(vals[0])
            vals = vals[1:]
        q = np.array(vals[3:7])
        norm = float(np.linalg.norm(q))
        if not 0.9 < norm < 1.1:
            raise FileFormatError(p, f"quaternion norm is {norm:.4g}, not 1", line=k + 1)
        try:
            poses.append(from_position_quaternion(vals[:3], q / norm, order=quaternion_order, unit=unit))
        except InputError as exc:
            raise FileFormatError(p, str(exc), line=k + 1) from None
    if not poses:
        raise FileFormatError(p, "holds no poses")
    t = np.array(times) if time_column else None
    if t is not None and np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0)) + 2
        raise FileFormatError(p, f"time stamps go backwards at pose {k}")
    return t, np.array(poses)
