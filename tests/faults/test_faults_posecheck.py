"""Fault classes of the input checks (issue 14, items 3 and 5): images that do not match their robot poses (swapped,
a bad pose, a copied image), images that repeat a pose, and healthy sets that stay quiet; units in the messages."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_CHECK, EXIT_DIAGNOSED, EXIT_INPUT, EXIT_OK
from graphcal.io.pose_files import read_halcon_pose_file, write_halcon_pose_file
from graphcal.pose import halcon_pose_to_matrix, matrix_to_halcon_pose, rotation_about_axis

#: What ``graphcal calibrate`` exits with when a diagnostic has severity 'error' (repeated poses).
CALIBRATE_WITH_ERRORS = EXIT_DIAGNOSED


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _swap(a: Path, b: Path) -> None:
    tmp = a.with_suffix(".swap")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


def _bad_pose(f: Path, setup: str = "moving", image: int = 3, deg: float = 5.0, mm: float = 20.0) -> None:
    """Robot pose ``image`` (1-based file number) turned by ``deg`` about a fixed tool axis and shifted by ``mm``."""
    path = f / setup / "robot_poses" / f"base_H_tool-{image}.dat"
    h = halcon_pose_to_matrix(read_halcon_pose_file(path))
    delta = np.eye(4)
    delta[:3, :3] = rotation_about_axis(np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0), math.radians(deg))
    delta[:3, 3] = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0) * mm / 1000.0
    write_halcon_pose_file(matrix_to_halcon_pose(h @ delta), path, overwrite=True)


def _swapped_images(setup: str):
    def build(f: Path):
        _swap(f / setup / "images/image-2.png", f / setup / "images/image-5.png")
        return ["check", f / setup]

    return build


def _bad_pose_check(f: Path):
    _bad_pose(f)
    return ["check", f / "moving"]


def _bad_pose_halcon_tolerances(f: Path):
    _bad_pose(f, deg=15.0, mm=50.0)
    return ["check", f / "moving", "--rotation-tolerance", "2.86", "--translation-tolerance", "5"]


def _repeated_indices(command: str):
    def build(f: Path):
        _edit(f / "moving/graphcal.yaml", "indices: [1, 2, 3, 4, 5, 6]", "indices: [1, 1, 1, 1, 2, 2, 2, 3, 3]")
        if command == "check":
            return ["check", f / "moving"]
        return ["calibrate", f / "moving", "--out", f / "r", "--no-report", "--no-cross-check"]

    return build


def _copied_image(f: Path):
    # calibrate cannot start on these six images (no start values fit the copy): issue 14 item 4's diagnosis.
    shutil.copy(f / "moving/images/image-1.png", f / "moving/images/image-4.png")
    return ["check", f / "moving"]


def _copied_pose_file(f: Path):
    shutil.copy(f / "stationary/robot_poses/base_H_tool-1.dat", f / "stationary/robot_poses/base_H_tool-6.dat")
    return ["check", f / "stationary"]


def _healthy(setup: str):
    return lambda f: ["check", f / setup]


def _negative_tolerance(f: Path):
    return ["check", f / "moving", "--rotation-tolerance", "-1"]


REPEATED = "3 groups of images repeat a robot pose each (within 0.05 mm and 0.01 deg"
QUIET = ('"diagnostics": []', '"problems": []')  # check --json: no finding at all
LISTED = (
    "images/image-1.png, images/image-1.png, images/image-1.png, images/image-1.png (one image file listed 4 times)"
)

FAULTS = [
    Fault(
        "two images swapped (moving): check names both",
        _swapped_images("moving"),
        EXIT_CHECK,
        None,
        ("robot pose of image images/image-2.png disagrees", "robot pose of image images/image-5.png disagrees"),
    ),
    Fault(
        "two images swapped (stationary): check names both",
        _swapped_images("stationary"),
        EXIT_CHECK,
        None,
        ("robot pose of image images/image-2.png disagrees", "robot pose of image images/image-5.png disagrees"),
    ),
    Fault(
        "one robot pose 5 deg / 20 mm off: check names its image, in deg and mm",
        _bad_pose_check,
        EXIT_CHECK,
        None,
        ("robot pose of image images/image-3.png disagrees", " deg in screw angle and ", " mm along the screw axis"),
    ),
    Fault(
        "HALCON's tolerances given: its pair warnings, in deg and mm",
        _bad_pose_halcon_tolerances,
        EXIT_CHECK,
        None,
        (
            "Inconsistent pose pair (images/image-1.png,images/image-3.png)",
            " deg, translations along the screw axis by ",
        ),
    ),
    Fault("repeated indices: check names the groups", _repeated_indices("check"), EXIT_CHECK, None, (REPEATED, LISTED)),
    Fault(
        "repeated indices: calibrate names the groups",
        _repeated_indices("calibrate"),
        CALIBRATE_WITH_ERRORS,
        None,
        (REPEATED, LISTED),
    ),
    Fault(
        "an image copied over another: check names both files",
        _copied_image,
        EXIT_CHECK,
        None,
        ("Image files images/image-1.png, images/image-4.png hold the same picture", "image images/image-4.png"),
    ),
    Fault(
        "a robot pose file copied to another name: check names the repeat",
        _copied_pose_file,
        EXIT_CHECK,
        None,
        ("Images images/image-1.png, images/image-6.png repeat one robot pose", "robot pose of image images/image-6"),
    ),
    Fault("a healthy moving set: check is quiet", _healthy("moving"), EXIT_OK, None, QUIET),
    Fault("a healthy stationary set: check is quiet", _healthy("stationary"), EXIT_OK, None, QUIET),
    Fault("a negative tolerance", _negative_tolerance, EXIT_INPUT, "InputError", ("--rotation-tolerance", "-1")),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
