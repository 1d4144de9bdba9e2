"""Input checks shared by the camera models: numbers, sizes, point arrays, validity masks and their errors."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from graphcal.errors import InputError, ProjectionError


def _number(parameter: str, value: Any) -> float:
    """A finite float, or InputError naming the parameter."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputError(parameter, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(parameter, f"must be finite, got {v}")
    return v


def _positive(parameter: str, value: Any) -> float:
    v = _number(parameter, value)
    if v <= 0.0:
        raise InputError(parameter, f"must be > 0, got {v}")
    return v


def _size(parameter: str, value: Any) -> int:
    """A positive integer pixel count (an integral float such as 652.0 is accepted)."""
    v = _number(parameter, value)
    if v != int(v) or v <= 0:
        raise InputError(parameter, f"must be a positive integer, got {value!r}")
    return int(v)


def _as_array(values: Any, parameter: str, columns: int) -> np.ndarray:
    """An (N, columns) float64 array of finite values, or InputError."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(parameter, f"must be an (N, {columns}) array of numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != columns:
        raise InputError(parameter, f"must have shape (N, {columns}), got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        row = int(np.argmin(finite.all(axis=1)))
        raise InputError(parameter, f"contains a non-finite value (first in row {row}: {arr[row].tolist()})")
    return arr


def _check_planes(x, y, z) -> None:
    """project_planes' input: three 1-D float arrays of one length, or InputError (values are not checked: hot path)."""
    arrays = (x, y, z)
    if not all(isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == np.float64 for a in arrays):
        got = [getattr(a, "shape", type(a).__name__) for a in arrays]
        raise InputError("x, y, z", f"must be three 1-D float64 arrays (one coordinate each), got {got}")
    if not x.shape == y.shape == z.shape:
        raise InputError("x, y, z", f"must have one length, got {x.size}, {y.size}, {z.size}")


def _raise_invalid(parameter: str, bad: np.ndarray, what: str) -> None:
    n_bad = int(bad.sum())
    first = int(np.argmax(bad))
    raise ProjectionError(parameter, f"{n_bad} of {bad.size} {what}; the first at index {first}")


def _combine_masks(a, b):
    """Logical and of two validity masks where None means all valid."""
    if a is None:
        return b
    return a if b is None else a & b
