"""The plate registry: every plate kind declares its manifest name and keys and is built from a manifest entry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graphcal.datasets import TARGET_KINDS, make_target
from graphcal.datasets.keys import ManifestPlace
from graphcal.errors import FileFormatError, InputError
from graphcal.plates import (
    PLATE_KINDS,
    AprilTag,
    AsymmetricCircleGrid,
    CharucoBoard,
    Chessboard,
    HalconCaltab,
    PlateEntry,
    SymmetricCircleGrid,
    plate_from_manifest,
    register_plate,
)

# One good entry per kind (lengths in mm), the class it builds, a length it holds in metres, and a required key.
ENTRIES = {
    "chessboard": ({"cols": 9, "rows": 6, "square": 26.2}, Chessboard, ("square", 0.0262), "square"),
    "halcon_caltab": (
        {"x_num": 7, "y_num": 7, "mark_dist": 12.5, "diameter_ratio": 0.5},
        HalconCaltab,
        ("mark_dist", 0.0125),
        "diameter_ratio",
    ),
    "asymmetric_circle_grid": (
        {"cols": 4, "rows": 11, "spacing": 20.0, "diameter": 10.0},
        AsymmetricCircleGrid,
        ("spacing", 0.02),
        "diameter",
    ),
    "modified_circle_grid": (
        {"rows": 10, "cols": 10, "spacing": 25.4, "diameter": 10.0, "big_dot_diameter": 20.0},
        SymmetricCircleGrid,
        ("big_dot_diameter", 0.02),
        "big_dot_diameter",
    ),
    "charuco": (
        {"squares_x": 5, "squares_y": 7, "square": 36.195, "marker": 18.256, "dictionary": 10},
        CharucoBoard,
        ("marker", 0.018256),
        "marker",
    ),
    "apriltag": ({"family": "36h11", "id": 10, "size": 48.0}, AprilTag, ("size", 0.048), "id"),
}


def test_every_registered_kind_is_tested_and_documented():
    # Kinds registered elsewhere in the session (docs/datasets.md's own kind, for one) are not graphcal's.
    built_in = {kind for kind, cls in PLATE_KINDS.items() if cls.__module__.startswith("graphcal.plates.")}
    assert built_in == set(ENTRIES) and set(PLATE_KINDS) == set(TARGET_KINDS)
    for kind in built_in:
        cls = PLATE_KINDS[kind]
        assert cls.manifest_kind == kind and TARGET_KINDS[kind] == cls.manifest_keys
        assert set(cls.manifest_lengths) <= set(ENTRIES[kind][0]) | {"margin"}


@pytest.mark.parametrize("kind", sorted(ENTRIES))
def test_each_kind_is_built_from_a_manifest_entry(kind):
    keys, cls, (attribute, metres), _ = ENTRIES[kind]
    plate = plate_from_manifest({"kind": kind, **keys, "unit": "mm"})
    assert type(plate) is cls
    assert getattr(plate, attribute) == pytest.approx(metres, rel=1e-12)
    again = make_target(
        {"kind": kind, **{k: v / 1000 if k in cls.manifest_lengths else v for k, v in keys.items()}, "unit": "m"}
    )
    np.testing.assert_allclose(again.points, plate.points, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", sorted(ENTRIES))
def test_a_bad_entry_names_the_key(kind, tmp_path):
    keys, _, _, required = ENTRIES[kind]
    entry = {"kind": kind, **{k: v for k, v in keys.items() if k != required}, "unit": "mm"}
    with pytest.raises(InputError, match=rf"^manifest target\.{required}: is required for a {kind} \("):
        plate_from_manifest(entry)
    # With the manifest's file, the error names the file and the key.
    manifest = tmp_path / "graphcal.yaml"
    with pytest.raises(FileFormatError, match=rf"graphcal.yaml: target\.{required}: is required"):
        make_target(entry, tmp_path, ManifestPlace(manifest))
    with pytest.raises(InputError, match=r"target\.unit: is required \('m' or 'mm'\)"):
        plate_from_manifest({"kind": kind, **keys})
    with pytest.raises(InputError, match=r"target\.unit: must be 'm' or 'mm', got 'inch'"):
        plate_from_manifest({"kind": kind, **keys, "unit": "inch"})


def test_unknown_kinds_values_and_the_plates_own_checks():
    with pytest.raises(
        InputError, match=r"target\.kind: must be one of apriltag, asymmetric_circle_grid, .*'dartboard'"
    ):
        plate_from_manifest({"kind": "dartboard", "unit": "m"})
    with pytest.raises(InputError, match=r"target\.square: must be a length, got 'big'"):
        plate_from_manifest({"kind": "chessboard", "cols": 9, "rows": 6, "square": "big", "unit": "m"})
    with pytest.raises(InputError, match=r"^manifest target: cols, rows: a 8 x 6 chessboard looks the same"):
        plate_from_manifest({"kind": "chessboard", "cols": 8, "rows": 6, "square": 0.02, "unit": "m"})


def test_a_halcon_descr_file_needs_no_unit(tmp_path):
    HalconCaltab(5, 6, 0.01, 0.5).write_descr(tmp_path / "plate.descr")
    plate = make_target({"kind": "halcon_caltab", "file": "plate.descr"}, tmp_path)
    assert (plate.cols, plate.rows) == (5, 6) and plate.mark_dist == pytest.approx(0.01)
    with pytest.raises(InputError, match=r"target.file: .*plate2.descr: no such file"):
        make_target({"kind": "halcon_caltab", "file": "plate2.descr"}, tmp_path)


def test_a_kind_of_ones_own_registers_itself():
    @register_plate
    class TinyChessboard(Chessboard):
        manifest_kind = "tiny_chessboard_for_a_test"
        manifest_keys = "square (3 x 2 inner corners)"
        manifest_lengths = ("square",)

        @classmethod
        def from_manifest(cls, entry: PlateEntry):
            (square,) = entry.need("square")
            return cls(3, 2, square)

    try:
        plate = plate_from_manifest({"kind": "tiny_chessboard_for_a_test", "square": 5, "unit": "mm"}, folder=Path("."))
        assert isinstance(plate, TinyChessboard) and plate.square == pytest.approx(0.005)
        assert "tiny_chessboard_for_a_test" in TARGET_KINDS
        with pytest.raises(InputError, match="already the kind of TinyChessboard"):

            @register_plate
            class Other(Chessboard):
                manifest_kind = "tiny_chessboard_for_a_test"
                from_manifest = TinyChessboard.from_manifest

        with pytest.raises(InputError, match="manifest_kind"):
            register_plate(type("NoKind", (Chessboard,), {}))
    finally:
        PLATE_KINDS.pop("tiny_chessboard_for_a_test", None)
