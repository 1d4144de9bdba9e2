"""HALCON pose text files, as ``write_pose`` writes them and ``read_pose`` reads them.

The layout (HALCON 12.0 and 24.11 write it identically, apart from the version/date line)::

    #·
    # 3D POSE PARAMETERS: rotation and translation
    #·
    <blank>
    # Used representation type:
    f 0
    <blank>
    # Rotation angles [deg] or Rodriguez vector:
    r 179.957309797092 22.8054340584399 182.147134807826
    <blank>
    # Translation vector (x y z [m]):
    t -0.137452267387545 0.663311119186172 0.536067785552664
    <blank>
    #·
    # HALCON Version 24.11 --  Thu May 22 10:40:11 2025
    <blank>
    #·

(``·`` marks the trailing space of the lines that read ``"# "``.) Numbers are stored as given, with no unit
conversion: HALCON writes mm values under the "[m]" comment when the pose is in mm.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

from graphcal._version import __version__
from graphcal.errors import FileFormatError, InputError
from graphcal.io.atomic import check_target, write_atomic
from graphcal.pose import VALID_TYPE_CODES, check_halcon_pose

__all__ = [
    "read_halcon_pose_file",
    "write_halcon_pose_file",
    "read_halcon_version_line",
    "format_halcon_number",
    "halcon_date_line",
]

_DAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def format_halcon_number(value: float) -> str:
    """Format a number as HALCON writes it in text files: C ``%.15g``, with a three-digit exponent.

    Integral values print without a decimal point (``0``, ``1118``); 15 significant digits otherwise. The
    exponent has a sign and three digits (``7.4e-006``), as in the HALCON 12.0 files in the reference set (the
    only HALCON-written exponents we have; see docs/conventions.md).

    Parameters
    ----------
    value : float
        A finite number.
    """
    text = f"{float(value):.15g}"
    mant, sep, exp = text.partition("e")
    if sep:
        sign = exp[0] if exp[0] in "+-" else "+"
        digits = exp.lstrip("+-")
        text = f"{mant}e{sign}{int(digits):03d}"
    return text


def halcon_date_line(when: time.struct_time | None = None, who: str | None = None) -> str:
    """The version/date comment line, in HALCON's layout: ``# <who> --  Thu May 22 10:40:11 2025``.

    Parameters
    ----------
    when : time.struct_time, optional
        Local time to write (default: now).
    who : str, optional
        Text before the ``--`` (default ``graphcal <version>``); HALCON writes ``HALCON Version 24.11``.
    """
    if who is None:
        who = f"graphcal {__version__}"
    t = time.localtime() if when is None else when
    # Fixed English names and a zero-padded day, independent of the locale (HALCON writes "Sep 02").
    stamp = (
        f"{_DAYS[t.tm_wday]} {_MONTHS[t.tm_mon - 1]} {t.tm_mday:02d} "
        f"{t.tm_hour:02d}:{t.tm_min:02d}:{t.tm_sec:02d} {t.tm_year}"
    )
    return f"# {who} --  {stamp}"


def _pose_file_text(pose: list, version_line: str) -> str:
    r = " ".join(format_halcon_number(v) for v in pose[3:6])
    t = " ".join(format_halcon_number(v) for v in pose[0:3])
    lines = [
        "# ",
        "# 3D POSE PARAMETERS: rotation and translation",
        "# ",
        "",
        "# Used representation type:",
        f"f {int(pose[6])}",
        "",
        "# Rotation angles [deg] or Rodriguez vector:",
        f"r {r}",
        "",
        "# Translation vector (x y z [m]):",
        f"t {t}",
        "",
        "# ",
        version_line,
        "",
        "# ",
    ]
    return "\n".join(lines) + "\n"


def _check_version_line(line: Any) -> str:
    if not isinstance(line, str):
        raise InputError("halcon_version_line", f"must be a string, got {type(line).__name__}")
    line = line.rstrip("\r\n")
    if "\n" in line or "\r" in line:
        raise InputError("halcon_version_line", "must be a single line")
    if not line.startswith("#"):
        # It must stay a comment, or the file would no longer parse.
        line = "# " + line
    return line


def write_halcon_pose_file(
    pose: Any, path: Any, *, overwrite: bool = False, halcon_version_line: str | None = None
) -> Path:
    """Write a 7-value HALCON pose to a text file in HALCON's ``write_pose`` layout.

    Parameters
    ----------
    pose : sequence of 7 numbers
        ``[Tx, Ty, Tz, R1, R2, R3, Type]`` written as given (no unit conversion, no angle wrapping).
    path : str or os.PathLike
        Target file. Its folder must exist.
    overwrite : bool
        If False (default) an existing file is never replaced (InputError).
    halcon_version_line : str, optional
        The version/date comment line to write (e.g. the one read from a HALCON file, to reproduce it byte
        for byte). A leading ``"# "`` is added if missing. Default: ``# graphcal <version> --  <date>``.

    Returns
    -------
    pathlib.Path
        The path written.

    Notes
    -----
    The write is atomic: the text goes to a temporary file in the same folder, which then replaces the target
    with ``os.replace``, so a crash never leaves a half-written pose file.
    """
    p = check_halcon_pose(pose, "pose")
    values = [float(v) for v in p[:6]] + [int(p[6])]
    target = check_target(path, overwrite)
    version_line = halcon_date_line() if halcon_version_line is None else _check_version_line(halcon_version_line)
    data = _pose_file_text(values, version_line).encode("ascii", errors="replace")
    return write_atomic(target, data, overwrite=overwrite)


_COUNTS = {"f": 1, "r": 3, "t": 3}


def read_halcon_pose_file(path: Any) -> list:
    """Read a HALCON pose text file (as written by ``write_pose``).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    list
        ``[Tx, Ty, Tz, R1, R2, R3, Type]``: 6 floats as stored (no unit conversion) and the int type code.

    Raises
    ------
    FileFormatError
        Names the file and the 1-based line: missing ``f``/``r``/``t`` line, wrong number of values,
        non-numbers, a key given twice, an unknown key, or a type code outside 0-5, 8-13.
    InputError
        If the file cannot be opened.

    Notes
    -----
    Blank lines and lines starting with ``#`` are ignored, so the comment wording does not matter (files
    written by other tools say "Rodriguez-vector" or "Translational vector"). Windows line ends are accepted.
    """
    try:
        source = Path(os.fspath(path))
    except TypeError:
        raise InputError("path", f"must be a file path, got {type(path).__name__}") from None
    try:
        raw = source.read_bytes()
    except OSError as exc:
        raise FileFormatError(source, f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    found: dict[str, tuple[list[str], int]] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        key, *tokens = stripped.split()
        if key not in _COUNTS:
            raise FileFormatError(source, f"unknown key {key!r} (expected 'f', 'r' or 't')", line=lineno)
        if key in found:
            raise FileFormatError(source, f"key {key!r} given twice (first on line {found[key][1]})", line=lineno)
        if len(tokens) != _COUNTS[key]:
            raise FileFormatError(source, f"'{key}' needs {_COUNTS[key]} value(s), got {len(tokens)}", line=lineno)
        found[key] = (tokens, lineno)
    for key, what in (("f", "representation type"), ("r", "rotation"), ("t", "translation")):
        if key not in found:
            raise FileFormatError(source, f"no '{key}' line ({what}) found")

    def numbers(key: str) -> list[float]:
        tokens, lineno = found[key]
        out = []
        for tok in tokens:
            try:
                v = float(tok)
            except ValueError:
                raise FileFormatError(source, f"'{key}' value {tok!r} is not a number", line=lineno) from None
            if not math.isfinite(v):
                raise FileFormatError(source, f"'{key}' value {tok!r} is not finite", line=lineno)
            out.append(v)
        return out

    (code_tok,), code_line = found["f"]
    try:
        code = int(code_tok)
    except ValueError:
        raise FileFormatError(source, f"representation type {code_tok!r} is not an integer", line=code_line) from None
    if code not in VALID_TYPE_CODES:
        raise FileFormatError(source, f"unknown representation type {code} (valid: 0-5, 8-13)", line=code_line)
    return numbers("t") + numbers("r") + [code]


def read_halcon_version_line(path: Any) -> str | None:
    """The ``# HALCON Version ...`` (or any ``# ... --  <date>``) comment line of a pose file, or None.

    Useful to rewrite a HALCON file byte for byte (pass it as ``halcon_version_line``).
    """
    for line in Path(os.fspath(path)).read_text(encoding="latin-1").splitlines():
        if line.startswith("#") and " --  " in line:
            return line
    return None
