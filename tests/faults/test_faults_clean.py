"""Fault classes that were clean before issue 14 and stay clean: missing and malformed inputs, bad option values."""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_EXISTS, EXIT_INPUT, EXIT_OK


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _missing_folder(f: Path):
    return ["calibrate", f / "nothere", "--out", f / "r"]


def _empty_folder(f: Path):
    (f / "empty").mkdir()
    return ["calibrate", f / "empty", "--out", f / "r"]


def _missing_pose_file(f: Path):
    (f / "moving/robot_poses/base_H_tool-2.dat").unlink()
    return ["calibrate", f / "moving", "--out", f / "r"]


def _nan_pose(f: Path):
    pose = f / "moving/robot_poses/base_H_tool-2.dat"
    lines = pose.read_text().splitlines()
    pose.write_text("\n".join("t nan 0 0" if ln.startswith("t ") else ln for ln in lines) + "\n")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _unknown_unit(f: Path):
    _edit(f / "moving/graphcal.yaml", "unit: m,", "unit: furlong,")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _unknown_setup(f: Path):
    _edit(f / "moving/graphcal.yaml", "setup: moving", "setup: sideways")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _bad_yaml(f: Path):
    (f / "moving/graphcal.yaml").write_text("graphcal_dataset: 1\nsetup: [moving\n")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _bad_option_value(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--robust", "bogus"]


def _earlier_result(f: Path):
    (f / "r").mkdir()
    (f / "r/result.json").write_text("{}")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _good(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-report"]


FAULTS = [
    Fault("missing data-set folder", _missing_folder, EXIT_INPUT, "InputError", "no such data-set folder"),
    Fault("empty data-set folder", _empty_folder, EXIT_INPUT, "InputError", "is empty"),
    Fault("a missing pose file", _missing_pose_file, EXIT_INPUT, "FileFormatError", "base_H_tool-2.dat"),
    Fault("a NaN in a pose", _nan_pose, EXIT_INPUT, "FileFormatError", "base_H_tool-2.dat"),
    Fault("an unknown length unit", _unknown_unit, EXIT_INPUT, "FileFormatError", ("robot_poses.unit", "furlong")),
    Fault("an unknown setup", _unknown_setup, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "sideways")),
    Fault("malformed YAML", _bad_yaml, EXIT_INPUT, "FileFormatError", "graphcal.yaml"),
    Fault("a bad option value", _bad_option_value, EXIT_INPUT, "UsageError", "--robust"),
    Fault("an earlier result in the way", _earlier_result, EXIT_EXISTS, "OutputExistsError", "--force"),
    Fault("a good data set", _good, EXIT_OK, None, "tool_H_cam"),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
