"""The pieces HALCON's three text formats share (graphcal.io.halcon_text): lines, numbers, the version line."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from graphcal.errors import FileFormatError, InputError
from graphcal.io import camera_files, pose_files
from graphcal.io.halcon_text import (
    decode_text,
    format_halcon_number,
    halcon_date_line,
    parse_number,
    significant_lines,
    three_digit_exponent,
    version_line,
)
from graphcal.plates import halcon_caltab


def test_significant_lines_skip_blanks_and_comments_and_keep_line_numbers():
    text = "# header\n\n  f 0  \r\n\t# indented comment\nr 1 2 3\n   \n"
    assert significant_lines(text) == [(3, "f 0"), (5, "r 1 2 3")]
    assert significant_lines("") == []


def test_decode_text_falls_back_to_latin_1():
    assert decode_text("Kappa ä".encode()) == "Kappa ä"
    assert decode_text("Kappa ä".encode("latin-1")) == "Kappa ä"


def test_parse_number_names_the_file_the_line_and_the_token():
    source = Path("cam.dat")
    assert parse_number("7.40108791846211e-006", source, 3) == 7.40108791846211e-06
    assert parse_number("640", source, 3) == 640.0
    with pytest.raises(FileFormatError, match=r"cam\.dat.*line 12.*'r' value 'x' is not a number"):
        parse_number("x", source, 12, "'r' value {token!r} is {problem}")
    with pytest.raises(FileFormatError, match=r"line 4.*value of Sx is not finite: 'nan'"):
        parse_number("nan", source, 4, "value of Sx is {problem}: {token!r}")
    with pytest.raises(FileFormatError, match=r"value 'inf' is not finite"):
        parse_number("inf", source, 4)


@pytest.mark.parametrize(
    "text, expected",
    [("7.4e-06", "7.4e-006"), ("1e+20", "1e+020"), ("-3.46945e-18", "-3.46945e-018"), ("0.5", "0.5"), ("0", "0")],
)
def test_three_digit_exponent(text, expected):
    assert three_digit_exponent(text) == expected


def test_number_formats():
    assert format_halcon_number(7.40108791846211e-06) == "7.40108791846211e-006"
    assert format_halcon_number(1118.0) == "1118"
    assert halcon_caltab.format_descr_number(-3.46945e-18) == "-3.46945e-018"
    assert halcon_caltab.format_descr_number(-0.0) == "0"


def test_version_line():
    when = time.struct_time((2017, 9, 2, 13, 16, 33, 5, 245, 0))
    assert halcon_date_line(when, "HALCON Version 12.0") == "# HALCON Version 12.0 --  Sat Sep 02 13:16:33 2017"
    assert version_line("HALCON Version 12.0 --  Sat Sep 02 13:16:33 2017\n") == (
        "# HALCON Version 12.0 --  Sat Sep 02 13:16:33 2017"
    )
    assert version_line("# as given") == "# as given"
    assert version_line(None).startswith("# graphcal ")
    with pytest.raises(InputError, match="halcon_version_line: must be a single line"):
        version_line("a\nb")
    with pytest.raises(InputError, match="halcon_version_line: must be a string, got int"):
        version_line(12)


def test_the_readers_and_writers_share_one_implementation():
    assert pose_files.format_halcon_number is format_halcon_number
    assert pose_files.halcon_date_line is halcon_date_line
    assert camera_files.format_halcon_number is format_halcon_number
    assert halcon_caltab.halcon_date_line is halcon_date_line
