"""HALCON pose files: read HALCON's own files, write them back byte for byte, reject malformed files."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from graphcal.errors import FileFormatError, InputError
from graphcal.io.pose_files import (
    format_halcon_number,
    halcon_date_line,
    read_halcon_pose_file,
    read_halcon_version_line,
    write_halcon_pose_file,
)

HALCON_POSE_FILES = [
    "halcon12_pose_mm.dat",
    "halcon24.11_base_in_camera_pose.dat",
    "halcon24.11_camera_in_base_pose_inverted.dat",
]

# Values as they stand in the HALCON files (typed in from the files, not computed).
EXPECTED = {
    "halcon12_pose_mm.dat": [
        -97.1044211204426,
        -20.0144064002643,
        1118.53020518289,
        2.42922684994301,
        354.194926671684,
        322.867274597692,
        0,
    ],
    "halcon24.11_base_in_camera_pose.dat": [
        -0.137452267387545,
        0.663311119186172,
        0.536067785552664,
        179.957309797092,
        22.8054340584399,
        182.147134807826,
        0,
    ],
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_read_halcon_files(halcon_files, name):
    pose = read_halcon_pose_file(halcon_files / name)
    assert pose == EXPECTED[name]  # exact: numbers as stored, no unit conversion
    assert isinstance(pose[6], int)


@pytest.mark.parametrize("name", HALCON_POSE_FILES)
def test_rewrite_byte_for_byte_with_version_line(halcon_files, tmp_path, name):
    original = (halcon_files / name).read_bytes()
    version = read_halcon_version_line(halcon_files / name)
    assert version is not None and version.startswith("# HALCON Version")
    out = tmp_path / name
    write_halcon_pose_file(read_halcon_pose_file(halcon_files / name), out, halcon_version_line=version)
    assert out.read_bytes() == original


def test_default_version_line_layout(tmp_path):
    out = tmp_path / "p.dat"
    write_halcon_pose_file([0, 0, 1, 0, 0, 0, 0], out)
    lines = out.read_text().split("\n")
    assert re.fullmatch(r"# graphcal \S+ --  [A-Z][a-z]{2} [A-Z][a-z]{2} \d\d \d\d:\d\d:\d\d \d{4}", lines[14])
    assert halcon_date_line(who="HALCON Version 24.11").startswith("# HALCON Version 24.11 --  ")
    assert "f 0" in lines and "t 0 0 1" in lines and "r 0 0 0" in lines


def test_the_version_line_names_the_version_module():
    import importlib.metadata

    import graphcal
    from graphcal._version import __version__

    assert graphcal.__version__ == __version__ == importlib.metadata.version("graphcal")
    assert halcon_date_line().startswith(f"# graphcal {__version__} --  ")


def test_number_format_mirrors_halcon_files(halcon_files):
    # The only exponents HALCON wrote in the reference set: the HALCON 12.0 camera file (Sx, Sy).
    text = (halcon_files / "halcon12_camera_parameters_division.dat").read_text()
    for token in re.findall(r"^S[xy]:s[xy]:\t([^;]+);", text, flags=re.M):
        assert format_halcon_number(float(token)) == token
    # Integral values without a decimal point, as gen_caltab writes "z 0" and "r 7".
    assert format_halcon_number(0.0) == "0"
    assert format_halcon_number(7) == "7"
    assert format_halcon_number(1118.53020518289) == "1118.53020518289"


def test_refuses_to_overwrite(tmp_path):
    out = tmp_path / "p.dat"
    write_halcon_pose_file([1, 2, 3, 4, 5, 6, 0], out)
    before = out.read_bytes()
    with pytest.raises(InputError, match="overwrite=True"):
        write_halcon_pose_file([9, 9, 9, 9, 9, 9, 0], out)
    assert out.read_bytes() == before
    write_halcon_pose_file([9, 9, 9, 9, 9, 9, 2], out, overwrite=True)
    assert read_halcon_pose_file(out) == [9, 9, 9, 9, 9, 9, 2]
    assert sorted(os.listdir(tmp_path)) == ["p.dat"]  # no temporary files left behind


def test_write_validates(tmp_path):
    with pytest.raises(InputError, match="pose"):
        write_halcon_pose_file([1, 2, 3, 4, 5, 6, 6], tmp_path / "a.dat")
    with pytest.raises(InputError, match="pose"):
        write_halcon_pose_file([1, 2, 3, float("nan"), 5, 6, 0], tmp_path / "a.dat")
    with pytest.raises(InputError, match="path"):
        write_halcon_pose_file([1, 2, 3, 4, 5, 6, 0], tmp_path / "missing" / "a.dat")
    with pytest.raises(InputError, match="halcon_version_line"):
        write_halcon_pose_file([1, 2, 3, 4, 5, 6, 0], tmp_path / "a.dat", halcon_version_line="a\nb")
    assert not (tmp_path / "a.dat").exists()


def test_reader_ignores_comments_blank_lines_and_crlf(tmp_path):
    src = tmp_path / "other_tool.dat"
    src.write_bytes(
        b"# written by a robot program\r\n\r\n"
        b"# Rodriguez-vector\r\nr 0.1 0.2 0.3\r\n"
        b"   \r\n# Translational vector\r\nt 1 2 3\r\n"
        b"f 4\r\n"
    )
    assert read_halcon_pose_file(src) == [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 4]


GOOD = ["# c", "f 0", "r 1 2 3", "t 4 5 6"]


@pytest.mark.parametrize(
    "lines, line, problem",
    [
        (["# c", "r 1 2 3", "t 4 5 6"], None, "no 'f' line"),
        (["f 0", "t 4 5 6"], None, "no 'r' line"),
        (["f 0", "r 1 2 3"], None, "no 't' line"),
        (["# c", "f 0", "r 1 2", "t 4 5 6"], 3, "needs 3"),
        (["# c", "f 0", "r 1 2 3", "t 4 5 6 7"], 4, "needs 3"),
        (["# c", "f 0", "r 1 2 x", "t 4 5 6"], 3, "not a number"),
        (["# c", "f 0", "r 1 2 3", "t 4 nan 6"], 4, "not finite"),
        (["f 0", "r 1 2 3", "t 4 5 6", "r 1 2 3"], 4, "twice"),
        (["f 0", "r 1 2 3", "q 1", "t 4 5 6"], 3, "unknown key"),
        (["f 7", "r 1 2 3", "t 4 5 6"], 1, "unknown representation type 7"),
        (["f 0.5", "r 1 2 3", "t 4 5 6"], 1, "not an integer"),
        (["f", "r 1 2 3", "t 4 5 6"], 1, "needs 1"),
    ],
)
def test_malformed_files(tmp_path, lines, line, problem):
    src = tmp_path / "bad.dat"
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(FileFormatError) as info:
        read_halcon_pose_file(src)
    err = info.value
    assert err.line == line
    assert problem in str(err)
    assert str(src) in str(err)
    if line is not None:
        assert f"line {line}" in str(err)


def test_missing_file(tmp_path):
    # The message names the file once, then the problem.
    with pytest.raises(FileFormatError, match=r"nope\.dat: no such file"):
        read_halcon_pose_file(tmp_path / "nope.dat")


def test_read_write_roundtrip_all_codes(tmp_path):
    for code in (0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13):
        pose = [0.001234567890123, -1e-7, 12345.6789, 0.5, 359.999999999999, 1e-20, code]
        out = write_halcon_pose_file(pose, tmp_path / f"p{code}.dat")
        assert isinstance(out, Path)
        assert read_halcon_pose_file(out) == pytest.approx(pose, rel=1e-14, abs=0)
