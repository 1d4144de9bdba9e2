"""Poses named in a manifest: start guesses (``start``) and a published result (``reference``).

Each is a pose by its frame name, an unknown of the setup (``cam_H_tool``, ``base_H_cal``; ``cam_H_base``,
``tool_H_cal``) or its inverse (``tool_H_cam``, ...), given inline (a matrix, translation + quaternion or
rotation vector, with a unit) or as a file of a known format. Returned as (4, 4) arrays in metres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets import readers
from graphcal.datasets.keys import ManifestPlace, get_key, length_unit
from graphcal.datasets.pose_formats import METRE_FORMATS, read_one_pose
from graphcal.datasets.readers._common import _matrix4
from graphcal.errors import FileFormatError, InputError
from graphcal.pose import as_transform, invert, rotation_angle
from graphcal.problem import unknown_names
from graphcal.robot import UNITS, from_position_quaternion, from_rotation_vector

__all__ = ["named_poses", "reference_errors", "inverse_name"]

_FILE_FORMATS = ("rct_pose_guesses", "opencv_yaml", "visp_pose_vector", "rct_yaml", "halcon_pose", "json_4x4")


def _pose_from_file(spec: dict, root: Path, where: ManifestPlace, key: str) -> np.ndarray:
    f, file = spec["format"], root / get_key(spec, "file", where, f"{key}.", str)
    if f == "rct_pose_guesses":
        guesses = readers.read_rct_pose_guesses(file)
        k = get_key(spec, "key", where, f"{key}.", str)
        if k not in guesses:
            raise FileFormatError(file, f"has no guess {k!r} (it has {sorted(guesses)})")
        return guesses[k]
    if f == "opencv_yaml":
        nodes = readers.read_opencv_matrices(file)
        k = get_key(spec, "key", where, f"{key}.", str)
        if k not in nodes:
            raise FileFormatError(file, f"has no node {k!r}")
        return _matrix4(file, nodes[k], UNITS[length_unit(spec, where, f"{key}.")], k)
    if f in _FILE_FORMATS:
        unit = length_unit(spec, where, f"{key}.", "m" if f in METRE_FORMATS else None)
        return read_one_pose(f, spec, file, UNITS[unit], unit, where, f"{key}.")
    raise where.error(f"{key}.format", f"must be {', '.join(_FILE_FORMATS[:-1])} or {_FILE_FORMATS[-1]}, got {f!r}")


def pose_spec(spec: Any, root: Path, where: ManifestPlace, key: str) -> np.ndarray:
    """One named pose of a manifest entry as a (4, 4) array, translation in metres."""
    if not isinstance(spec, dict):
        raise where.error(
            key,
            "must be {matrix, unit}, {translation, quaternion, quaternion_order, unit}, "
            "{translation, rotation_vector, unit} or {format, file[, key]}",
        )
    if "format" in spec:
        return _pose_from_file(spec, root, where, key)
    unit = length_unit(spec, where, f"{key}.")
    try:
        if "matrix" in spec:
            h = np.array(spec["matrix"], dtype=float)
            h = as_transform(h, key) if h.shape == (4, 4) else None
            if h is None:
                raise where.error(f"{key}.matrix", "must be a 4x4 matrix")
            h[:3, 3] *= UNITS[unit]
            return h
        t = get_key(spec, "translation", where, f"{key}.", list)
        if "quaternion" in spec:
            return from_position_quaternion(
                t, spec["quaternion"], order=get_key(spec, "quaternion_order", where, f"{key}.", str), unit=unit
            )
        if "rotation_vector" in spec:
            return from_rotation_vector(t, spec["rotation_vector"], unit=unit)
    except FileFormatError:
        raise
    except InputError as exc:
        if str(exc).startswith("manifest ") or where.path is not None and isinstance(exc, FileFormatError):
            raise
        raise where.error(key, str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise where.error(key, f"must hold numbers ({exc})") from None
    raise where.error(key, "needs 'matrix', or 'translation' with 'quaternion' or 'rotation_vector'")


def inverse_name(name: str) -> str | None:
    """``'b_H_a'`` for ``'a_H_b'``; None for a name that is not ``a_H_b``."""
    a, sep, b = name.partition("_H_")
    return f"{b}_H_{a}" if sep and a and b else None


def named_poses(spec: Any, root: Path, where: ManifestPlace, prefix: str, setup: str, to_unknowns: bool) -> dict | None:
    """The poses of a ``start`` or ``reference`` entry by name (``source`` and ``notes`` skipped).

    With ``to_unknowns`` (start guesses) every name must be an unknown of the setup or its inverse, and the
    result is keyed by the unknowns' names (inverses inverted); else the names are kept as given.
    """
    if not spec:
        return None
    out = {}
    names = unknown_names(setup)
    for name, value in spec.items():
        if name in ("source", "notes"):
            continue
        h = pose_spec(value, root, where, f"{prefix}{name}")
        if to_unknowns:
            if name in names:
                out[name] = h
            elif inverse_name(name) in names:
                out[inverse_name(name)] = invert(h)
            else:
                raise where.error(
                    f"{prefix}{name}",
                    f"a {setup}-camera problem's unknowns are {names[0]} and {names[1]} (or their inverses)",
                )
        else:
            out[name] = h
    return out or None


def reference_errors(poses: Mapping, reference: Mapping | None) -> dict:
    """Distance of calibrated poses from a reference, per reference name: (rotation deg, translation m).

    ``poses`` are by name (a :class:`graphcal.Result`'s ``poses``); a reference named by the inverse of a pose
    (``tool_H_cam`` for ``cam_H_tool``) is compared with the inverted pose. Names with no counterpart are
    skipped.
    """
    out = {}
    for name, ref in (reference or {}).items():
        if name in poses:
            h = np.asarray(poses[name])
        elif inverse_name(name) in poses:
            h = invert(poses[inverse_name(name)])
        else:
            continue
        out[name] = (math.degrees(rotation_angle(h, ref)), float(np.linalg.norm(h[:3, 3] - np.asarray(ref)[:3, 3])))
    return out
