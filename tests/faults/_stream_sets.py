"""The synthetic stream folders the stream fault tables start from (tests/faults/test_faults_streams*.py)."""

from __future__ import annotations

from pathlib import Path

from graphcal.streams.simulate import make_streams, write_stream_folder

_STREAMS: dict = {}


def streams(offset: float = 0.04):
    """Two simulated streams (8 s, robot 60 Hz, camera 15 Hz) with the camera clock ``offset`` s ahead, made once."""
    if offset not in _STREAMS:
        _STREAMS[offset] = make_streams(2, duration=8.0, offset=offset, robot_rate=60.0, camera_rate=15.0)
    return _STREAMS[offset]


def stream_set(f: Path, offset: float = 0.04) -> Path:
    """The streams written as a data-set folder ``f / 'streams'`` (manifest, robot and camera CSVs)."""
    return write_stream_folder(streams(offset), f / "streams")


def edit(path: Path, old: str, new: str) -> None:
    """Replace ``old`` (which must be there) by ``new`` in the text file ``path``."""
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def calibrate_argv(d: Path, f: Path) -> list:
    """``graphcal calibrate`` of folder ``d`` into ``f / 'r'``, without report and cross-check."""
    return ["calibrate", d, "--out", f / "r", "--no-report", "--no-cross-check"]
