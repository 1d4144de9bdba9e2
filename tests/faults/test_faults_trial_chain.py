"""Fault classes of a new-user trial (session 8): the messages about input mistakes, through the command line on the
demo's 6-image sets. A camera file of another focal length (named after the plate, with both numbers: B2), KUKA
angles read as another Euler order (the order that closes named: B4), two swapped robot poses (named by both
commands: B6, B7), three images (few rotated pairs: ask for more poses, C)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_CHECK, EXIT_DIAGNOSED, EXIT_INPUT, EXIT_OK
from graphcal.datasets.readers import EulerConvention, write_controller_table
from graphcal.io.pose_files import read_halcon_pose_file
from graphcal.pose import halcon_pose_to_matrix

MOVING = "moving"
IME = "InputMistakeError"


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _run(f: Path, command: str, setup: str = MOVING) -> list:
    if command == "check":
        return ["check", f / setup]
    return ["calibrate", f / setup, "--out", f / "r", "--no-report"]


def _focal_3_percent_long(command: str, setup: str = MOVING):
    """The camera file's Focus 12 mm x 1.03 (a camera calibrated for another lens or zoom)."""

    def build(f: Path):
        _edit(f / setup / "camera.dat", "Focus:foc:\t0.012;", "Focus:foc:\t0.01236;")
        return _run(f, command, setup)

    return build


def _kuka_read_as_xyz(command: str):
    """The demo's poses as KUKA angles (axes zyx, intrinsic) in a table declared ``euler, axes: xyz``."""

    def build(f: Path):
        d = f / MOVING
        poses = np.array(
            [halcon_pose_to_matrix(read_halcon_pose_file(d / f"robot_poses/base_H_tool-{i}.dat")) for i in range(1, 7)]
        )
        write_controller_table(d / "poses.csv", poses, "euler", unit="m", euler=EulerConvention("zyx", True, True))
        m = yaml.safe_load((d / "graphcal.yaml").read_text())
        m["robot_poses"] = {"format": "euler", "file": "poses.csv", "unit": "m", "axes": "xyz", "intrinsic": True,
                            "degrees": True, "transform": "base_H_tool"}  # fmt: skip
        (d / "graphcal.yaml").write_text(yaml.safe_dump(m, sort_keys=False))
        return _run(f, command)

    return build


def _swapped(command: str):
    """Robot pose files 2 and 5 swapped."""

    def build(f: Path):
        a, b = (f / MOVING / f"robot_poses/base_H_tool-{i}.dat" for i in (2, 5))
        ta, tb = a.read_text(), b.read_text()
        a.write_text(tb)
        b.write_text(ta)
        return _run(f, command)

    return build


def _three_images(command: str):
    def build(f: Path):
        _edit(f / MOVING / "graphcal.yaml", "indices: [1, 2, 3, 4, 5, 6]", "indices: [1, 2, 3]")
        return _run(f, command)

    return build


FAULTS = [
    Fault("focal length 3 % long: calibrate names the plate, then the camera file", _focal_3_percent_long("calibrate"),
          EXIT_INPUT, IME, ("smaller than declared", "or else the camera file's focal length is", "% too long",
                            "another lens")),
    Fault("focal length 3 % long: check says the same", _focal_3_percent_long("check"), EXIT_CHECK, None,
          ("smaller than declared", "focal length")),
    Fault("focal length 3 % long, stationary", _focal_3_percent_long("calibrate", "stationary"), EXIT_INPUT, IME,
          ("focal length", "another lens")),
    Fault("KUKA angles read as euler xyz: calibrate names axes zyx", _kuka_read_as_xyz("calibrate"), EXIT_INPUT, IME,
          ("robot_poses.axes", "set robot_poses.axes: zyx and robot_poses.intrinsic: true")),
    Fault("KUKA angles read as euler xyz: check names axes zyx", _kuka_read_as_xyz("check"), EXIT_CHECK, None,
          "set robot_poses.axes: zyx"),
    Fault("two swapped robot poses: check names both images", _swapped("check"), EXIT_CHECK, None,
          ("image-2.png", "image-5.png", "belongs to another image")),
    Fault("two swapped robot poses: calibrate names them", _swapped("calibrate"), EXIT_DIAGNOSED, None,
          ("images/image-2.png, images/image-5.png do not fit the others", "input-pose check names them",
           "\"status\": \"untrusted\"")),
    Fault("three images: check asks for more poses", _three_images("check"), EXIT_CHECK, None,
          ("3 of 3 pose pairs", "add more robot poses")),
    Fault("three images: calibrate calibrates, with the same warning", _three_images("calibrate"), EXIT_OK, None,
          "add more robot poses"),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
