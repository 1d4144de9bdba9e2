"""A manifest's ``target`` entry: the plate kinds are looked up in the plates' registry, not listed here.

Each plate class in :mod:`graphcal.plates` declares its manifest name, its keys and how it is built
(:mod:`graphcal.plates.registry`); a new kind registers itself and is at once usable in a manifest.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path

import graphcal.plates  # noqa: F401  (registers the built-in plate kinds)
from graphcal.datasets.keys import ManifestPlace
from graphcal.plates.registry import PLATE_KINDS, plate_from_manifest

__all__ = ["TARGET_KINDS", "make_target"]


class _TargetKinds(Mapping):
    """The registered plate kinds (``target.kind``, sorted) -> their documented keys; follows the registry."""

    def __getitem__(self, kind: str) -> str:
        return PLATE_KINDS[kind].manifest_keys

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(PLATE_KINDS))

    def __len__(self) -> int:
        return len(PLATE_KINDS)

    def __repr__(self) -> str:
        return repr(dict(self))


#: Plate kinds of a manifest's ``target`` -> their keys (docs/datasets.md, "Targets").
TARGET_KINDS: Mapping[str, str] = _TargetKinds()


def make_target(spec: Mapping, root: Path | None = None, where: ManifestPlace | None = None):
    """A calibration object from a manifest's ``target`` entry (lengths converted to metres).

    Parameters
    ----------
    spec : Mapping
        ``{kind, unit, ...}``: a kind of :data:`TARGET_KINDS` and its keys, lengths in ``unit``.
    root : pathlib.Path, optional
        Where a relative path of the entry starts (a HALCON ``.descr``); default the current directory.
    where : ManifestPlace, optional
        Names the manifest file in the errors (default: InputError naming the key).

    Returns
    -------
    CalibrationObject
    """
    return plate_from_manifest(spec, where or ManifestPlace(None), folder=root)
