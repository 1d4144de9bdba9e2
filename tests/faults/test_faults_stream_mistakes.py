"""Fault classes of stream data (issue 18): the usual input mistakes, named before the fine alignment.

Each row writes a small synthetic stream data set (graphcal.streams.simulate: robot.csv, target.csv and
graphcal.yaml; 8 s, robot 60 Hz, camera 15 Hz, true offset +40 ms) into a fresh folder and declares one thing wrong
in the manifest. The chain test at the coarse offset (graphcal.datasets.stream_mistakes) must name the key to
change, from ``check`` and ``calibrate`` alike, in seconds (the fine alignment and the calibration are not reached).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import gtsam
import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT
from graphcal.errors import InputError
from graphcal.streams import AlignmentOptions, PoseStream, align_streams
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


def _another_body(f: Path) -> list:
    """The target stream of a body that turns and slides against the tool (up to 23 deg, 10 cm): no mistake
    explains it, and the chain does not close."""
    s = _streams()
    t = s.target.times - s.target.times[0]
    wobble = [gtsam.Pose3(gtsam.Rot3.Rz(0.4 * np.sin(0.5 * ti)), np.array([0.1 * np.sin(0.3 * ti), 0.0, 0.0]))
              for ti in t]  # fmt: skip
    bent = np.array([p @ w.matrix() for p, w in zip(s.target.poses, wobble)])
    other = dataclasses.replace(s, target=PoseStream(s.target.times, bent, "target stream"))
    return _calibrate(write_stream_folder(other, f / "streams"), f)


FAULTS = [
    Fault(
        "target stream of another body",
        _another_body,
        EXIT_INPUT,
        "FileFormatError",
        ("target_poses: the robot and target streams do not fit one hand-eye chain", "none of the usual mistakes"),
    ),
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


def _robot_in_mm(f: Path) -> list:
    """The robot stream's positions written in millimetres, the manifest still saying metres."""
    d = write_stream_folder(_streams(), f / "streams")
    rows = [line.split(",") for line in (d / "robot.csv").read_text().splitlines()]
    scaled = [r[:1] + [repr(1000 * float(v)) for v in r[1:4]] + r[4:] if r[0][:1].isdigit() else r for r in rows]
    (d / "robot.csv").write_text("\n".join(",".join(r) for r in scaled) + "\n")
    return _check(d, f)


# Millimetres read as metres make every sample too fast for the speed limits: the unit is named, not the limits.
UNIT = [Fault("robot stream in mm declared m", _robot_in_mm, EXIT_INPUT, "FileFormatError",
              ("robot_poses.unit", "look like millimetres read as metres", "set robot_poses.unit: mm"))]  # fmt: skip


@pytest.mark.parametrize("fault", UNIT, ids=ids(UNIT))
def test_stream_unit_mistake(fault, tmp_path, capsys):
    check_fault(fault, tmp_path, capsys)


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


def test_align_streams_gives_up_at_once_on_a_chain_that_does_not_close():
    """The library's alignment (no manifest to name): a flipped target stream stops before the fine fit."""
    s = _streams()
    flipped = PoseStream(s.target.times, np.linalg.inv(s.target.poses), "target stream")
    start = time.perf_counter()
    with pytest.raises(InputError, match="streams: the robot and target streams do not fit one hand-eye chain"):
        align_streams("moving", s.robot, flipped, AlignmentOptions(search_range=(-0.5, 0.5)))
    assert time.perf_counter() - start < 30  # (about 0.5 s idle; before: the 24-start fit of the closed form)


def test_the_eth_set_with_its_target_stream_flipped_is_named(data_dir, tmp_path, capsys):
    """The real set: target_poses.transform flipped from the shipped manifest is named by `check` (it ran 5 min
    19 s and ended with exit 1 before; now about 5 s, 2 s of CPU)."""
    folder = data_dir / "ethz_robot_arm_real_timeseries"
    shipped = Path(__file__).parents[2] / "examples/datasets/ethz_robot_arm_real_timeseries.yaml"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    text = shipped.read_text()
    assert "transform: target_H_cam" in text
    manifest = tmp_path / "m.yaml"
    manifest.write_text(text.replace("transform: target_H_cam", "transform: cam_H_target"))
    phrases = ("setup or target_poses.transform", "target_poses.transform: target_H_cam")
    argv = ["check", folder, "--manifest", manifest]
    fault = Fault("ETH target stream flipped", lambda f: argv, EXIT_INPUT, "InputMistakeError", phrases)
    start = time.perf_counter()
    check_fault(fault, tmp_path, capsys)
    assert time.perf_counter() - start < 60
