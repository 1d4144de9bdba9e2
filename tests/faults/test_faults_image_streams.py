"""Fault classes of image streams (issue 18): time-stamped images and a time-stamped robot stream.

Each row builds a small image-stream data set in a fresh folder from the demo's moving set (the ``folder``
fixture): its six images copied under stamp names (nanoseconds, 0.1 s apart), its camera and plate, a robot.csv
stream at 50 Hz over the same seconds, and a graphcal.yaml with ``image_stream``; then breaks one thing. The rows
stop before the alignment (six images are fewer than it needs), except the one that says so.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT

_EPOCH_NS = 1_700_000_000_000_000_000


def _stamp(k: int) -> int:
    return _EPOCH_NS + k * 100_000_000


def _robot_csv(path: Path, t0: float, t1: float, timed: bool = True) -> None:
    rows = []
    for k, t in enumerate(np.arange(t0, t1, 0.02)):
        qx = 0.1 * np.sin(0.3 * k)
        pose = f"{0.5 + 0.01 * np.sin(t)}, 0.1, 0.6, {qx}, 0, 0, {np.sqrt(1 - qx**2)}"
        rows.append(f"{t:.6f}, {pose}" if timed else pose)
    path.write_text("\n".join(rows) + "\n")


def _set(f: Path, stream: str = "{images: images, unit: ns}", table: list | None = None) -> Path:
    """The image-stream data set in ``f/s``; ``table``: the images keep their names and stamps.csv lists these
    rows."""
    d = f / "s"
    (d / "images").mkdir(parents=True)
    for name in ("camera.dat", "caltab.descr"):
        shutil.copy(f / "moving" / name, d / name)
    for k in range(6):
        name = f"image-{k + 1}.png" if table is not None else f"{_stamp(k)}.png"
        shutil.copy(f / "moving" / "images" / f"image-{k + 1}.png", d / "images" / name)
    if table is not None:
        (d / "stamps.csv").write_text("\n".join(table) + "\n")
    t0 = _EPOCH_NS / 1e9
    _robot_csv(d / "robot.csv", t0 - 1.0, t0 + 2.0)
    (d / "graphcal.yaml").write_text(
        "setup: moving\n"
        f"image_stream: {stream}\n"
        "robot_poses: {format: csv_position_quaternion, file: robot.csv, unit: m, quaternion_order: xyzw, "
        "time_column: true, transform: base_H_tool}\n"
        "camera: {format: halcon_dat, file: camera.dat}\n"
        "target: {kind: halcon_caltab, file: caltab.descr}\n"
    )
    return d


def _argv(d: Path, f: Path) -> list:
    return ["calibrate", d, "--out", f / "r", "--no-report", "--no-cross-check"]


def _rows(k: int = 6) -> list:
    return ["#timestamp [ns],filename"] + [f"{_stamp(i)},image-{i + 1}.png" for i in range(k)]


def _no_unit(f: Path):
    return _argv(_set(f, "{images: images}"), f)


def _bad_unit(f: Path):
    return _argv(_set(f, "{images: images, unit: sec}"), f)


def _unknown_key(f: Path):
    return _argv(_set(f, "{images: images, unit: ns, clock: camera}"), f)


def _no_folder(f: Path):
    return _argv(_set(f, "{images: frames, unit: ns}"), f)


def _with_images(f: Path):
    d = _set(f)
    text = (d / "graphcal.yaml").read_text()
    (d / "graphcal.yaml").write_text(text + "images: images/image-{i}.png\n")
    return _argv(d, f)


def _unstamped_image(f: Path):
    d = _set(f)
    shutil.copy(d / "images" / f"{_stamp(0)}.png", d / "images" / "calib.png")
    return _argv(d, f)


def _pattern_without_group(f: Path):
    return _argv(_set(f, "{images: images, unit: ns, pattern: '(\\d+)\\.png'}"), f)


def _bad_pattern(f: Path):
    return _argv(_set(f, "{images: images, unit: ns, pattern: '(?P<time>\\d+'}"), f)


def _same_stamp(f: Path):
    d = _set(f, "{images: images, unit: ns, pattern: '(?P<time>\\d+)(-b)?\\.png'}")
    shutil.copy(d / "images" / f"{_stamp(2)}.png", d / "images" / f"{_stamp(2)}-b.png")
    return _argv(d, f)


def _table_missing(f: Path):
    return _argv(_set(f, "{images: images, unit: ns, stamps: times.csv}", table=_rows()), f)


def _table_names_missing_image(f: Path):
    rows = _rows() + [f"{_stamp(6)},image-7.png"]
    return _argv(_set(f, "{images: images, unit: ns, stamps: stamps.csv}", table=rows), f)


def _table_decreasing(f: Path):
    rows = _rows()
    rows[3], rows[4] = rows[4], rows[3]
    return _argv(_set(f, "{images: images, unit: ns, stamps: stamps.csv}", table=rows), f)


def _table_three_columns(f: Path):
    rows = _rows()
    rows[2] += ",extra"
    return _argv(_set(f, "{images: images, unit: ns, stamps: stamps.csv}", table=rows), f)


def _table_bad_stamp(f: Path):
    rows = _rows()
    rows[2] = "soon,image-2.png"
    return _argv(_set(f, "{images: images, unit: ns, stamps: stamps.csv}", table=rows), f)


def _wrong_unit(f: Path):
    return _argv(_set(f, "{images: images, unit: us}"), f)  # nanosecond stamps read as microseconds


def _other_epoch(f: Path):
    d = _set(f)
    t0 = _EPOCH_NS / 1e9 + 3600.0  # the robot clock an hour ahead
    _robot_csv(d / "robot.csv", t0 - 1.0, t0 + 2.0)
    return _argv(d, f)


def _untimed_robot(f: Path):
    d = _set(f)
    _robot_csv(d / "robot.csv", 0.0, 3.0, timed=False)
    text = (d / "graphcal.yaml").read_text().replace("time_column: true", "time_column: false")
    (d / "graphcal.yaml").write_text(text)
    return _argv(d, f)


def _too_few_images(f: Path):
    return _argv(_set(f), f)  # six images with the plate: the alignment needs ten


FAULTS = [
    Fault("unit missing", _no_unit, EXIT_INPUT, "FileFormatError", ("image_stream.unit", "is required", "ns")),
    Fault("unit unknown", _bad_unit, EXIT_INPUT, "FileFormatError", ("image_stream.unit", "'sec'")),
    Fault("unknown key", _unknown_key, EXIT_INPUT, "FileFormatError", ("image_stream.clock", "is not a key")),
    Fault("no such folder", _no_folder, EXIT_INPUT, "FileFormatError", ("image_stream.images", "not a folder")),
    Fault("with images too", _with_images, EXIT_INPUT, "FileFormatError", ("image_stream", "not both")),
    Fault("an image without stamp", _unstamped_image, EXIT_INPUT, "FileFormatError", ("calib.png", "no time stamp")),
    Fault("pattern without group", _pattern_without_group, EXIT_INPUT, "FileFormatError", ("group named 'time'",)),
    Fault(
        "pattern not a regex", _bad_pattern, EXIT_INPUT, "FileFormatError", ("image_stream.pattern", "not a regular")
    ),
    Fault("two images one stamp", _same_stamp, EXIT_INPUT, "FileFormatError", ("same stamp", "-b.png")),
    Fault("table missing", _table_missing, EXIT_INPUT, "FileFormatError", ("times.csv", "no such table")),
    Fault(
        "table names a missing image",
        _table_names_missing_image,
        EXIT_INPUT,
        "FileFormatError",
        ("stamps.csv", "image-7.png", "line 8"),
    ),
    Fault("table stamps decrease", _table_decreasing, EXIT_INPUT, "FileFormatError", ("must increase", "line 5")),
    Fault("table three columns", _table_three_columns, EXIT_INPUT, "FileFormatError", ("3 columns", "line 3")),
    Fault("table stamp not a number", _table_bad_stamp, EXIT_INPUT, "FileFormatError", ("'soon'", "line 3")),
    Fault("unit wrong", _wrong_unit, EXIT_INPUT, "FileFormatError", ("do not overlap", "image_stream.unit")),
    Fault("other epoch", _other_epoch, EXIT_INPUT, "FileFormatError", ("do not overlap", "different epochs")),
    Fault("robot stream untimed", _untimed_robot, EXIT_INPUT, "FileFormatError", ("time-stamped robot stream",)),
    Fault(
        "too few images",
        _too_few_images,
        EXIT_INPUT,
        "FileFormatError",
        ("the stream has only 6 images", "at least 10 with a plate pose"),
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_image_stream_fault(fault, folder, capsys):
    check_fault(fault, folder, capsys)
