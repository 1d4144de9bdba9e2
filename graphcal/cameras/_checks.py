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


# Beyond any sensor (the largest are ~20000 pixels wide) and any lens (a focal length of 1e8 pixels is a 500 m
# lens on 5 um pixels): a number beyond these is corrupt, and its powers overflow in the projections.
MAX_IMAGE_SIZE = 1_000_000
MAX_FOCAL_PIXELS = 1e8


def _size(parameter: str, value: Any) -> int:
    """A positive integer pixel count (an integral float such as 652.0 is accepted), at most MAX_IMAGE_SIZE."""
    v = _number(parameter, value)
    if v != int(v) or v <= 0:
        raise InputError(parameter, f"must be a positive integer, got {value!r}")
    if v > MAX_IMAGE_SIZE:
        raise InputError(parameter, f"must be at most {MAX_IMAGE_SIZE} pixels, got {value!r}")
    return int(v)


def _focal_pixels(parameter: str, value: float, what: str) -> float:
    """A focal length in pixels (> 0 already checked), at most MAX_FOCAL_PIXELS."""
    if not value <= MAX_FOCAL_PIXELS:
        raise InputError(parameter, f"{what} = {value:.3g} pixels is beyond {MAX_FOCAL_PIXELS:g} pixels: not a lens")
    return value


def _pixel_coordinate(parameter: str, value: Any) -> float:
    """A principal-point coordinate, pixels: finite and within MAX_IMAGE_SIZE of the image."""
    v = _number(parameter, value)
    if abs(v) > MAX_IMAGE_SIZE:
        raise InputError(parameter, f"must be within {MAX_IMAGE_SIZE} pixels of the image, got {v:g}")
    return v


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
    # (Written out, without a generator: a calibration checks about 20 triples.)
    if not (
        isinstance(x, np.ndarray)
        and isinstance(y, np.ndarray)
        and isinstance(z, np.ndarray)
        and x.ndim == 1
        and y.ndim == 1
        and z.ndim == 1
        and x.dtype == np.float64
        and y.dtype == np.float64
        and z.dtype == np.float64
    ):
        got = [getattr(a, "shape", type(a).__name__) for a in (x, y, z)]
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
