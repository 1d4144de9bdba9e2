"""Tabb and Ahmad Yousef's robot-world hand-eye text files (``cali.txt``, ``robot_cali.txt``), millimetres."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.readers._common import _floats, _matrix4, _read_text, _scale, _transform, orthonormalise
from graphcal.errors import FileFormatError

__all__ = ["read_tabb_camera_poses", "read_tabb_robot_poses"]


def _tabb_lines(p: Path, text: str) -> tuple[int, list[tuple[int, list[str]]]]:
    lines = [(k + 1, ln.split()) for k, ln in enumerate(text.splitlines())]
    lines = [(n, w) for n, w in lines if w]
    if not lines:
        raise FileFormatError(p, "is empty")
    n0, first = lines[0]
    if len(first) != 1 or not first[0].isdigit():
        raise FileFormatError(p, f"must start with the number of poses, got {' '.join(first)!r}", line=n0)
    return int(first[0]), lines[1:]


def read_tabb_camera_poses(path: Any, *, unit: str = "mm") -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Tabb and Ahmad Yousef's ``cali.txt`` (as in OpenCV's test data): per-image camera calibration results.

    Layout: the number N on the first line, then per image
    ``name  K (9, row-major)  R (9, row-major)  t (3)  dist (5: k1 k2 p1 p2 k3)  0 0 0``.
    R, t are the chessboard (world) pose in the camera: **cam_H_target** (Tabb's A_i, OpenCV's target2cam).

    Parameters
    ----------
    unit : {'m', 'mm'}
        The translations' unit; Tabb's data is in millimetres (the default, as the format's authors write it).

    Returns
    -------
    names : list of str
    K : (3, 3) float ndarray
        Of the first line (pixels); every line must give the same K.
    dist : (5,) float ndarray
        OpenCV order (k1, k2, p1, p2, k3).
    cam_H_target : (N, 4, 4) float ndarray
        Metres; rotations re-orthonormalised (printed with 6 digits).
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    n, lines = _tabb_lines(p, text)
    if len(lines) != n:
        raise FileFormatError(p, f"announces {n} images but has {len(lines)} lines after the count")
    names, poses, K0, d0 = [], [], None, None
    for line, words in lines:
        if len(words) not in (27, 30):
            raise FileFormatError(p, f"expected a name and 26 (or 29) numbers, got {len(words)} fields", line=line)
        vals = _floats(p, words[1:], line)
        K = np.array(vals[0:9]).reshape(3, 3)
        R = np.array(vals[9:18]).reshape(3, 3)
        t = np.array(vals[18:21]) * scale
        dist = np.array(vals[21:26])
        if K0 is None:
            K0, d0 = K, dist
        elif not (np.allclose(K, K0) and np.allclose(dist, d0)):
            raise FileFormatError(
                p, "gives different intrinsics than the first line (one camera is expected)", line=line
            )
        names.append(words[0])
        poses.append(_transform(orthonormalise(R, p, line), t))
    return names, K0, d0, np.array(poses)


def read_tabb_robot_poses(path: Any, *, unit: str = "mm") -> np.ndarray:
    """Tabb and Ahmad Yousef's ``robot_cali.txt``: N, then N blank-line-separated 4 x 4 matrices (row-major).

    Each is Tabb's B_i, the robot base expressed in the gripper frame: **tool_H_base** (the INVERSE of what
    controllers report; Tabb's README: "our definition is the inverse of some other works").

    Parameters
    ----------
    unit : {'m', 'mm'}
        Translation unit; Tabb's data is in millimetres (the default).

    Returns
    -------
    (N, 4, 4) float ndarray
        tool_H_base as stored, translation in metres, rotations re-orthonormalised (6 printed digits).
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    n, lines = _tabb_lines(p, text)
    if len(lines) != 4 * n:
        raise FileFormatError(p, f"announces {n} matrices (4 rows each) but has {len(lines)} rows of numbers")
    out = []
    for k in range(n):
        block = lines[4 * k : 4 * k + 4]
        rows = []
        for line, words in block:
            if len(words) != 4:
                raise FileFormatError(p, f"a matrix row must have 4 numbers, got {len(words)}", line=line)
            rows.append(_floats(p, words, line))
        out.append(_matrix4(p, rows, scale, f"matrix {k + 1}", block[0][0]))
    return np.array(out)
