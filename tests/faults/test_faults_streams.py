"""Fault classes of stream data (issue 18): time-stamped robot and target streams that graphcal aligns.

Each row writes a small synthetic stream data set (graphcal.streams.simulate: robot.csv, target.csv, graphcal.yaml
with ``time_alignment``) into a fresh folder and breaks one thing. The rows need no demo images: they use pytest's
``tmp_path``, not the ``folder`` fixture.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids
from _stream_sets import calibrate_argv as _argv
from _stream_sets import edit as _edit
from _stream_sets import stream_set as _set

from graphcal.cli import EXIT_INPUT, EXIT_OK


def _good(f: Path):
    return _argv(_set(f), f)


def _repeated_stamp(f: Path):
    d = _set(f)
    lines = (d / "robot.csv").read_text().splitlines()
    lines[10] = lines[9]  # a sample logged twice
    (d / "robot.csv").write_text("\n".join(lines) + "\n")
    return _argv(d, f)


def _reversed_range(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [0.5, -0.5]")
    return _argv(d, f)


def _unknown_key(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [-0.5, 0.5], max_speed: 1")
    return _argv(d, f)


def _offset_outside_range(f: Path):
    d = _set(f, offset=0.3)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [-0.1, 0.1]")
    return _argv(d, f)


def _other_epoch(f: Path):
    d = _set(f)
    lines = (d / "target.csv").read_text().splitlines()
    moved = []
    for ln in lines:
        t, rest = ln.split(",", 1)
        moved.append(f"{float(t) + 5000.0:.6f},{rest}")
    (d / "target.csv").write_text("\n".join(moved) + "\n")
    return _argv(d, f)


def _one_stream_untimed(f: Path):
    d = _set(f)
    rows = [ln.split(",", 1)[1].strip() for ln in (d / "robot.csv").read_text().splitlines()]
    (d / "robot.csv").write_text("\n".join(rows) + "\n")
    _edit(
        d / "graphcal.yaml",
        "time_column: true, file: robot.csv",
        "time_column: false, file: robot.csv",
    )
    return _argv(d, f)


def _limits_leave_nothing(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [-0.5, 0.5], max_rotation_speed_deg: 0.01")
    return _argv(d, f)


def _negative_limit(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [-0.5, 0.5], max_gap: -1")
    return _argv(d, f)


def _still_robot(f: Path):
    d = _set(f)
    rows = (d / "robot.csv").read_text().splitlines()
    first = rows[0].split(",", 1)[1]
    (d / "robot.csv").write_text("\n".join(f"{r.split(',', 1)[0]},{first}" for r in rows) + "\n")
    return _argv(d, f)


FAULTS = [
    Fault("streams calibrate", _good, EXIT_OK, None, ('"time_offset": {', '"sigma_seconds"', '"used_samples"')),
    Fault(
        "a robot stamp repeated",
        _repeated_stamp,
        EXIT_INPUT,
        "FileFormatError",
        ("graphcal.yaml: robot_poses: robot stream times: must increase strictly", "sample 10"),
    ),
    Fault(
        "search range reversed",
        _reversed_range,
        EXIT_INPUT,
        "FileFormatError",
        "time_alignment.search_range: must be [lowest, highest]",
    ),
    Fault(
        "unknown time_alignment key",
        _unknown_key,
        EXIT_INPUT,
        "FileFormatError",
        "time_alignment.max_speed: is not a key",
    ),
    Fault(
        "true offset outside the search range",
        _offset_outside_range,
        EXIT_INPUT,
        "FileFormatError",
        ("end of the search range", "widen the range"),
    ),
    Fault(
        "streams on different epochs",
        _other_epoch,
        EXIT_INPUT,
        "FileFormatError",
        ("overlap by less than 2 s at every offset", "different epochs"),
    ),
    Fault(
        "one stream without time stamps",
        _one_stream_untimed,
        EXIT_INPUT,
        "InputError",
        "one has time stamps and the other not",
    ),
    Fault(
        "limits that leave no sample",
        _limits_leave_nothing,
        EXIT_INPUT,
        "FileFormatError",
        ("only 0 camera samples can be paired", "faster than the speed limits"),
    ),
    Fault(
        "a negative limit",
        _negative_limit,
        EXIT_INPUT,
        "FileFormatError",
        "time_alignment.max_gap: must be a number > 0",
    ),
    Fault("a robot that never turns", _still_robot, EXIT_INPUT, "FileFormatError", "robot stream: does not rotate"),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_stream_fault(fault: Fault, tmp_path: Path, capsys) -> None:
    check_fault(fault, tmp_path, capsys)
