"""The usual input mistakes (issue 14, item 4): `check` names each with the manifest key to change and exits 4,
`calibrate` refuses with the same cause (InputMistakeError, exit 2); a healthy set is blamed for nothing.

Every row makes one mistake in a copy of the 6-image demo data set (tests/faults/conftest.py) and runs both commands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_CHECK, EXIT_INPUT, EXIT_OK
from graphcal.io.pose_files import read_halcon_pose_file
from graphcal.pose import halcon_pose_to_matrix
from graphcal.transforms import rotation_to_quaternion_wxyz

INDICES = range(1, 7)  # the demo's pose files base_H_tool-1.dat ... -6.dat, images image-1.png ... -6.png


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _pose_file(folder: Path, i: int) -> Path:
    return folder / f"robot_poses/base_H_tool-{i}.dat"


def _permute_poses(folder: Path, source) -> None:
    """Pose file i gets the content of pose file source(i)."""
    texts = {i: _pose_file(folder, i).read_text() for i in INDICES}
    for i in INDICES:
        _pose_file(folder, i).write_text(texts[source(i)])


# ---------------------------------------------------------------------------------------------- the mistakes
def unit_mm(d: Path) -> None:  # the files hold metres
    _edit(d / "graphcal.yaml", "unit: m,", "unit: mm,")


def tool_H_base(d: Path) -> None:  # the files hold base_H_tool
    _edit(d / "graphcal.yaml", "transform: base_H_tool", "transform: tool_H_base")


def setup_stationary(d: Path) -> None:
    _edit(d / "graphcal.yaml", "setup: moving", "setup: stationary")


def setup_moving(d: Path) -> None:
    _edit(d / "graphcal.yaml", "setup: stationary", "setup: moving")


def _inline_plate(d: Path, mark_dist: float, unit: str) -> None:
    # The demo's caltab.descr inline: 7 x 7 marks, 12.5 mm apart, diameter half of that.
    _edit(d / "graphcal.yaml", "target: {kind: halcon_caltab, file: caltab.descr}",
          f"target: {{kind: halcon_caltab, x_num: 7, y_num: 7, mark_dist: {mark_dist}, diameter_ratio: 0.5, "
          f"unit: {unit}}}")  # fmt: skip


def mark_dist_wrong_unit(d: Path) -> None:
    _inline_plate(d, 12.5, "m")  # 12.5 mm written with unit m


def square_size(d: Path) -> None:
    _inline_plate(d, 12.0, "mm")  # the printed plate's 12.5 mm declared as 12 mm (the 25 for 26.2 mm)


def radians(d: Path) -> None:
    """Every pose file's rotation values written in radians (HALCON pose files hold degrees)."""
    for i in INDICES:
        path = _pose_file(d, i)
        lines = []
        for line in path.read_text().splitlines():
            if line.startswith("r "):
                line = "r " + " ".join(f"{math.radians(float(v)):.12g}" for v in line.split()[1:])
            lines.append(line)
        path.write_text("\n".join(lines) + "\n")


def quaternion_order(d: Path) -> None:
    """The poses as one CSV of x, y, z, qw, qx, qy, qz (scalar first), declared scalar last."""
    rows = []
    for i in INDICES:
        h = halcon_pose_to_matrix(read_halcon_pose_file(_pose_file(d, i)))
        rows.append(", ".join(f"{v:.12g}" for v in np.r_[h[:3, 3], rotation_to_quaternion_wxyz(h[:3, :3])]))
    (d / "robot_poses/poses.csv").write_text("\n".join(rows) + "\n")
    _edit(d / "graphcal.yaml", "robot_poses: {format: halcon_pose, files: 'robot_poses/base_H_tool-{i}.dat', unit: m,",
          "robot_poses: {format: csv_position_quaternion, file: robot_poses/poses.csv, quaternion_order: xyzw, "
          "time_column: false, unit: m,")  # fmt: skip


def one_bad_pose(d: Path) -> None:
    _permute_poses(d, lambda i: 5 if i == 3 else i)  # image-3's pose file holds image-5's pose


def pairing_reversed(d: Path) -> None:
    _permute_poses(d, lambda i: 7 - i)


def pairing_shifted(d: Path) -> None:
    _permute_poses(d, lambda i: i % 6 + 1)  # pose file i holds pose i + 1


def poses_identical(d: Path) -> None:
    _permute_poses(d, lambda i: 1)


def healthy(d: Path) -> None:
    pass


# ---------------------------------------------------------------------------------------------- the rows
def _rows(name: str, mutate, phrases: tuple, setup: str = "moving") -> list[Fault]:
    """The mistake through `check` (exit 4, the finding) and through `calibrate` (refused, exit 2)."""

    def check(f: Path):
        mutate(f / setup)
        return ["check", f / setup]

    def calibrate(f: Path):
        mutate(f / setup)
        return ["calibrate", f / setup, "--out", f / "r", "--no-report", "--no-cross-check"]

    return [
        Fault(f"check: {name}", check, EXIT_CHECK, None, ("input-mistake", *phrases)),
        Fault(f"calibrate: {name}", calibrate, EXIT_INPUT, "InputMistakeError", phrases),
    ]


FAULTS = [
    *_rows("unit mm on metre files", unit_mm, ("robot_poses.unit", "look like metres", "set robot_poses.unit: m")),
    *_rows(
        "mark_dist in the wrong unit",
        mark_dist_wrong_unit,
        ("target.unit", "look like millimetres", "set target.unit: mm"),
    ),  # fmt: skip
    *_rows("radians declared as degrees", radians, ("robot_poses.files", "look like radians")),
    *_rows(
        "quaternions wxyz declared xyzw",
        quaternion_order,
        ("robot_poses.quaternion_order", "set robot_poses.quaternion_order: wxyz"),
    ),  # fmt: skip
    *_rows("one bad pose", one_bad_pose, ("robot_poses.files", "robot pose of images/image-3.png does not fit")),
    *_rows("pairing reversed", pairing_reversed, ("reverse order", "indices")),
    *_rows("pairing shifted by one", pairing_shifted, ("shifted by one", "indices")),
    *_rows("all pose files identical", poses_identical, ("every robot pose is the same", "robot_poses.files")),
    *_rows(
        "a wrong square size (12 mm for 12.5)",
        square_size,
        ("target.mark_dist", "4.2 % larger", "set target.mark_dist: 12.5 mm"),
    ),  # fmt: skip
    *_rows(
        "tool_H_base poses declared base_H_tool",
        tool_H_base,
        ("robot_poses.transform", "set robot_poses.transform: base_H_tool"),
    ),  # fmt: skip
    *_rows(
        "tool_H_base poses, stationary camera",
        tool_H_base,
        ("robot_poses.transform", "set robot_poses.transform: base_H_tool"),
        setup="stationary",
    ),  # fmt: skip
    *_rows("a moving camera declared stationary", setup_stationary, ("set setup: moving",)),
    *_rows("a stationary camera declared moving", setup_moving, ("set setup: stationary",), setup="stationary"),
    Fault(
        "check: a healthy data set", lambda f: ["check", f / "moving"], EXIT_OK, None, "no mistake to look for"
    ),  # fmt: skip
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
