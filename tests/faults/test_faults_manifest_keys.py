"""Manifest entries: a misspelt key inside robot_poses, camera or target is refused by name, not silently ignored
(``camera: {..., modle: division}`` used to load a pinhole camera; ``unti: mm`` kept the unit's default), and the
camera entry's own mistakes name ``camera.file`` (a missing file; another camera's file, which failed every image
one by one).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _typo_in_robot_poses(f: Path):
    _edit(f / "moving/graphcal.yaml", "unit: m,", "unti: m,")
    return ["check", f / "moving"]


def _typo_in_camera(f: Path):
    _edit(f / "moving/graphcal.yaml", "file: camera.dat}", "file: camera.dat, modle: division}")
    return ["check", f / "moving"]


def _another_formats_key(f: Path):
    _edit(f / "moving/graphcal.yaml", "unit: m,", "unit: m, quaternion_order: wxyz,")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _typo_in_target(f: Path):
    _edit(f / "moving/graphcal.yaml", "file: caltab.descr}", "file: caltab.descr, diamter_ratio: 0.5}")
    return ["check", f / "moving"]


def _typo_in_a_required_target_key(f: Path):
    _edit(
        f / "moving/graphcal.yaml",
        "{kind: halcon_caltab, file: caltab.descr}",
        "{kind: chessboard, cols: 7, rows: 6, sqare: 20, unit: mm}",
    )
    return ["check", f / "moving"]


def _missing_camera_file(f: Path):
    (f / "moving/camera.dat").unlink()
    return ["check", f / "moving"]


def _another_cameras_file(f: Path):
    _edit(f / "moving/camera.dat", "imgw:\t1280;", "imgw:\t1920;")
    return ["check", f / "moving"]


FAULTS = [
    Fault(
        "robot_poses: unti", _typo_in_robot_poses, EXIT_INPUT, "FileFormatError", ("robot_poses.unti", "is not a key")
    ),
    Fault("camera: modle", _typo_in_camera, EXIT_INPUT, "FileFormatError", ("camera.modle", "is not a key")),
    Fault(
        "robot_poses: another format's key",
        _another_formats_key,
        EXIT_INPUT,
        "FileFormatError",
        ("robot_poses.quaternion_order", "format halcon_pose"),
    ),
    Fault(
        "target: diamter_ratio",
        _typo_in_target,
        EXIT_INPUT,
        "FileFormatError",
        ("target.diamter_ratio", "is not a key"),
    ),
    Fault(
        "target: sqare for square",
        _typo_in_a_required_target_key,
        EXIT_INPUT,
        "FileFormatError",
        ("target.square", "is required", "'sqare': a typo?"),
    ),
    Fault("camera: no such file", _missing_camera_file, EXIT_INPUT, "FileFormatError", ("camera.dat", "camera.file")),
    Fault(
        "camera: another camera's file",
        _another_cameras_file,
        EXIT_INPUT,
        "FileFormatError",
        ("camera.file: does not belong to these images", "every image is 1280 x 1024 pixels but the camera is 1920"),
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
