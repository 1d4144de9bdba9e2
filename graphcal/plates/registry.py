"""Plate kinds by their manifest names: each calibration object declares how a data-set manifest builds it.

A data-set manifest describes its target as ``target: {kind: chessboard, cols: 9, rows: 6, square: 26.2,
unit: mm}``. Every plate class that can be named there registers itself with :func:`register_plate` and
declares

- ``manifest_kind``: its name in ``target.kind``;
- ``manifest_keys``: its keys in one line (for docs/datasets.md and the error messages);
- ``manifest_lengths``: which of its keys are lengths, given in the entry's ``unit`` ('m' or 'mm');
- ``manifest_unitless_with`` (optional): keys whose presence makes the unit unnecessary (a ``.descr`` file
  brings its own lengths);
- ``from_manifest(entry)``: a classmethod that builds the object from a :class:`PlateEntry`, which hands out
  required keys, lengths in metres and paths resolved against the data set's folder.

:mod:`graphcal.datasets` looks kinds up here (:func:`plate_from_manifest`); nothing there knows a kind by name.
Errors name the manifest key (``target.square``), and the manifest file when the caller passes a ``where``
that knows it.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from graphcal.errors import FileFormatError, GraphcalError, InputError
from graphcal.robot import UNITS

__all__ = ["PLATE_KINDS", "PlateEntry", "register_plate", "plate_class", "check_plate_entry", "plate_from_manifest"]

#: Registered plate classes by their manifest name (``target.kind``), in registration order.
PLATE_KINDS: dict[str, type] = {}


class ErrorPlace(Protocol):
    """Where a manifest entry comes from: builds the error to raise for one of its keys."""

    def error(self, key: str, problem: str) -> GraphcalError: ...


class _NoFile:
    """The error place of a manifest given as a dict: InputError naming the key."""

    def error(self, key: str, problem: str) -> GraphcalError:
        return InputError(f"manifest {key}", problem)


def register_plate(cls: type) -> type:
    """Class decorator: make ``cls`` buildable from a manifest's ``target`` entry under its ``manifest_kind``.

    Raises
    ------
    InputError
        The class declares no ``manifest_kind`` / ``from_manifest``, or its kind is taken by another class.
    """
    kind = cls.__dict__.get("manifest_kind")
    if not isinstance(kind, str) or not kind:
        raise InputError("manifest_kind", f"{cls.__name__} must declare its manifest name (a str), got {kind!r}")
    if not callable(getattr(cls, "from_manifest", None)):
        raise InputError("from_manifest", f"{cls.__name__} must define the classmethod from_manifest(entry)")
    taken = PLATE_KINDS.get(kind)
    # A class defined again (a module reloaded, a notebook cell run twice) replaces itself; another class may not.
    if taken is not None and (taken.__module__, taken.__qualname__) != (cls.__module__, cls.__qualname__):
        raise InputError("manifest_kind", f"{kind!r} is already the kind of {taken.__name__}")
    PLATE_KINDS[kind] = cls
    return cls


def _place(where: ErrorPlace | None) -> ErrorPlace:
    return _NoFile() if where is None else where


def plate_class(kind: Any, where: ErrorPlace | None = None, key: str = "target") -> type:
    """The plate class registered under ``kind``; the error names ``<key>.kind`` and the known kinds."""
    if not isinstance(kind, str) or kind not in PLATE_KINDS:
        raise _place(where).error(f"{key}.kind", f"must be one of {', '.join(sorted(PLATE_KINDS))}, got {kind!r}")
    return PLATE_KINDS[kind]


def _needs_unit(cls: type, spec: Mapping) -> bool:
    return bool(getattr(cls, "manifest_lengths", ())) and not any(
        k in spec for k in getattr(cls, "manifest_unitless_with", ())
    )


def _scale(spec: Mapping, where: ErrorPlace, key: str, required: bool) -> float:
    unit = spec.get("unit")
    if unit is None:
        if not required:
            return 1.0
        raise where.error(
            f"{key}.unit",
            "is required ('m' or 'mm'): the length unit cannot be guessed safely (a mm/m mix-up is 1000x)",
        )
    if unit not in UNITS:
        raise where.error(f"{key}.unit", f"must be 'm' or 'mm', got {unit!r}")
    return UNITS[unit]


def check_plate_entry(spec: Any, where: ErrorPlace | None = None, key: str = "target") -> type:
    """Check a ``target`` entry without building the plate: a known kind, and a valid unit where one is needed.

    Returns
    -------
    type
        The plate class of the entry's kind.
    """
    where = _place(where)
    if not isinstance(spec, Mapping):
        raise where.error(key, f"must be a mapping with 'kind', got {spec!r}")
    cls = plate_class(spec.get("kind"), where, key)
    _scale(spec, where, key, _needs_unit(cls, spec))
    return cls


class PlateEntry:
    """A manifest's ``target`` entry as a plate kind's ``from_manifest`` reads it.

    Parameters
    ----------
    spec : Mapping
        The entry (``kind``, ``unit`` and the kind's keys).
    cls : type
        The plate class (its ``manifest_lengths`` are converted from ``unit`` to metres).
    where : object with ``error(key, problem)``, optional
        Builds the errors (default: InputError naming ``manifest <key>``).
    folder : pathlib.Path, optional
        The data set's folder, where relative paths start (default: the current directory).
    key : str
        The entry's manifest key, for error messages.
    """

    def __init__(
        self, spec: Mapping, cls: type, where: ErrorPlace | None = None, folder: Path | None = None, key: str = "target"
    ):
        self.spec = dict(spec)
        self.cls = cls
        self.where = _place(where)
        self.folder = Path(".") if folder is None else Path(folder)
        self.key = key
        self.scale = _scale(self.spec, self.where, key, _needs_unit(cls, self.spec))
        self.issued: list[GraphcalError] = []  # errors that already name the manifest key
        self.asked: set[str] = {"kind", "unit"}  # the keys the kind read: any other key is a typo or another kind's

    def error(self, key: str, problem: str) -> GraphcalError:
        """The error for one of the entry's keys (``key`` without the ``target.`` prefix)."""
        exc = self.where.error(f"{self.key}.{key}" if key else self.key, problem)
        self.issued.append(exc)
        return exc

    def has(self, key: str) -> bool:
        self.asked.add(key)
        return self.spec.get(key) is not None

    def unread(self) -> list[str]:
        """The entry's keys the kind has not asked for (so far), sorted."""
        return sorted(str(k) for k in self.spec if k not in self.asked)

    def _value(self, key: str) -> Any:
        v = self.spec[key]
        if key in getattr(self.cls, "manifest_lengths", ()):
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise self.error(key, f"must be a length, got {v!r}")
            return float(v) * self.scale
        return v

    def need(self, *keys: str) -> list:
        """The values of required keys (lengths in metres); the error names the first missing key."""
        missing = [k for k in keys if not self.has(k)]
        if missing:
            import difflib  # (only for a misspelt key: its import costs as much as the registry's)

            near = difflib.get_close_matches(missing[0], self.unread(), n=1)
            typo = f"; the entry has {near[0]!r}: a typo?" if near else ""
            raise self.error(missing[0], f"is required for a {self.cls.manifest_kind} ({self.cls.manifest_keys}){typo}")
        return [self._value(k) for k in keys]

    def get(self, key: str, default: Any = None) -> Any:
        """An optional key's value (a length in metres), or ``default``."""
        return self._value(key) if self.has(key) else default

    def path(self, key: str) -> Path:
        """A required path, relative to the data set's folder."""
        (value,) = self.need(key)
        if not isinstance(value, str):
            raise self.error(key, f"must be a path, got {value!r}")
        return self.folder / value


def plate_from_manifest(spec: Any, where: ErrorPlace | None = None, folder: Path | None = None, key: str = "target"):
    """A calibration object from a manifest's ``target`` entry, by its registered ``kind``.

    Parameters
    ----------
    spec : Mapping
        ``{kind, unit, ...the kind's keys}`` (:data:`PLATE_KINDS`; lengths in ``unit``).
    where : object with ``error(key, problem)``, optional
        Builds the errors, e.g. one naming the manifest file (default: InputError naming ``manifest target.X``).
    folder : pathlib.Path, optional
        Where the entry's relative paths start (a HALCON ``.descr`` file).

    Returns
    -------
    CalibrationObject
        Lengths in metres.

    Raises
    ------
    GraphcalError
        From ``where``: an unknown kind, a missing or bad unit, a missing key, a value the plate refuses (the
        key as the plate names it); FileFormatError for a file that does not parse.
    """
    cls = check_plate_entry(spec, where, key)
    entry = PlateEntry(spec, cls, where, folder, key)
    try:
        plate = cls.from_manifest(entry)
    except InputError as exc:
        if isinstance(exc, FileFormatError) or any(exc is e for e in entry.issued):
            raise
        # The plate's own check (e.g. "cols, rows: a 8 x 4 chessboard looks the same ..."), under the entry's key
        # (``target.square`` when the plate names one of the entry's keys).
        if exc.parameter in entry.spec:
            raise entry.error(exc.parameter, exc.problem) from None
        raise entry.error("", str(exc)) from None
    unread = entry.unread()
    if unread:  # a misspelt optional key would otherwise change the plate silently
        raise entry.error(
            unread[0],
            f"is not a key of a {cls.manifest_kind}, or not one it reads with the keys given (a {cls.manifest_kind} "
            f"reads kind, unit, {cls.manifest_keys})",
        )
    return plate
