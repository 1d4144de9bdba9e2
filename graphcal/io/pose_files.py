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

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from graphcal.errors import FileFormatError, InputError
from graphcal.io.atomic import check_target, write_atomic
from graphcal.io.halcon_text import (
    decode_text,
    format_halcon_number,
    halcon_date_line,
    parse_number,
    significant_lines,
    version_line,
)
from graphcal.io.limits import read_limited
from graphcal.pose import VALID_TYPE_CODES, check_halcon_pose

__all__ = [
    "read_halcon_pose_file",
    "write_halcon_pose_file",
    "read_halcon_version_line",
    "format_halcon_number",
    "halcon_date_line",
]


def _pose_file_text(pose: list, version: str, notes: Sequence[str] = ()) -> str:
    r = " ".join(format_halcon_number(v) for v in pose[3:6])
    t = " ".join(format_halcon_number(v) for v in pose[0:3])
    lines = [
        "# ",
        "# 3D POSE PARAMETERS: rotation and translation",
        "# ",
        *(f"# {note}" for note in notes),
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
        version,
        "",
        "# ",
    ]
    return "\n".join(lines) + "\n"


def write_halcon_pose_file(
    pose: Any,
    path: Any,
    *,
    overwrite: bool = False,
    halcon_version_line: str | None = None,
    notes: Sequence[str] = (),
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
    notes : sequence of str
        graphcal extension: comment lines under the header (a warning that the result is untrusted); HALCON's
        ``read_pose`` skips comments. One line each, no line breaks.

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
    if any("\n" in n or "\r" in n for n in notes):
        raise InputError("notes", "must be single lines (a line break would end the comment)")
    data = _pose_file_text(values, version_line(halcon_version_line), notes).encode("ascii", errors="replace")
    return write_atomic(target, data, overwrite=overwrite)


_COUNTS = {"f": 1, "r": 3, "t": 3}
#: The largest magnitude of a pose file's numbers, in any unit: translations of a million km in metres, angles of
#: a million turns, Rodriguez vectors 1e-7 deg from 180 deg; beyond it a number is garbage whose squares overflow.
MAX_POSE_VALUE = 1e9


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
        non-numbers, a number beyond :data:`MAX_POSE_VALUE` in magnitude, a key given twice, an unknown key, a
        type code outside 0-5, 8-13, a file beyond the size limit (graphcal.io.limits).
    InputError
        If the file cannot be opened.

    Notes
    -----
    Blank lines and lines starting with ``#`` are ignored, so the comment wording does not matter (files
    written by other tools say "Rodriguez-vector" or "Translational vector"). Windows line ends are accepted.
    """
    raw = read_limited(path, "text")
    source = Path(os.fspath(path))
    found: dict[str, tuple[list[str], int]] = {}
    for lineno, line in significant_lines(decode_text(raw)):
        key, *tokens = line.split()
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
        values = [parse_number(tok, source, lineno, f"'{key}' value {{token!r}} is {{problem}}") for tok in tokens]
        for tok, v in zip(tokens, values):
            if abs(v) > MAX_POSE_VALUE:
                raise FileFormatError(
                    source,
                    f"'{key}' value {tok} is out of range for a pose (|value| <= {MAX_POSE_VALUE:g}): a corrupt "
                    "number?",
                    line=lineno,
                )
        return values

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
    for line in read_limited(path, "text").decode("latin-1").splitlines():
        if line.startswith("#") and " --  " in line:
            return line
    return None
