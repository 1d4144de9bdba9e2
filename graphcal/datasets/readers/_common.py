"""Shared pieces of the third-party readers: text and YAML loading, numbers, units, rigid matrices.

Every reader returns translations in metres and rigid transforms as (4, 4) float arrays; malformed input raises
:class:`graphcal.errors.FileFormatError` naming the file and, where known, the 1-based line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import FileFormatError, InputError
from graphcal.io.limits import read_text_limited
from graphcal.pose import project_to_rotation
from graphcal.robot import UNITS

__all__ = ["orthonormalise", "theta_u_to_matrix"]


# A rotation printed with 6 significant digits is within ~1e-5 of orthonormal; farther is not a rotation.
_ROUNDED_ROTATION_TOL = 1e-3


# ============================================================================================ helpers
def decimal_text(value: float) -> str:
    """A number as written tables show it: 15 significant digits (C ``%.15g``, as HALCON writes); ``nan`` if not finite.

    Fifteen digits drop the noise of a unit conversion (472.278539 mm times 0.001 is 0.47227853900000005 m as a
    double, written ``0.472278539``) at a cost of at most 5e-16 relative: 5e-16 m on a 1 m reach, far below any
    robot's resolution.
    """
    value = float(value)
    if not math.isfinite(value):
        return "nan"
    return f"{value + 0.0:.15g}"  # + 0.0: no '-0'


def _scale(unit: Any, path: Path) -> float:
    if not isinstance(unit, str) or unit not in UNITS:
        raise InputError("unit", f"must be 'm' or 'mm' (the length unit of {path.name}), got {unit!r}")
    return UNITS[unit]


def _read_text(path: Any) -> tuple[Path, str]:
    """``(path, text)``: UTF-8, else Latin-1, within the size limit of data files (graphcal.io.limits)."""
    return read_text_limited(path, "text")


def _load_yaml(path: Any) -> tuple[Path, Any]:
    """Parse a YAML file (ViSP and RCT write plain YAML; a leading ``%YAML:1.0`` of OpenCV is tolerated)."""
    p, text = _read_text(path)
    if text.startswith("%YAML:"):
        text = "\n" + text.split("\n", 1)[-1]  # OpenCV's directive is not YAML; keep the line numbers
    from graphcal.io.yaml_text import parse_yaml  # (here: `graphcal convert` of a controller table loads no yaml)

    return p, parse_yaml(text, p)


def _key_line(text: str, key: str) -> int | None:
    """1-based line of the first ``key:`` in a YAML text (for error messages), or None."""
    m = re.search(rf"^\s*-?\s*{re.escape(key)}\s*:", text, flags=re.MULTILINE)
    return None if m is None else text.count("\n", 0, m.start()) + 1


def _number(p: Path, value: Any, what: str, line: int | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FileFormatError(p, f"{what} must be a number, got {value!r}", line=line)
    v = float(value)
    if not math.isfinite(v):
        raise FileFormatError(p, f"{what} must be finite, got {v}", line=line)
    return v


def orthonormalise(R: np.ndarray, path: Any = "rotation", line: int | None = None) -> np.ndarray:
    """The rotation nearest to a rotation matrix printed with few digits (SVD).

    Files that print rotation entries with 6 significant digits (Tabb's) are off orthonormality by ~1e-6,
    which :func:`graphcal.pose.as_transform` rejects; this projects them back. Anything farther than 1e-3 from
    orthonormal, or a reflection, is not a rounded rotation and raises FileFormatError.
    """
    R = np.asarray(R, dtype=float)
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if not err <= _ROUNDED_ROTATION_TOL:
        raise FileFormatError(path, f"rotation is not orthonormal (max |R^T R - I| = {err:.3g})", line=line)
    if np.linalg.det(R) < 0:
        raise FileFormatError(path, "rotation has det -1 (a reflection)", line=line)
    return project_to_rotation(R)


def _transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = t
    return H


def _matrix4(p: Path, m: Any, scale: float, what: str, line: int | None = None) -> np.ndarray:
    """A (4, 4) rigid transform from nested numbers (translation scaled to metres, rotation re-projected)."""
    try:
        a = np.array(m, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(p, f"{what} must be a 4 x 4 matrix of numbers", line=line) from None
    if a.shape != (4, 4):
        raise FileFormatError(p, f"{what} must be a 4 x 4 matrix, got shape {a.shape}", line=line)
    if not np.all(np.isfinite(a)):
        raise FileFormatError(p, f"{what} contains NaN or infinite values", line=line)
    if np.max(np.abs(a[3] - [0, 0, 0, 1])) > 1e-6:
        raise FileFormatError(p, f"{what}: last row must be 0 0 0 1, got {a[3].tolist()}", line=line)
    return _transform(orthonormalise(a[:3, :3], p, line), a[:3, 3] * scale)


def theta_u_to_matrix(vector: Any) -> np.ndarray:
    """(4, 4) transform of ``[tx, ty, tz, tux, tuy, tuz]``: translation, then a theta-u (axis * angle, radians,
    the Rodrigues vector) rotation, as ViSP's ``vpPoseVector`` / ``vpHomogeneousMatrix(vpPoseVector)``."""
    # gtsam's exponential map, imported here: `graphcal convert` of a controller's pose does not load the solver.
    # (OpenCV's Rodrigues agrees within 2e-15 and would keep gtsam's import out of the loading, but moves the error
    # model's smallest p-values of the visp set, 5.2e-19 to 8.2e-18: the tutorial's transcript quotes them.)
    import gtsam

    v = np.asarray(vector, dtype=float)
    return _transform(gtsam.Rot3.Expmap(v[3:6].copy()).matrix(), v[:3])


def _floats(p: Path, words: list[str], line: int) -> list[float]:
    try:
        vals = [float(w) for w in words]
    except ValueError:
        bad = next(w for w in words if not _is_float(w))
        raise FileFormatError(p, f"expected numbers, got {bad!r}", line=line) from None
    if not all(math.isfinite(v) for v in vals):
        raise FileFormatError(p, "contains NaN or infinite values", line=line)
    return vals


def _is_float(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False
