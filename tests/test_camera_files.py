"""HALCON camera-parameter text files: HALCON 12's layout byte for byte, round trips, malformed files."""

from __future__ import annotations

from pathlib import Path

import pytest

from graphcal.cameras import TelecentricDivisionCamera, camera_from_halcon
from graphcal.errors import FileFormatError, InputError, UnsupportedModelError
from graphcal.io.camera_files import format_cam_par_file, read_halcon_cam_par_file, write_halcon_cam_par_file

HALCON_FILE = "halcon12_camera_parameters_division.dat"
VERSION_LINE = "# HALCON Version 12.0 --  Sat Sep 02 13:16:33 2017"
POLY12 = [0.0175410207692123, 1524.17583962183, -25849295.9170595, 166921822764.834, -0.0801449858485184,
          0.0310332491570358, 5.19845650080e-06, 5.2e-06, 634.554103907994, 515.69575424157, 1280, 1024]  # fmt: skip


def test_reads_the_halcon_written_file(halcon_files: Path):
    values = read_halcon_cam_par_file(halcon_files / HALCON_FILE)
    assert values == [0.0161703501831999, -639.990421899165, 7.40108791846211e-006, 7.4e-006, 333.895895988014,
                      244.935973113931, 652, 494]  # fmt: skip
    assert isinstance(values[6], int) and isinstance(values[7], int)


def test_writes_the_halcon_file_byte_for_byte(halcon_files: Path, tmp_path: Path):
    original = (halcon_files / HALCON_FILE).read_bytes()
    values = read_halcon_cam_par_file(halcon_files / HALCON_FILE)
    out = write_halcon_cam_par_file(values, tmp_path / "cam.dat", halcon_version_line=VERSION_LINE)
    assert out.read_bytes() == original
    # without the version line the only difference is that line
    default = write_halcon_cam_par_file(values, tmp_path / "cam2.dat").read_bytes().split(b"\n")
    diff = [i for i, (a, b) in enumerate(zip(default, original.split(b"\n"))) if a != b]
    assert len(default) == len(original.split(b"\n")) and len(diff) == 1
    assert default[diff[0]].startswith(b"# graphcal ") and b" --  " in default[diff[0]]


def test_polynomial_round_trip_and_layout(tmp_path: Path):
    path = write_halcon_cam_par_file(POLY12, tmp_path / "poly.dat")
    assert read_halcon_cam_par_file(path) == POLY12
    text = path.read_text()
    assert 'Poly1:poly1:\t1524.17583962183;\n\tDOUBLE::;\n\t"1st polynomial distortion coefficient";\n' in text
    assert "Poly5:poly5:\t0.0310332491570358;\n" in text
    assert "Sx:sx:\t5.1984565008e-006;\n" in text
    assert "#    >  Poly3\n" in text and "Kappa" not in text
    assert "ImageWidth:imgw:\t1280;\n\tINT:1:32768;\n" in text


def test_writes_models_and_named_tuples_as_legacy(tmp_path: Path):
    tele = TelecentricDivisionCamera(
        magnification=0.5, kappa=-100.0, sx=5e-6, sy=5e-6, cx=320, cy=240, width=640, height=480
    )
    values = read_halcon_cam_par_file(write_halcon_cam_par_file(tele, tmp_path / "t.dat"))
    assert values == [0.0, -25.0, 1e-5, 1e-5, 320.0, 240.0, 640, 480]
    assert isinstance(camera_from_halcon(values), TelecentricDivisionCamera)
    named = ["area_scan_division", 0.01, -500.0, 5e-6, 5e-6, 320.0, 240.0, 640, 480]
    assert read_halcon_cam_par_file(write_halcon_cam_par_file(named, tmp_path / "n.dat")) == named[1:]


def test_reads_other_writers_layouts(tmp_path: Path):
    """Older HALCON versions and third-party writers: other spacing, other order, INT written as 1280.000."""
    text = (
        '# INTERNAL CAMERA PARAMETERS\n\nParGroup: Camera: Parameter;\n  "Internal CCD-camera parameters";\n\n'
        'Focus:foc:      0.00806039;\n  DOUBLE:0.0:;\n  "Focal length of the lens [meter]";\n\n'
        'Sx:sx:  1.0629e-05;\n  DOUBLE:0.0:;\n  "Width of a cell on the CCD-chip [meter]";\n\n'
        "Sy:sy:  1.1e-05;\nDOUBLE:0.0:;\n\n"
        'Cx:cx:  378.236;\n  DOUBLE:0.0:;\n  "X-coordinate of the image center [pixel]";\n\n'
        'Cy:cy:  297.587;\n  DOUBLE:0.0:;\n  "Y-coordinate of the image center [pixel]";\n\n'
        'Kappa:kappa:    -2253.5;\n  DOUBLE::;\n  "Radial distortion coefficient [1/(meter*meter)]";\n\n'
        'ImageWidth:imgw:    768.0000000000000000;\n  INT:0:2048;\n  "Width [pixel]";\n\n'
        'ImageHeight:imgh:   576;\n  INT:0:2048;\n  "Height [pixel]";\n'
    )
    path = tmp_path / "old.dat"
    path.write_text(text)
    assert read_halcon_cam_par_file(path) == [0.00806039, -2253.5, 1.0629e-05, 1.1e-05, 378.236, 297.587, 768, 576]


def test_refuses_to_overwrite_and_writes_atomically(tmp_path: Path):
    path = tmp_path / "cam.dat"
    values = [0.01, -500.0, 5e-6, 5e-6, 320.0, 240.0, 640, 480]
    write_halcon_cam_par_file(values, path)
    with pytest.raises(InputError, match=r"^path: .*exists; pass overwrite=True"):
        write_halcon_cam_par_file(values, path)
    write_halcon_cam_par_file([0.02, *values[1:]], path, overwrite=True)
    assert read_halcon_cam_par_file(path)[0] == 0.02
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cam.dat"]  # no temporary file left behind
    with pytest.raises(InputError, match="folder .* does not exist"):
        write_halcon_cam_par_file(values, tmp_path / "missing" / "cam.dat")
    with pytest.raises(InputError, match="halcon_version_line: must be a single line"):
        write_halcon_cam_par_file(values, tmp_path / "x.dat", halcon_version_line="a\nb")


def test_writer_rejects_bad_tuples(tmp_path: Path):
    with pytest.raises(InputError, match=r"cam_param: Sx must be > 0, got 0.0"):
        write_halcon_cam_par_file([0.01, -500.0, 0.0, 5e-6, 320.0, 240.0, 640, 480], tmp_path / "a.dat")
    with pytest.raises(UnsupportedModelError, match="line-scan"):
        write_halcon_cam_par_file([0.01, -500.0, 5e-6, 5e-6, 320.0, 240.0, 640, 480, 0, 1e-5, 0], tmp_path / "b.dat")
    assert not list(tmp_path.iterdir())
    assert format_cam_par_file([0.01, 0.0, 5e-6, 5e-6, 320.0, 240.0, 640, 480], halcon_version_line="x").endswith(
        "\n#\n# x\n#\n"
    )


GOOD = (
    '#\n# INTERNAL CAMERA PARAMETERS\n#\n\nParGroup: Camera: Parameter;\n\t"Internal camera parameters";\n\n'
    'Focus:foc:\t0.01;\n\tDOUBLE:0.0:;\n\t"Focal length of the lens";\n\n'
    'Kappa:kappa:\t-500;\n\tDOUBLE::;\n\t"Radial distortion coefficient";\n\n'
    'Sx:sx:\t5e-006;\n\tDOUBLE:0.0:;\n\t"Width of a cell on the sensor";\n\n'
    'Sy:sy:\t5e-006;\n\tDOUBLE:0.0:;\n\t"Height of a cell on the sensor";\n\n'
    'Cx:cx:\t320;\n\tDOUBLE::;\n\t"X-coordinate of the image center";\n\n'
    'Cy:cy:\t240;\n\tDOUBLE::;\n\t"Y-coordinate of the image center";\n\n'
    'ImageWidth:imgw:\t640;\n\tINT:1:32768;\n\t"Width of the images";\n\n'
    'ImageHeight:imgh:\t480;\n\tINT:1:32768;\n\t"Height of the images";\n'
)


def test_good_fixture_reads(tmp_path: Path):
    path = tmp_path / "good.dat"
    path.write_text(GOOD)
    assert read_halcon_cam_par_file(path) == [0.01, -500.0, 5e-6, 5e-6, 320.0, 240.0, 640, 480]


@pytest.mark.parametrize(
    "old, new, line, message",
    [
        ("ParGroup: Camera: Parameter;", "ParGroup Camera Parameter", 5, "expected 'ParGroup: Camera: Parameter;'"),
        ("Kappa:kappa:\t-500;", "Kappa:kappa:\t-500", 12, "expected an entry 'Name:shortname:value;'"),
        ("Kappa:kappa:\t-500;", "Kappa:kappa:\tminus500;", 12, "value of Kappa is not a number: 'minus500'"),
        ("Sx:sx:\t5e-006;", "Sx:sx:\tnan;", 16, "value of Sx is not finite"),
        ("ImageWidth:imgw:\t640;", "ImageWidth:imgw:\t640.5;", 32, "value of ImageWidth must be an integer"),
        ("Cy:cy:\t240;\n\tDOUBLE::;", "Cy:cy:\t240;\n\tREAL::;", 29, "expected the type line of Cy"),
        ("Sy:sy:\t5e-006;", "Sx:sx:\t5e-006;", 20, "parameter Sx is given twice"),
        (
            'Cx:cx:\t320;\n\tDOUBLE::;\n\t"X-coordinate of the image center";\n\n',
            "",
            None,
            "misses parameter\\(s\\) Cx",
        ),
    ],
)
def test_malformed_files_name_the_file_and_line(tmp_path: Path, old, new, line, message):
    assert old in GOOD
    path = tmp_path / "bad.dat"
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(FileFormatError, match=message) as info:
        read_halcon_cam_par_file(path)
    assert info.value.line == line
    assert str(path) in str(info.value)
    if line is not None:
        assert f"line {line}:" in str(info.value)


def test_unreadable_binary_and_empty_files(tmp_path: Path):
    with pytest.raises(FileFormatError, match="nope.dat: no such file"):
        read_halcon_cam_par_file(tmp_path / "nope.dat")
    binary = tmp_path / "halcon24.dat"
    binary.write_bytes(b"HCPR" + bytes(10) + b"\x08" + bytes(56))
    with pytest.raises(FileFormatError, match=r"binary HALCON camera-parameter file \('HCPR'"):
        read_halcon_cam_par_file(binary)
    empty = tmp_path / "empty.dat"
    empty.write_text("# only comments\n\n")
    with pytest.raises(FileFormatError, match="contains no 'ParGroup"):
        read_halcon_cam_par_file(empty)
    header_only = tmp_path / "header.dat"
    header_only.write_text('ParGroup: Camera: Parameter;\n"x";\n')
    with pytest.raises(FileFormatError, match="contains no camera parameters"):
        read_halcon_cam_par_file(header_only)
    dangling = tmp_path / "dangling.dat"
    dangling.write_text("ParGroup: Camera: Parameter;\nFocus:foc:\t0.01;\n")
    with pytest.raises(FileFormatError, match="expected the type line of Focus") as info:
        read_halcon_cam_par_file(dangling)
    assert info.value.line == 2
