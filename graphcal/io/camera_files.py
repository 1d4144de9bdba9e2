"""HALCON camera-parameter text files, as HALCON <= 12's ``write_cam_par`` writes them and ``read_cam_par`` reads them.

The layout is HALCON's "generic parameter description": a comment block, then ``ParGroup: Camera: Parameter;``
and its description, then one 3-line entry per parameter::

    Focus:foc:<TAB>0.0161703501831999;
    <TAB>DOUBLE:0.0:;
    <TAB>"Focal length of the lens";

Numbers have 15 significant digits with a three-digit exponent (``7.40108791846211e-006``); image width and
height are integers. The writer reproduces HALCON 12.0's division-model file byte for byte apart from the
version/date line. Polynomial files use the entries Poly1..Poly5 for K1, K2, K3, P1, P2; their descriptions
are our choice (HALCON's could not be confirmed, see docs/camera-models.md) and readers ignore them. Values are
stored exactly as in the tuple (no scaling).

HALCON 13 and later write a binary file starting with ``HCPR`` whose header is undocumented: it is recognised
and refused with a FileFormatError.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from graphcal.cameras import camera_from_halcon
from graphcal.errors import FileFormatError
from graphcal.io.atomic import write_atomic
from graphcal.io.halcon_text import decode_text, format_halcon_number, parse_number, significant_lines, version_line
from graphcal.io.limits import read_limited

__all__ = ["read_halcon_cam_par_file", "write_halcon_cam_par_file", "format_cam_par_file"]

# name, short name, type line, description (HALCON 12.0's text for the division entries)
_ENTRIES = {
    "Focus": ("foc", "DOUBLE:0.0:", "Focal length of the lens"),
    "Kappa": ("kappa", "DOUBLE::", "Radial distortion coefficient"),
    "Poly1": ("poly1", "DOUBLE::", "1st polynomial distortion coefficient"),
    "Poly2": ("poly2", "DOUBLE::", "2nd polynomial distortion coefficient"),
    "Poly3": ("poly3", "DOUBLE::", "3rd polynomial distortion coefficient"),
    "Poly4": ("poly4", "DOUBLE::", "4th polynomial distortion coefficient"),
    "Poly5": ("poly5", "DOUBLE::", "5th polynomial distortion coefficient"),
    "Sx": ("sx", "DOUBLE:0.0:", "Width of a cell on the sensor"),
    "Sy": ("sy", "DOUBLE:0.0:", "Height of a cell on the sensor"),
    "Cx": ("cx", "DOUBLE::", "X-coordinate of the image center"),
    "Cy": ("cy", "DOUBLE::", "Y-coordinate of the image center"),
    "ImageWidth": ("imgw", "INT:1:32768", "Width of the images"),
    "ImageHeight": ("imgh", "INT:1:32768", "Height of the images"),
}
_DIVISION = ("Focus", "Kappa", "Sx", "Sy", "Cx", "Cy", "ImageWidth", "ImageHeight")
_POLYNOMIAL = (
    "Focus",
    "Poly1",
    "Poly2",
    "Poly3",
    "Poly4",
    "Poly5",
    "Sx",
    "Sy",
    "Cx",
    "Cy",
    "ImageWidth",
    "ImageHeight",
)
_LINE_SCAN = _DIVISION + ("Vx", "Vy", "Vz")
_LAYOUTS = (_DIVISION, _POLYNOMIAL, _LINE_SCAN)
_INT_NAMES = ("ImageWidth", "ImageHeight")

_HEADER = """#
# INTERNAL CAMERA PARAMETERS
#

# ===== generic parameter syntax ==========================================
#
# Syntax:      ParGroup: <pargroupname>;
#                        <pargroup_description>;
#
#               <name> : <shortname> : <default_value>;
#                        <type> : <lower_bound> : <upper_bound>;
#                        <description>;
#
#                [ <type> ::= BOOL|XBOOL|INT|FLOAT|DOUBLE|STRING ]
#
# =========================================================================



##############################################################################
#
#  Camera : Parameter
"""

_ENTRY_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*:\s*([A-Za-z0-9_]*)\s*:\s*([^;]*?)\s*;\s*$")
_TYPE_RE = re.compile(r"^(BOOL|XBOOL|INT|FLOAT|DOUBLE|STRING)\s*:\s*([^:;]*?)\s*:\s*([^:;]*?)\s*;\s*$")
_GROUP_RE = re.compile(r"^ParGroup\s*:\s*([A-Za-z_]+)\s*:\s*([A-Za-z_]+)\s*;\s*$")


# =============================================================================================== reading
def read_halcon_cam_par_file(path: Any) -> list:
    """Read a HALCON camera-parameter text file into the legacy tuple it holds.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by HALCON <= 12's ``write_cam_par`` (or in its layout).

    Returns
    -------
    list
        The values as stored (floats; integers for ImageWidth and ImageHeight), in HALCON's tuple order:
        ``[Focus, Kappa, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (division),
        ``[Focus, Poly1..Poly5, Sx, Sy, Cx, Cy, ImageWidth, ImageHeight]`` (polynomial; Poly1..5 = K1, K2, K3,
        P1, P2), the division values plus ``Vx, Vy, Vz`` (line scan). Entries of any other set of names are
        returned in file order. Lengths in the file's unit (metres for HALCON's calibration results).

    Raises
    ------
    FileFormatError
        Naming the file and the 1-based line: missing ``ParGroup``, an entry line not of the form
        ``Name:short:value;``, a missing type line, a value that is not a number (or not an integer for INT
        entries), a parameter given twice, a missing parameter of the division or polynomial layout, a binary
        ``HCPR`` file (HALCON >= 13), or a file that cannot be read.
    """
    raw = read_limited(path, "text", "path")
    p = Path(path)
    if raw.startswith(b"HCPR"):
        raise FileFormatError(
            p,
            "is a binary HALCON camera-parameter file ('HCPR', written by write_cam_par of HALCON 13 or later); "
            "its layout is undocumented and graphcal reads the text format only. Pass the camera-parameter "
            "tuple instead (in HALCON: read_cam_par, then write the values), or write the file with HALCON <= 12",
        )
    names: list[str] = []
    values: list[Any] = []
    lines = significant_lines(decode_text(raw))
    group_seen = False
    i = 0
    while i < len(lines):
        lineno, line = lines[i]
        i += 1
        if not group_seen:
            m = _GROUP_RE.match(line)
            if not m:
                raise FileFormatError(p, f"expected 'ParGroup: Camera: Parameter;', got {line[:60]!r}", line=lineno)
            group_seen = True
            i = _skip_description(lines, i)
            continue
        m = _ENTRY_RE.match(line)
        if not m:
            raise FileFormatError(p, f"expected an entry 'Name:shortname:value;', got {line[:60]!r}", line=lineno)
        name, _short, value_text = m.groups()
        # The type line follows (HALCON writes it directly below).
        type_no, type_line = lines[i] if i < len(lines) else (lineno, None)
        i += 1
        t = _TYPE_RE.match(type_line) if type_line is not None else None
        if t is None:
            raise FileFormatError(
                p, f"expected the type line of {name} ('DOUBLE::;' or 'INT:1:32768;'), got {type_line!r}", line=type_no
            )
        i = _skip_description(lines, i)
        if name in names:
            raise FileFormatError(p, f"parameter {name} is given twice", line=lineno)
        names.append(name)
        values.append(_parse_value(p, name, value_text, t.group(1), lineno))
    if not group_seen:
        raise FileFormatError(p, "contains no 'ParGroup: Camera: Parameter;' (not a HALCON camera-parameter file)")
    if not names:
        raise FileFormatError(p, "contains no camera parameters")
    got = set(names)
    for layout in _LAYOUTS:
        if got == set(layout):
            by_name = dict(zip(names, values))
            return [by_name[n] for n in layout]
    for layout in (_DIVISION, _POLYNOMIAL):
        if got < set(layout) and ("Kappa" in got) == ("Kappa" in layout):
            missing = [n for n in layout if n not in got]
            raise FileFormatError(p, f"misses parameter(s) {', '.join(missing)}")
    return values


def _skip_description(lines: list[tuple[int, str]], i: int) -> int:
    """Skip an optional quoted description line (``"...";``) at index i of the significant lines."""
    return i + 1 if i < len(lines) and lines[i][1].startswith('"') else i


def _parse_value(path: Path, name: str, text: str, kind: str, lineno: int) -> Any:
    v = parse_number(text, path, lineno, f"value of {name} is {{problem}}: {{token!r}}")
    if kind == "INT" or name in _INT_NAMES:
        if v != int(v):
            raise FileFormatError(path, f"value of {name} must be an integer, got {text!r}", line=lineno)
        return int(v)
    return v


# =============================================================================================== writing
def _legacy_tuple(cam_param: Any) -> list:
    """The legacy 8/12-value tuple of a tuple (legacy or named) or CameraModel, validated."""
    camera = camera_from_halcon(cam_param, "cam_param")  # validates; refuses tilt / line scan with a clear error
    values = list(cam_param) if isinstance(cam_param, (list, tuple)) else None
    if values is not None and values and not isinstance(values[0], str) and len(values) in (8, 12):
        return values  # write the caller's numbers as given
    return camera.to_halcon("legacy")


def format_cam_par_file(cam_param: Any, *, halcon_version_line: str | None = None) -> str:
    """The text of a HALCON camera-parameter file for a tuple, as :func:`write_halcon_cam_par_file` writes it.

    Parameters
    ----------
    cam_param : list or CameraModel
        Legacy 8 (division) or 12 (polynomial) values, a named tuple, or a camera model (converted with
        ``to_halcon('legacy')``; a telecentric camera with magnification m != 1 becomes the exactly equivalent
        Focus = 0 tuple).
    halcon_version_line : str, optional
        The version/date comment line; default ``# graphcal <version> --  <date>``. HALCON writes
        ``# HALCON Version 12.0 --  Sat Sep 02 13:16:33 2017``. A missing leading ``#`` is added.

    Returns
    -------
    str
        The file's text, lines ending in ``\\n``.
    """
    values = _legacy_tuple(cam_param)
    layout = _DIVISION if len(values) == 8 else _POLYNOMIAL
    version = version_line(halcon_version_line)
    out = [_HEADER]
    out.extend(f"#    >  {n}\n" for n in layout)
    out.append("#\n##############################################################################\n\n")
    out.append('ParGroup: Camera: Parameter;\n\t"Internal camera parameters";\n\n')
    for name, value in zip(layout, values):
        short, type_line, descr = _ENTRIES[name]
        text = str(int(value)) if name in _INT_NAMES else format_halcon_number(float(value))
        out.append(f'{name}:{short}:\t{text};\n\t{type_line};\n\t"{descr}";\n\n')
    out.append(f"\n#\n{version}\n#\n")
    return "".join(out)


def write_halcon_cam_par_file(
    cam_param: Any, path: Any, *, overwrite: bool = False, halcon_version_line: str | None = None
) -> Path:
    """Write camera parameters to a text file in HALCON 12's ``write_cam_par`` layout.

    Parameters
    ----------
    cam_param : list or CameraModel
        Legacy 8 (division) or 12 (polynomial) values written as given, a named tuple or a camera model
        (written as its legacy tuple). Lengths in the caller's unit.
    path : str or os.PathLike
        Target file; its folder must exist.
    overwrite : bool
        Replace an existing file (default False: an existing file raises InputError).
    halcon_version_line : str, optional
        See :func:`format_cam_par_file`.

    Returns
    -------
    pathlib.Path
        The file written. The write is atomic: a temporary file in the same folder, then ``os.replace``.

    Raises
    ------
    InputError
        Bad tuple (wrong length, NaN, Sx <= 0, ...), existing file without overwrite, missing folder.
    UnsupportedModelError
        Tilt, line-scan or hypercentric cameras, and OpenCV cameras with distortion.
    """
    text = format_cam_par_file(cam_param, halcon_version_line=halcon_version_line)
    return write_atomic(path, text.encode("ascii"), overwrite=overwrite)
