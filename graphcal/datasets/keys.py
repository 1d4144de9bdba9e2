"""Reading a manifest's keys: where the errors point (the manifest file or key) and typed look-ups.

A manifest read from a file reports its errors as :class:`FileFormatError` naming that file and the key
(``graphcal.yaml: robot_poses.unit: must be 'm' or 'mm', got 'cm'``); a manifest given as a dict as
:class:`InputError` naming ``manifest <key>``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from graphcal.errors import FileFormatError, GraphcalError, InputError
from graphcal.robot import UNITS

__all__ = ["ManifestPlace", "get_key", "length_unit", "refuse_unknown_keys"]


class ManifestPlace:
    """Builds the errors of one manifest: FileFormatError naming the manifest file, or InputError.

    Parameters
    ----------
    path : pathlib.Path or None
        The manifest file; None for a manifest given as a dict.
    """

    def __init__(self, path: Path | None):
        self.path = path

    def error(self, key: str, problem: str) -> GraphcalError:
        """The error to raise for ``key`` (e.g. ``'robot_poses.unit'``)."""
        if self.path is not None:
            return FileFormatError(self.path, f"{key}: {problem}")
        return InputError(f"manifest {key}", problem)


def get_key(
    d: Mapping, key: str, where: ManifestPlace, prefix: str, kinds: Any = None, required: bool = True, default=None
) -> Any:
    """``d[key]``, checked against ``kinds`` (a type or tuple of types); errors name ``prefix + key``."""
    if key not in d or d[key] is None:
        if required:
            raise where.error(f"{prefix}{key}", "is required")
        return default
    v = d[key]
    if kinds is not None and not isinstance(v, kinds):
        names = " or ".join(k.__name__ for k in (kinds if isinstance(kinds, tuple) else (kinds,)))
        raise where.error(f"{prefix}{key}", f"must be a {names}, got {v!r}")
    return v


def length_unit(d: Mapping, where: ManifestPlace, prefix: str, default: str | None = None) -> str:
    """The entry's ``unit`` ('m' or 'mm'); required unless the format fixes it (``default``)."""
    u = d.get("unit", default)
    if u is None:
        raise where.error(
            f"{prefix}unit",
            "is required ('m' or 'mm'): the length unit cannot be guessed safely (a mm/m mix-up is 1000x)",
        )
    if u not in UNITS:
        raise where.error(f"{prefix}unit", f"must be 'm' or 'mm', got {u!r}")
    return u


def refuse_unknown_keys(entry: Mapping, keys: Sequence[str], where: ManifestPlace, prefix: str, what: str) -> None:
    """A key the entry's readers never look at is a typo (``modle: division`` would silently keep a pinhole): the
    error names it, ``prefix`` + key (``camera.modle``), and the keys ``what`` takes."""
    unknown = sorted(str(k) for k in entry if k not in keys)
    if unknown:
        raise where.error(f"{prefix}{unknown[0]}", f"is not a key of {what} (keys: {', '.join(keys)})")
