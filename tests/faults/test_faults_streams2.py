"""Fault classes of stream data found by the new-user trials of issue 18 (session 7): header lines of pose-stream
CSV files, a search range beyond the streams' overlap, ...

Each row writes a small synthetic stream data set (graphcal.streams.simulate) into a fresh folder and breaks one
thing; like tests/faults/test_faults_streams.py they use pytest's ``tmp_path``, not the demo images.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids
from _stream_sets import calibrate_argv as _argv
from _stream_sets import edit as _edit
from _stream_sets import stream_set as _set

from graphcal.cli import EXIT_INPUT, EXIT_OK


def _headed(f: Path, robot_header: str, target_header: str = "time,x,y,z,qx,qy,qz,qw") -> Path:
    d = _set(f)
    for name, header in (("robot.csv", robot_header), ("target.csv", target_header)):
        (d / name).write_text(header + "\n" + (d / name).read_text())
    return d


def _headers_as_written(f: Path):
    return _argv(_headed(f, "time,x,y,z,qx,qy,qz,qw"), f)


def _header_w_first(f: Path):
    # The file's header names w first where the manifest declares xyzw: one of the two is wrong.
    return _argv(_headed(f, "t,x,y,z,qw,qx,qy,qz"), f)


def _header_with_time_declared_without(f: Path):
    d = _headed(f, "time,x,y,z,qx,qy,qz,qw")
    _edit(d / "graphcal.yaml", "time_column: true, file: robot.csv", "time_column: false, file: robot.csv")
    return _argv(d, f)


def _header_in_mm(f: Path):
    return _argv(_headed(f, "time,x,y,z,qx,qy,qz,qw", "time,x [mm],y [mm],z [mm],qx,qy,qz,qw"), f)


def _header_time_in_weeks(f: Path):
    return _argv(_headed(f, "time [weeks],x,y,z,qx,qy,qz,qw"), f)


def _range_beyond_the_recording(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "search_range: [-0.5, 0.5]", "search_range: [-100, 100]")
    return _argv(d, f)


def _short_line_under_a_header(f: Path):
    d = _headed(f, "time,x,y,z,qx,qy,qz,qw,seq")
    lines = (d / "robot.csv").read_text().splitlines()
    lines[1:] = [ln + ", 7" for ln in lines[1:]]
    lines[5] = lines[5].rsplit(",", 1)[0]  # one line without the header's ninth column
    (d / "robot.csv").write_text("\n".join(lines) + "\n")
    return _argv(d, f)


def _time_column_a_word(f: Path):
    d = _set(f)
    _edit(d / "graphcal.yaml", "time_column: true, file: robot.csv", "time_column: yes please, file: robot.csv")
    return _argv(d, f)


def _image_stream_with_a_bad_frame(f: Path):
    import shutil

    from graphcal.streams.simulate_images import write_image_stream_folder

    write_image_stream_folder(f / "images", "moving", offset=0.04, seed=0)
    names = sorted((f / "images" / "images").iterdir())
    shutil.copyfile(names[17], names[11])  # frame 11 shows frame 17's view: a plate pose 2 s of motion off
    return _argv(f / "images", f)


FAULTS = [
    Fault("pose-stream CSVs with a header line", _headers_as_written, EXIT_OK, None, '"time_offset"'),
    Fault(
        "a header naming w first, xyzw declared",
        _header_w_first,
        EXIT_INPUT,
        "FileFormatError",
        ("robot_poses.quaternion_order: is xyzw", "robot.csv's header (line 1)", "set quaternion_order: wxyz"),
    ),
    Fault(
        "a header with a time column, time_column: false",
        _header_with_time_declared_without,
        EXIT_INPUT,
        "FileFormatError",
        ("robot_poses.time_column: is false", "robot.csv's header", "set time_column: true"),
    ),
    Fault(
        "a header in mm, unit m declared",
        _header_in_mm,
        EXIT_INPUT,
        "FileFormatError",
        ("target_poses.unit: is m", "target.csv's header", "'x' is in mm"),
    ),
    Fault(
        "a header's time unit graphcal does not read",
        _header_time_in_weeks,
        EXIT_INPUT,
        "FileFormatError",
        ("robot.csv, line 1", "time stamps in 'weeks'"),
    ),
    Fault(
        "a search range far beyond the recording",
        _range_beyond_the_recording,
        EXIT_INPUT,
        "FileFormatError",
        ("time_alignment.search_range: [-100, 100] s reaches offsets", "do not overlap at all", "search within [-3"),
    ),
    Fault(
        "a data line short of the header's columns",
        _short_line_under_a_header,
        EXIT_INPUT,
        "FileFormatError",
        ("robot.csv, line 6", "expected 9 comma-separated values as the header names, got 8"),
    ),
    Fault(
        "time_column a word",
        _time_column_a_word,
        EXIT_INPUT,
        "FileFormatError",
        "robot_poses.time_column: must be true or false",
    ),
    Fault(
        "an image stream with one bad frame",
        _image_stream_with_a_bad_frame,
        EXIT_OK,
        None,
        "jumps away from its neighbours",
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_stream_fault(fault: Fault, tmp_path: Path, capsys) -> None:
    check_fault(fault, tmp_path, capsys)
