"""CSV pose streams ``[t,] x, y, z, q1..q4`` (ETH's hand_eye_calibration time series), with an optional header.

A header line (the first line whose fields are not numbers, or a ``#`` comment whose fields name columns, as EuRoC's
``#timestamp, p_RS_R_x [m], ...`` does; comments before it that name none are the file's notes) is read for its column
names: when it names the time (``t``, ``time``, ``timestamp``, ``stamp``, ``%time``), the positions (``x``, ``tx``,
``p_x``, ``position.x``, ``p_RS_R_x``, ...) and the quaternion (``qx``, ``q_w``, ``orientation.w``, ``q_RS_w``, ...),
the columns are picked by name, in any order and among other columns; the layout the manifest declares
(``quaternion_order``, ``time_column``, ``unit``) is checked against it, and a contradiction is an error naming the key
(:class:`HeaderContradiction`). A header that names none of them is skipped and the columns read by position.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.readers._common import _floats, _is_float, _read_text, _scale
from graphcal.errors import FileFormatError, InputError
from graphcal.robot import from_position_quaternion

__all__ = ["read_pose_csv", "HeaderContradiction"]


class HeaderContradiction(InputError):
    """The file's header names a layout other than the one declared; ``parameter`` is the key to change
    (``quaternion_order``, ``time_column`` or ``unit``), ``problem`` names the file and what its header says."""


# Stamp units a header may give (``timestamp [ns]``), in seconds.
_TIME_UNITS = {"s": 1, "sec": 1, "ms": 10**3, "us": 10**6, "µs": 10**6, "ns": 10**9}
_LENGTH_UNITS = {"m": "m", "mm": "mm", "meter": "m", "metre": "m", "meters": "m", "metres": "m"}
_TIME_WORDS = {"t", "time", "times", "timestamp", "stamp", "time_stamp"}
_POSITION_WORDS = {"", "p", "t", "pos", "position", "trans", "translation", "xyz"}
_QUATERNION_WORDS = {"q", "quat", "quaternion", "orientation", "rotation", "rot"}
# One header field: its name and an optional unit in brackets, ``x [m]``, ``timestamp(ns)``, ``q_RS_w []``.
_FIELD = re.compile(r"^\s*[#%]?\s*(?P<name>[^\[\]()]*?)\s*(?:[\[(]\s*(?P<unit>[^\])]*?)\s*[\])])?\s*$")
_ROLES = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")


def _role(name: str) -> str | None:
    """The column a header name stands for (one of ``_ROLES``), or None."""
    tokens = [w for w in re.split(r"[._\s/:-]+", name.lower().lstrip("#%")) if w]
    if not tokens:
        return None
    if tokens[-1] in _TIME_WORDS and len(tokens) <= 3 and (len(tokens) == 1 or tokens[-1] != "t"):
        return "t"  # (t, time, header.stamp, field.header.stamp; not t_x)
    last = tokens[-1]
    if len(last) == 2 and last[1] in "xyzw" and last[0] in "pqt":  # qx, tx, px
        tokens, last = tokens[:-1] + [last[0], last[1]], last[1]
    if last not in ("x", "y", "z", "w"):
        return None
    before = set(tokens[:-1])
    if before & _QUATERNION_WORDS or last == "w":
        return "q" + last
    if not before or before & _POSITION_WORDS or tokens[0] == "field":
        return last
    if "p" in {w[0] for w in tokens[:-1]}:  # EuRoC's p_RS_R_x
        return last
    return None


@dataclass(frozen=True)
class _Header:
    """A header's columns by role (index into the line's fields) and units, the line number and field count."""

    columns: dict
    units: dict
    line: int
    width: int
    names: list

    def order(self) -> str:
        """The quaternion order the header names: w first or last."""
        return "wxyz" if self.columns["qw"] < self.columns["qx"] else "xyzw"


def _header(fields: list[str], line: int) -> _Header | None:
    """The named layout of a header line, or None when it does not name x, y, z and the quaternion (each once)."""
    parsed = [_FIELD.match(f) for f in fields]
    names = [m.group("name") if m else f.strip() for m, f in zip(parsed, fields)]
    units = [(m.group("unit") or "").strip() if m else "" for m in parsed]
    columns: dict = {}
    unit_of: dict = {}
    for k, name in enumerate(names):
        role = _role(name)
        if role is None:
            continue
        if role in columns:
            return None  # two columns claim it: the names do not pick one
        columns[role] = k
        unit_of[role] = units[k]
    if not all(r in columns for r in _ROLES[1:]):
        return None
    return _Header(columns, unit_of, line, len(fields), names)


def _check_layout(p: Path, h: _Header, unit: str, quaternion_order: str, time_column: bool | None) -> bool:
    """The time column's presence the header names, after checking it against the declared layout."""
    said = f"{p.name}'s header (line {h.line}) names the columns {', '.join(h.names)}"
    if h.order() != quaternion_order:
        raise HeaderContradiction(
            "quaternion_order",
            f"is {quaternion_order}, but {said}: the quaternion is {h.order()} "
            f"({'w first' if h.order() == 'wxyz' else 'w last'}); "
            f"set quaternion_order: {h.order()}, or fix the header",
        )
    has_time = "t" in h.columns
    if time_column is not None and time_column != has_time:
        raise HeaderContradiction(
            "time_column",
            f"is {str(time_column).lower()}, but {said}, "
            + ("with a time stamp" if has_time else "without a time stamp")
            + f"; set time_column: {str(has_time).lower()}, or fix the header",
        )
    for role in ("x", "y", "z"):
        u = h.units[role].lower()
        if u and _LENGTH_UNITS.get(u, u) != unit:
            raise HeaderContradiction(
                "unit",
                f"is {unit}, but {said}: column {h.names[h.columns[role]]!r} is in {u}; set unit: "
                f"{_LENGTH_UNITS.get(u, u)}, or fix the header",
            )
    if has_time:
        u = h.units["t"]
        if u and u.lower() not in _TIME_UNITS:
            raise FileFormatError(
                p,
                f"the header gives the time stamps in {u!r}: graphcal reads s, ms, us or ns ({', '.join(_TIME_UNITS)})",
                line=h.line,
            )
    return has_time


def _stamp(p: Path, word: str, per_second: int, line: int) -> float:
    """A stamp in seconds; integer stamps in ms, us or ns divided exactly (one rounding: 19-digit ns stamps)."""
    if per_second != 1 and re.fullmatch(r"[+-]?\d+", word.strip()):
        return int(word) / per_second
    return _floats(p, [word], line)[0] / per_second


def read_pose_csv(
    path: Any, *, unit: str, quaternion_order: str, time_column: bool | None = True
) -> tuple[np.ndarray | None, np.ndarray]:
    """A CSV pose stream: one pose per line, ``[t,] x, y, z, q1, q2, q3, q4`` ('#' comments; an optional header).

    ETH's hand_eye_calibration streams are ``t [s], x, y, z [m], qx, qy, qz, qw`` (Hamilton, scalar last):
    ``*_base_link_sr300_hinge.csv`` = base_H_tool, ``*_target_ir.csv`` = target_H_cam (the camera in the target
    frame). The streams of a recording are NOT synchronised: pair them only after time alignment.

    A header line naming the columns (module docstring) picks them by name; its time unit (``timestamp [ns]``)
    converts the stamps to seconds; without one, stamps are seconds.

    Parameters
    ----------
    unit : {'m', 'mm'}
        Position unit, REQUIRED.
    quaternion_order : {'wxyz', 'xyzw'}
        REQUIRED. Quaternions are normalised (the ETH files are printed with rounding).
    time_column : bool or None
        The first column is a time stamp in seconds; None: as a naming header says (without one: True).

    Returns
    -------
    times : (N,) float ndarray or None
        Seconds.
    poses : (N, 4, 4) float ndarray
        Metres.

    Raises
    ------
    HeaderContradiction
        The header names another quaternion order, time column or length unit than declared.
    FileFormatError
        Naming the file and line: a line of other than the expected number of values, a value not a number, a
        quaternion whose norm is not 1, stamps going backwards, a file without poses.
    """
    p, text = _read_text(path)
    _scale(unit, p)
    if quaternion_order not in ("wxyz", "xyzw"):
        raise InputError("quaternion_order", f"must be 'wxyz' or 'xyzw', got {quaternion_order!r}")
    header: _Header | None = None
    per_second = 1
    first = True
    times, poses = [], []
    for k, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        words = [w.strip() for w in s.split(",")]
        if first:
            comment = s.startswith("#")
            numbers = [_is_float(w.lstrip("#")) for w in words]
            if comment or not any(numbers):
                header = _header(words, k)
                if header is not None:
                    time_column = _check_layout(p, header, unit, quaternion_order, time_column)
                    per_second = _TIME_UNITS[header.units["t"].lower()] if header.units.get("t") else 1
                # Comments that name no columns come before the header (a file's own notes): keep looking.
                first = header is None and comment
                continue
            first = False
            # (a first line of numbers and words is a bad data line: _floats below says which word)
        if s.startswith("#"):
            continue
        want = 8 if time_column in (True, None) else 7
        if header is not None:
            if len(words) != header.width:
                raise FileFormatError(
                    p, f"expected {header.width} comma-separated values as the header names, got {len(words)}", line=k
                )
            t_word = words[header.columns["t"]] if "t" in header.columns else None
            order = ("x", "y", "z", "qw", "qx", "qy", "qz") if quaternion_order == "wxyz" else _ROLES[1:]
            pose_words = [words[header.columns[r]] for r in order]
        else:
            if len(words) != want:
                raise FileFormatError(p, f"expected {want} comma-separated values, got {len(words)}", line=k)
            t_word, pose_words = (words[0], words[1:]) if want == 8 else (None, words)
        if t_word is not None:
            times.append(_stamp(p, t_word, per_second, k))
        vals = _floats(p, pose_words, k)
        poses.append(_pose(p, vals, quaternion_order, unit, k))
    if not poses:
        raise FileFormatError(p, "holds no poses")
    t = np.array(times) if times else None
    if t is not None and np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0)) + 2
        raise FileFormatError(p, f"time stamps go backwards at pose {k}")
    return t, np.array(poses)


def _pose(p: Path, vals: list[float], quaternion_order: str, unit: str, line: int) -> np.ndarray:
    q = np.array(vals[3:7])
    norm = float(np.linalg.norm(q))
    if not 0.9 < norm < 1.1:
        raise FileFormatError(p, f"quaternion norm is {norm:.4g}, not 1", line=line)
    try:
        return from_position_quaternion(vals[:3], q / norm, order=quaternion_order, unit=unit)
    except InputError as exc:
        raise FileFormatError(p, str(exc), line=line) from None
