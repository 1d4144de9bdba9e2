"""HALCON camera-parameter tuples -> camera models: the legacy (HALCON <= 12) and named (HALCON >= 13) forms.

The layouts come from the table of :mod:`graphcal.cameras.halcon_models`; the models' ``to_halcon`` goes the
other way. docs/camera-models.md, section 7, gives the layouts and every refusal.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from graphcal.cameras.base import CameraModel
from graphcal.cameras.halcon_models import HALCON_MODELS, halcon_model
from graphcal.errors import InputError, UnsupportedModelError

__all__ = ["camera_from_halcon"]

_NAMES = tuple(m.name for m in HALCON_MODELS)


def _tuple_values(cam_param: Any, name: str) -> list:
    if isinstance(cam_param, np.ndarray):
        cam_param = cam_param.tolist()
    if isinstance(cam_param, (str, bytes)) or not hasattr(cam_param, "__len__"):
        raise InputError(name, f"must be a HALCON camera-parameter tuple (a list), got {type(cam_param).__name__}")
    return list(cam_param)


def _legacy_numbers(values: list, name: str, labels: tuple[str, ...]) -> list[float]:
    out = []
    for i, (label, v) in enumerate(zip(labels, values)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
            raise InputError(name, f"{label} (value {i}) must be a number, got {v!r}")
        f = float(v)
        if not math.isfinite(f):
            raise InputError(name, f"{label} (value {i}) must be finite, got {f}")
        out.append(f)
    return out


def _check_tuple_values(vals: list[float], labels: tuple[str, ...], name: str, scale_label: str, telecentric_ok: bool):
    """Range checks shared by the legacy and named forms; messages read ``cam_param: Sx must be > 0, got 0.0``."""
    lab = dict(zip(labels, vals))
    for key in ("Sx", "Sy"):
        if lab[key] <= 0.0:
            raise InputError(name, f"{key} must be > 0, got {lab[key]}")
    for key in ("ImageWidth", "ImageHeight"):
        v = lab[key]
        if v != int(v) or v <= 0:
            raise InputError(name, f"{key} must be a positive integer, got {v}")
    s = lab[scale_label]
    if s < 0.0 or (s == 0.0 and not telecentric_ok):
        raise InputError(name, f"{scale_label} must be > 0, got {s}")


# The legacy layouts are the perspective models' (Focus = 0 marks a telecentric camera).
_LEGACY = {len(m.fields): m for m in HALCON_MODELS if not m.telecentric}  # 8: division, 12: polynomial
# A legacy tuple with Focus = 0 is the telecentric model with the same distortion fields.
_TELECENTRIC = {
    m.name: t
    for m in HALCON_MODELS
    for t in HALCON_MODELS
    if not m.telecentric and t.telecentric and t.fields[1:] == m.fields[1:]
}


def camera_from_halcon(cam_param: Any, name: str = "cam_param") -> CameraModel:
    """A camera model from a HALCON camera-parameter tuple (legacy or named form).

    Parameters
    ----------
    cam_param : list or CameraModel
        Legacy (HALCON <= 12): 8 values ``[Focus, Kappa, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (division)
        or 12 values ``[Focus, K1, K2, K3, P1, P2, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (polynomial);
        ``Focus = 0`` means telecentric (u = x: magnification 1, object-side Sx, Sy, Kappa). Named (HALCON >=
        13): the model name first: 'area_scan_division', 'area_scan_polynomial',
        'area_scan_telecentric_division', 'area_scan_telecentric_polynomial' (telecentric: Magnification in
        place of Focus). Lengths in the caller's unit (m), Cx = column and Cy = row of the principal point.
        A CameraModel is returned unchanged.
    name : str
        The parameter's name for error messages.

    Returns
    -------
    CameraModel
        DivisionCamera, PolynomialCamera, TelecentricDivisionCamera or TelecentricPolynomialCamera.

    Raises
    ------
    UnsupportedModelError
        Tilt (10 or 14 values, 'area_scan_tilt_*'), line-scan (11 values, 'line_scan*') and hypercentric
        ('area_scan_hypercentric_*') cameras.
    InputError
        Any other length, unknown model names, non-numbers, NaN, Sx or Sy <= 0, Focus < 0, non-integral or
        non-positive image size.
    """
    if isinstance(cam_param, CameraModel):
        return cam_param
    values = _tuple_values(cam_param, name)
    if values and isinstance(values[0], str):
        return _from_named(values, name)
    n = len(values)
    if n in (10, 14):
        raise UnsupportedModelError(
            name, f"{n} values is a legacy tilt-lens camera (area_scan_tilt_*), which graphcal does not support"
        )
    if n == 11:
        raise UnsupportedModelError(
            name, "11 values is a legacy line-scan camera ('line_scan'), which graphcal does not support"
        )
    if n not in _LEGACY:
        raise InputError(
            name, f"must have 8 (division) or 12 (polynomial) values, or start with a model name; got {n} values"
        )
    row = _LEGACY[n]
    vals = _legacy_numbers(values, name, row.labels)
    _check_tuple_values(vals, row.labels, name, "Focus", telecentric_ok=True)
    if vals[0] == 0.0:
        # Legacy telecentric: object-side coordinates (u = x), i.e. magnification 1 with the values as they are.
        row = _TELECENTRIC[row.name]
        vals = [1.0, *vals[1:]]
    _, cls = halcon_model(row.name)
    return cls(**dict(zip(row.names, vals)))


def _from_named(values: list, name: str) -> CameraModel:
    model = values[0]
    if (
        model.startswith("area_scan_tilt")
        or model.startswith("line_scan")
        or model.startswith("area_scan_hypercentric")
    ):
        kind = "tilt-lens" if "tilt" in model else ("line-scan" if model.startswith("line_scan") else "hypercentric")
        raise UnsupportedModelError(name, f"camera model {model!r} ({kind}) is not supported")
    if model not in _NAMES:
        raise InputError(name, f"unknown camera model {model!r}; expected one of {', '.join(_NAMES)}")
    row, cls = halcon_model(model)
    if len(values) != len(row.labels) + 1:
        raise InputError(name, f"{model!r} needs {len(row.labels)} values after the name, got {len(values) - 1}")
    vals = _legacy_numbers(values[1:], name, row.labels)
    _check_tuple_values(vals, row.labels, name, row.labels[0], telecentric_ok=False)
    return cls(**dict(zip(row.names, vals)))
