"""Fault classes of stream data (issue 18): the usual input mistakes, named before the fine alignment.

Each row writes a small synthetic stream data set (graphcal.streams.simulate: robot.csv, target.csv and
graphcal.yaml; 8 s, robot 60 Hz, camera 15 Hz, true offset +40 ms) into a fresh folder and declares one thing wrong
in the manifest. The chain test at the coarse offset (graphcal.datasets.stream_mistakes) must name the key to
change, from ``check`` and ``calibrate`` alike, in seconds (the fine alignment and the calibration are not reached).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT
from graphcal.streams.simulate import make_streams, write_stream_folder

_STREAMS: dict = {}


def _streams(setup: str = "moving"):
    if setup not in _STREAMS:
        _STREAMS[setup] = make_streams(2, setup=setup, duration=8.0, offset=0.04, robot_rate=60.0, camera_rate=15.0)
    return _STREAMS[setup]


def _edited(f: Path, line: str, old: str, new: str, setup: str = "moving") -> Path:
    """The stream set with ``old`` replaced by ``new`` on the manifest's line starting ``line``."""
    d = write_stream_folder(_streams(setup), f / "streams")
    manifest = d / "graphcal.yaml"
    lines = manifest.read_text().splitlines()
    hits = [i for i, ln in enumerate(lines) if ln.startswith(line) and old in ln]
    assert len(hits) == 1, (line, old, lines)
    lines[hits[0]] = lines[hits[0]].replace(old, new)
    manifest.write_text("\n".join(lines) + "\n")
    return d


def _calibrate(d: Path, f: Path) -> list:
    return ["calibrate", d, "--out", f / "r", "--no-report", "--no-cross-check"]


def _check(d: Path, f: Path) -> list:
    return ["check", d]


def _row(name, line, old, new, phrase, command=_calibrate, setup="moving") -> Fault:
    return Fault(name, lambda f: command(_edited(f, line, old, new, setup), f), EXIT_INPUT, "InputMistakeError",
                 phrase)  # fmt: skip


FAULTS = [
    _row(
        "target stream's direction flipped",
        "target_poses",
        "transform: cam_H_target",
        "transform: target_H_cam",
        ("target_poses.transform: cam_H_target", "the chain closes to"),
    ),
    _row(
        "target stream's direction flipped (check)",
        "target_poses",
        "transform: cam_H_target",
        "transform: target_H_cam",
        "target_poses.transform: cam_H_target",
        command=_check,
    ),
    _row(
        "target stream's quaternion order",
        "target_poses",
        "quaternion_order: xyzw",
        "quaternion_order: wxyz",
        ("target_poses.quaternion_order", "set target_poses.quaternion_order: xyzw"),
    ),
    _row(
        "target stream's quaternion order (check)",
        "target_poses",
        "quaternion_order: xyzw",
        "quaternion_order: wxyz",
        "set target_poses.quaternion_order: xyzw",
        command=_check,
    ),
    _row(
        "robot stream's direction flipped",
        "robot_poses",
        "transform: base_H_tool",
        "transform: tool_H_base",
        ("robot_poses.transform", "set robot_poses.transform: base_H_tool"),
    ),
    _row(
        "robot stream's quaternion order",
        "robot_poses",
        "quaternion_order: xyzw",
        "quaternion_order: wxyz",
        ("robot_poses.quaternion_order", "set robot_poses.quaternion_order: xyzw"),
    ),
    _row(
        "robot stream's quaternion order (check)",
        "robot_poses",
        "quaternion_order: xyzw",
        "quaternion_order: wxyz",
        "set robot_poses.quaternion_order: xyzw",
        command=_check,
    ),
    _row(
        "robot stream in mm declared m",
        "robot_poses",
        "unit: m",
        "unit: mm",
        ("robot_poses.unit", "set robot_poses.unit: m"),
    ),
    _row(
        "target stream in mm declared m",
        "target_poses",
        "unit: m",
        "unit: mm",
        ("target_poses.unit", "set target_poses.unit: m"),
    ),
    # (Only a moving camera declared stationary: the simulator's stationary camera sits 5 cm from the robot's base,
    # nearer than the plate to the flange, and the size rule that tells the setup from the robot poses' direction
    # reads that as the direction, rightly for such a cell.)
    _row(
        "setup moving declared stationary",
        "setup",
        "setup: moving",
        "setup: stationary",
        ("setup or target_poses.transform", "set setup: moving"),
    ),
    _row(
        "setup moving declared stationary (check)",
        "setup",
        "setup: moving",
        "setup: stationary",
        ("setup or target_poses.transform", "set setup: moving"),
        command=_check,
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_stream_mistake(fault, tmp_path, capsys):
    start = time.perf_counter()
    check_fault(fault, tmp_path, capsys)
    # Named before the fine alignment: a few seconds on an idle machine; the bound leaves room for a loaded one.
    assert time.perf_counter() - start < 60


def test_the_streams_as_written_pass_the_chain_test(tmp_path):
    """No false alarm: the same streams, declared right, load (the fine alignment recovers the offset)."""
    from graphcal.datasets import load_dataset

    for setup in ("moving", "stationary"):
        s = _streams(setup)
        ds = load_dataset(write_stream_folder(s, tmp_path / setup))
        assert abs(ds.time_alignment.seconds - s.offset) < 2e-3
