"""HALCON's text files (poses, camera parameters, plate descriptions): what the three readers and writers share.

- reading: the text of a file's bytes, its significant lines (blank lines and ``#`` comments left out, with their
  1-based numbers for error messages; pose and plate files split them at white space into a key and values), and
  numbers parsed to finite floats with a :class:`~graphcal.errors.FileFormatError` naming the file and the line;
- writing: numbers with MSVC's three-digit exponent (``7.40108791846211e-006``, as HALCON on Windows writes them)
  and the ``# <who> --  <date>`` version line that closes every file HALCON writes.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from graphcal._version import __version__
from graphcal.errors import FileFormatError, InputError

__all__ = [
    "decode_text",
    "significant_lines",
    "parse_number",
    "three_digit_exponent",
    "format_halcon_number",
    "halcon_date_line",
    "version_line",
]

_DAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


# =============================================================================================== reading
def decode_text(raw: bytes) -> str:
    """The text of a file's bytes: UTF-8, else Latin-1 (HALCON on Windows writes the local code page).

    Parameters
    ----------
    raw : bytes
        The file's content.

    Returns
    -------
    str
        The decoded text (never fails: every byte is a Latin-1 character).
    """
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def significant_lines(text: str) -> list[tuple[int, str]]:
    """The lines that carry content, stripped, with their 1-based line numbers.

    Parameters
    ----------
    text : str
        A file's text (any line ends).

    Returns
    -------
    list of (int, str)
        ``(line number, stripped line)`` for every line that is neither blank nor a comment (``#`` first, after
        leading white space), in file order.
    """
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            out.append((lineno, stripped))
    return out


def parse_number(token: str, source: Path, line: int, message: str = "value {token!r} is {problem}") -> float:
    """A token of a HALCON text file as a finite float, or FileFormatError naming the file and the line.

    Parameters
    ----------
    token : str
        The text read (``'0.0161703501831999'``, ``'7.4e-006'``, ``'640'``).
    source : pathlib.Path
        The file, for the message.
    line : int
        The token's 1-based line number, for the message.
    message : str
        The problem's wording, a format string with ``{token!r}`` (or ``{token}``) for the text read and
        ``{problem}`` for ``'not a number'`` or ``'not finite'``.

    Returns
    -------
    float

    Raises
    ------
    FileFormatError
        If the token is not a number, or is NaN or infinite.
    """
    try:
        value = float(token)
    except ValueError:
        raise FileFormatError(source, message.format(token=token, problem="not a number"), line=line) from None
    if not math.isfinite(value):
        raise FileFormatError(source, message.format(token=token, problem="not finite"), line=line)
    return value


# =============================================================================================== writing
def three_digit_exponent(text: str) -> str:
    """A C ``printf`` number with its exponent widened to a sign and three digits, as MSVC prints it.

    Parameters
    ----------
    text : str
        ``%g``-style text (``'7.4e-06'``, ``'1e+20'``, ``'0.5'``).

    Returns
    -------
    str
        ``'7.4e-006'``, ``'1e+020'``; text without an exponent unchanged.
    """
    mant, sep, exp = text.partition("e")
    if not sep:
        return text
    sign = exp[0] if exp[0] in "+-" else "+"
    return f"{mant}e{sign}{int(exp.lstrip('+-')):03d}"


def format_halcon_number(value: float) -> str:
    """Format a number as HALCON writes it in text files: C ``%.15g``, with a three-digit exponent.

    Integral values print without a decimal point (``0``, ``1118``); 15 significant digits otherwise. The
    exponent has a sign and three digits (``7.4e-006``), as in the HALCON 12.0 files in the reference set (the
    only HALCON-written exponents we have; see docs/conventions.md).

    Parameters
    ----------
    value : float
        A finite number.

    Returns
    -------
    str
    """
    return three_digit_exponent(f"{float(value):.15g}")


def halcon_date_line(when: time.struct_time | None = None, who: str | None = None) -> str:
    """The version/date comment line, in HALCON's layout: ``# <who> --  Thu May 22 10:40:11 2025``.

    Parameters
    ----------
    when : time.struct_time, optional
        Local time to write (default: now).
    who : str, optional
        Text before the ``--`` (default ``graphcal <version>``); HALCON writes ``HALCON Version 24.11``.

    Returns
    -------
    str
        The line, without a line end.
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


def version_line(line: Any) -> str:
    """The version/date line a writer puts in a file: the caller's, checked, or :func:`halcon_date_line` of now.

    Parameters
    ----------
    line : str or None
        A single line (e.g. the one read from a HALCON file, to reproduce it byte for byte); a missing leading
        ``"# "`` is added, since the line must stay a comment for the file to parse. None: the default line.

    Returns
    -------
    str
        The line, without a line end.

    Raises
    ------
    InputError
        ``halcon_version_line`` that is not a string, or holds more than one line.
    """
    if line is None:
        return halcon_date_line()
    if not isinstance(line, str):
        raise InputError("halcon_version_line", f"must be a string, got {type(line).__name__}")
    line = line.rstrip("\r\n")
    if "\n" in line or "\r" in line:
        raise InputError("halcon_version_line", "must be a single line")
    return line if line.startswith("#") else "# " + line
