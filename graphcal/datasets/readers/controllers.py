"""Robot-controller pose tables: Universal Robots, KUKA, FANUC, Yaskawa, ABB and a generic Euler form.

A controller reports ``base_H_tool``: the pose of the tool (flange or TCP) in the robot's base frame, mapping tool
coordinates into base coordinates (``p_base = base_H_tool @ p_tool``). Each format reads the controller's own
numbers in the controller's own order, with the controller's default length unit (overridable):

======== =============================== ======= ==================================================================
format   one row                         unit    rotation
======== =============================== ======= ==================================================================
ur       x y z rx ry rz                  m       rotation vector theta * n in rad (ViSP's theta-u); ``p[...]`` too
kuka     X Y Z A B C                     mm      ``Rz(A) Ry(B) Rx(C)``, degrees (intrinsic z-y'-x'')
fanuc    X Y Z W P R                     mm      ``Rz(R) Ry(P) Rx(W)``, degrees (W, P, R about the fixed x, y, z)
yaskawa  X Y Z Rx Ry Rz                  mm      ``Rz(Rz) Ry(Ry) Rx(Rx)``, degrees (fixed x, then y, then z)
abb      x y z q1 q2 q3 q4               mm      unit quaternion, scalar first (q1 = w); RAPID ``[[x,y,z],[q..]...]``
euler    x y z a1 a2 a3                  (none)  ``axes``, ``intrinsic``, ``degrees`` given with the format
======== =============================== ======= ==================================================================

docs/conventions.md, "Robot controllers", names the source of each convention. A file holds one pose (one row, or a
UR ``p[...]`` string) or a table of them: one row per pose, values separated by commas, semicolons, tabs or spaces,
``#`` comments, and an optional header line. A header whose names are the format's own (``X, Y, Z, A, B, C``;
``x [mm]``; UR's RTDE ``actual_TCP_pose_0`` ... ``_5``; ABB's ``qw qx qy qz``) selects the columns by name, in any
order and among other columns; a unit in a header name (``x [m]``, ``A_rad``) that contradicts the unit being read
is an error, not a guess. Malformed input raises :class:`graphcal.errors.FileFormatError` naming the file and the
line.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal import robot
from graphcal.datasets.readers._common import _floats, _read_text, decimal_text
from graphcal.errors import FileFormatError, InputError

__all__ = [
    "ControllerFormat",
    "EulerConvention",
    "CONTROLLER_FORMATS",
    "controller_matrix",
    "controller_values",
    "read_controller_poses",
    "read_controller_rows",
    "write_controller_table",
]


@dataclass(frozen=True)
class EulerConvention:
    """The generic ``euler`` format's convention (see :func:`graphcal.robot.from_euler`).

    axes : three of 'x', 'y', 'z' ('zyx', 'xyz', 'zyz', ...); ``a1`` turns about ``axes[0]`` first.
    intrinsic : True: about the turned axes (z-y'-x''); False: about the fixed base axes.
    degrees : True: angles in degrees; False: radians.
    """

    axes: str
    intrinsic: bool
    degrees: bool


@dataclass(frozen=True)
class ControllerFormat:
    """One controller's pose convention.

    name : the manifest's ``format``.
    columns : the values of one row, in the controller's order.
    unit : the controller's length unit ('m' or 'mm'); None where the manifest must say it (``euler``).
    angle_unit : 'deg' or 'rad' (None for the quaternion and for ``euler``, whose convention says).
    rotation : the rotation convention, in words.
    aliases : other header names of the columns (column -> names), lower case.
    """

    name: str
    columns: tuple[str, ...]
    unit: str | None
    angle_unit: str | None
    rotation: str
    aliases: tuple[tuple[str, tuple[str, ...]], ...] = ()


_UR_RTDE = tuple((c, (f"actual_tcp_pose_{k}", f"target_tcp_pose_{k}")) for k, c in enumerate("x y z rx ry rz".split()))

#: The controller formats by manifest name.
CONTROLLER_FORMATS = {
    "ur": ControllerFormat(
        "ur", ("x", "y", "z", "rx", "ry", "rz"), "m", "rad", "rotation vector theta * n (ViSP's theta-u)", _UR_RTDE
    ),
    "kuka": ControllerFormat("kuka", ("X", "Y", "Z", "A", "B", "C"), "mm", "deg", "Rz(A) Ry(B) Rx(C)"),
    "fanuc": ControllerFormat("fanuc", ("X", "Y", "Z", "W", "P", "R"), "mm", "deg", "Rz(R) Ry(P) Rx(W)"),
    "yaskawa": ControllerFormat("yaskawa", ("X", "Y", "Z", "Rx", "Ry", "Rz"), "mm", "deg", "Rz(Rz) Ry(Ry) Rx(Rx)"),
    "abb": ControllerFormat(
        "abb",
        ("x", "y", "z", "q1", "q2", "q3", "q4"),
        "mm",
        None,
        "unit quaternion q1..q4 = w, x, y, z",
        (("q1", ("qw",)), ("q2", ("qx",)), ("q3", ("qy",)), ("q4", ("qz",))),
    ),
    "euler": ControllerFormat("euler", ("x", "y", "z", "a1", "a2", "a3"), None, None, "axes, intrinsic, degrees"),
}

_LENGTH_COLUMNS = 3


def _format(fmt: str) -> ControllerFormat:
    if fmt not in CONTROLLER_FORMATS:
        raise InputError("format", f"must be one of {', '.join(CONTROLLER_FORMATS)}, got {fmt!r}")
    return CONTROLLER_FORMATS[fmt]


def _convention(fmt: str, euler: EulerConvention | None) -> EulerConvention | None:
    if fmt == "euler" and not isinstance(euler, EulerConvention):
        raise InputError("euler", "format euler needs its convention: axes, intrinsic, degrees")
    return euler


def _angle_unit(fmt: ControllerFormat, euler: EulerConvention | None) -> str | None:
    if fmt.name == "euler" and euler is not None:
        return "deg" if euler.degrees else "rad"
    return fmt.angle_unit


def controller_matrix(fmt: str, values: Sequence[float], *, unit: str, euler: EulerConvention | None = None):
    """``base_H_tool`` (4, 4), metres, from one row of a controller format.

    Parameters
    ----------
    fmt : str
        A key of :data:`CONTROLLER_FORMATS`.
    values : sequence of float
        The row, in the controller's order (6 values, 7 for ``abb``).
    unit : {'m', 'mm'}
        The length unit of x, y, z.
    euler : EulerConvention
        Required for ``euler``.

    Raises
    ------
    InputError
        A wrong number of values, a quaternion that is not of unit length (``abb``), an unknown unit.
    """
    f = _format(fmt)
    conv = _convention(fmt, euler)
    v = [float(x) for x in values]
    if len(v) != len(f.columns):
        raise InputError(fmt, f"needs {len(f.columns)} values {' '.join(f.columns)}, got {len(v)}")
    if fmt == "ur":
        angle = math.hypot(*v[3:])
        if angle > 2 * math.pi + 1e-9:  # UR reports angles in [0, pi]: longer vectors are degrees written
            raise InputError(
                "rx ry rz",
                f"is a rotation vector of length {angle:.4g}: UR's rx, ry, rz are radians, a turn of at most pi "
                "(were degrees written?)",
            )
        return robot.from_rotation_vector(v[:3], v[3:], unit=unit)
    if fmt == "kuka":
        return robot.from_euler_zyx_abc(*v, unit=unit, degrees=True)
    if fmt in ("fanuc", "yaskawa"):
        return robot.from_fixed_xyz_wpr(*v, unit=unit, degrees=True)
    if fmt == "abb":
        return robot.from_position_quaternion(v[:3], v[3:], order="wxyz", unit=unit)
    assert conv is not None
    return robot.from_euler(*v, axes=conv.axes, intrinsic=conv.intrinsic, degrees=conv.degrees, unit=unit)


def controller_values(fmt: str, base_H_tool: Any, *, unit: str, euler: EulerConvention | None = None) -> list[float]:
    """The row of a controller format for one ``base_H_tool`` (4, 4, metres): the inverse of
    :func:`controller_matrix` (angles of an Euler convention at its gimbal lock are one of the equivalent sets;
    the quaternion has ``q1 >= 0``; the rotation vector has its angle in [0, pi])."""
    from graphcal.pose import as_transform, rotation_to_quaternion_wxyz

    f = _format(fmt)
    conv = _convention(fmt, euler)
    h = as_transform(base_H_tool, "base_H_tool")
    if unit not in robot.UNITS:
        raise InputError("unit", f"must be 'm' or 'mm', got {unit!r}")
    t = [float(x) for x in h[:3, 3] / robot.UNITS[unit]]
    R = h[:3, :3]
    if fmt == "ur":
        rot = robot.rotation_vector(R)
    elif fmt == "kuka":
        rot = robot.euler_angles(R, axes="zyx", intrinsic=True, degrees=True)
    elif fmt in ("fanuc", "yaskawa"):
        rot = robot.euler_angles(R, axes="xyz", intrinsic=False, degrees=True)
    elif fmt == "abb":
        rot = rotation_to_quaternion_wxyz(R)
    else:
        assert conv is not None
        rot = robot.euler_angles(R, axes=conv.axes, intrinsic=conv.intrinsic, degrees=conv.degrees)
    out = t + [float(x) for x in rot]
    assert len(out) == len(f.columns)
    return out


# ============================================================================================ reading
_HEADER_NAME = re.compile(r"[A-Za-z_][\w.]*(?:\s*[\[(][^\])]*[\])])?")
_UNIT_WORDS = {"m": "m", "mm": "mm", "meter": "m", "metre": "m", "deg": "deg", "degree": "deg", "rad": "rad"}


def _split_header(s: str) -> list[tuple[str, str | None]]:
    """(name lower case, unit or None) of each header entry: ``x [mm]``, ``x(mm)``, ``x_mm``, ``A``."""
    out = []
    for token in _HEADER_NAME.findall(s):
        m = re.match(r"([A-Za-z_][\w.]*?)\s*[\[(]\s*([^\])]*?)\s*[\])]$", token)
        if m:
            name, unit = m.group(1), m.group(2).lower()
        else:
            m2 = re.match(r"(.+?)_(mm|m|deg|rad)$", token, flags=re.IGNORECASE)
            name, unit = (m2.group(1), m2.group(2).lower()) if m2 else (token, None)
        out.append((name.lower(), _UNIT_WORDS.get(unit.rstrip("s"), unit) if unit else None))
    return out


# A RAPID robtarget or pose: [[x, y, z], [q1, q2, q3, q4], ...] (optionally "CONST robtarget p10 := ...;").
_RAPID = re.compile(r"\[\s*\[([^\[\]]*)\]\s*,\s*\[([^\[\]]*)\]")


def _row_words(s: str) -> list[str]:
    """The values of a row: a UR ``p[...]`` string, a RAPID ``[[x,y,z],[q1,q2,q3,q4],...]``, a bracketed list, or
    values split by , ; tab or space."""
    rapid = _RAPID.search(s)
    if rapid:
        s = rapid.group(1) + "," + rapid.group(2)
    m = re.fullmatch(r"p?\s*\[(.*)\]", s)
    if m:
        s = m.group(1)
    words = (w.strip("\"'") for w in re.split(r"[,;\s]+", s.strip()))  # (spreadsheets may quote values)
    return [w for w in words if w]


def _is_number(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def _columns_by_header(
    p: Path, f: ControllerFormat, header: list[tuple[str, str | None]], unit: str, angle_unit: str | None, line: int
) -> list[int] | None:
    """The positions of the format's columns named by the header, or None when the header does not name them."""
    names = [n for n, _ in header]
    where: dict[str, int] = {}
    for col in f.columns:
        wanted = (col.lower(),) + dict(f.aliases).get(col, ())
        found = [k for k, n in enumerate(names) if n in wanted]
        if len(found) == 1:
            where[col] = found[0]
    if len(where) != len(f.columns):
        others = [g.name for g in CONTROLLER_FORMATS.values() if [c.lower() for c in g.columns] == names]
        if others:
            g = CONTROLLER_FORMATS[others[0]]
            raise FileFormatError(
                p,
                f"the header names the columns of format {g.name} ({' '.join(g.columns)}), but the file is read as "
                f"format {f.name} ({' '.join(f.columns)}): set the format to {g.name}, or fix the header",
                line=line,
            )
        if len(header) != len(f.columns):
            raise FileFormatError(
                p,
                f"the header names {len(header)} columns ({', '.join(n for n, _ in header)}) but format {f.name} "
                f"reads {len(f.columns)} values {' '.join(f.columns)}, and the header does not name them all",
                line=line,
            )
        return None
    for k, col in enumerate(f.columns):
        said = header[where[col]][1]
        expected = unit if k < _LENGTH_COLUMNS else angle_unit
        if said is not None and expected is not None and said in ("m", "mm", "deg", "rad") and said != expected:
            raise FileFormatError(
                p,
                f"the header says column {header[where[col]][0]!r} is in {said}, but format {f.name} reads it in "
                f"{expected}" + (" (set the manifest's unit to match the file)" if k < _LENGTH_COLUMNS else ""),
                line=line,
            )
    return [where[c] for c in f.columns]


def read_controller_poses(
    path: Any, fmt: str, *, unit: str | None = None, euler: EulerConvention | None = None
) -> np.ndarray:
    """The poses of a controller file: one pose, or a table of them (one row per pose, in file order).

    Parameters
    ----------
    path : str or os.PathLike
    fmt : str
        A key of :data:`CONTROLLER_FORMATS`.
    unit : {'m', 'mm'}, optional
        The length unit of x, y, z; default the controller's (``ur`` m; ``kuka``, ``fanuc``, ``yaskawa``, ``abb``
        mm); required for ``euler``.
    euler : EulerConvention
        Required for ``euler``.

    Returns
    -------
    (N, 4, 4) float ndarray
        ``base_H_tool`` per row (the tool's pose in the base frame), metres.

    Raises
    ------
    FileFormatError
        Naming the file and line: a row with the wrong number of values, a value that is not a number, a
        quaternion whose norm is not 1, a header that contradicts the unit, a file without poses.
    """
    return _read(path, fmt, unit, euler, False)[0]


def _read(path: Any, fmt: str, unit: str | None, euler: EulerConvention | None, want_rows: bool):
    f = _format(fmt)
    conv = _convention(fmt, euler)
    unit = unit if unit is not None else f.unit
    if unit not in robot.UNITS:
        raise InputError("unit", f"must be 'm' or 'mm' (format {fmt} has no default), got {unit!r}")
    p, text = _read_text(path)
    angle_unit = _angle_unit(f, conv)
    select: list[int] | None = None
    width = len(f.columns)
    first = True
    poses, rows = [], []
    for k, raw in enumerate(text.splitlines(), start=1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        words = _row_words(s)
        if first and not all(_is_number(w) for w in words):
            # Only the first line may be a header; a later line of words is a row that is not numbers.
            first = False
            names = _split_header(s)
            select, width = _columns_by_header(p, f, names, unit, angle_unit, k), len(names)
            continue
        first = False
        values = _floats(p, words, k)
        if select is not None:
            if len(values) != width:
                raise FileFormatError(
                    p,
                    f"expected {width} values as the header names (its columns {' '.join(f.columns)} read by name), "
                    f"got {len(values)}",
                    line=k,
                )
            values = [values[c] for c in select]
        elif len(values) != len(f.columns):
            raise FileFormatError(
                p,
                f"expected {len(f.columns)} values {' '.join(f.columns)} (format {fmt}), got {len(values)}",
                line=k,
            )
        try:
            poses.append(controller_matrix(fmt, values, unit=unit, euler=conv))
        except InputError as exc:
            raise FileFormatError(p, f"format {fmt}: {exc.parameter} {exc.problem}", line=k) from None
        rows.append(values)
    if not poses:
        raise FileFormatError(p, f"holds no poses (format {fmt}: rows of {' '.join(f.columns)})")
    return (np.array(rows) if want_rows else np.array(poses)), unit


def read_controller_rows(
    path: Any, fmt: str, *, unit: str | None = None, euler: EulerConvention | None = None
) -> np.ndarray:
    """The numbers of a controller file as it holds them, (N, 6) or (N, 7), in the format's column order (columns
    picked by a header's names); the same checks as :func:`read_controller_poses`. For re-reading the numbers
    under another convention (:mod:`graphcal.datasets.readings`)."""
    return _read(path, fmt, unit, euler, True)[0]


# ============================================================================================ writing
def write_controller_table(
    path: Any,
    base_H_tool: Any,
    fmt: str,
    *,
    unit: str | None = None,
    euler: EulerConvention | None = None,
    header: bool = True,
    delimiter: str = ",",
    overwrite: bool = False,
) -> Path:
    """Write poses as a table of a controller format, one row per pose (what :func:`read_controller_poses` reads).

    Parameters
    ----------
    path : str or os.PathLike
    base_H_tool : (N, 4, 4) or (4, 4) float array-like
        The tool's poses in the base frame, metres.
    fmt : str
        A key of :data:`CONTROLLER_FORMATS`.
    unit : {'m', 'mm'}, optional
        Default the controller's; required for ``euler``.
    euler : EulerConvention
        Required for ``euler``.
    header : bool
        Start with a header line naming the columns and units (``X [mm], ..., A [deg], ...``).
    delimiter : str
        ``','`` (CSV), ``'\\t'`` or ``' '``.
    overwrite : bool
        Replace an existing file (without it an existing file is an error: nothing is overwritten silently).

    Returns
    -------
    pathlib.Path
        The file written. Numbers have 15 significant digits (``decimal_text`` of readers._common).
    """
    from graphcal.io.atomic import write_atomic

    f = _format(fmt)
    conv = _convention(fmt, euler)
    unit = unit if unit is not None else f.unit
    if unit not in robot.UNITS:
        raise InputError("unit", f"must be 'm' or 'mm' (format {fmt} has no default), got {unit!r}")
    if delimiter not in (",", "\t", " ", ";"):
        raise InputError("delimiter", f"must be ',', ';', a tab or a space, got {delimiter!r}")
    hs = np.asarray(base_H_tool, dtype=float)
    if hs.shape == (4, 4):
        hs = hs[None]
    if hs.ndim != 3 or hs.shape[1:] != (4, 4) or len(hs) == 0:
        raise InputError("base_H_tool", f"must be (N, 4, 4), got shape {hs.shape}")
    angle_unit = _angle_unit(f, conv)
    lines = []
    if header:
        units = [unit] * _LENGTH_COLUMNS + [angle_unit] * (len(f.columns) - _LENGTH_COLUMNS)
        names = [c if u is None else f"{c} [{u}]" for c, u in zip(f.columns, units)]
        lines.append(delimiter.join(names) if delimiter != " " else " ".join(n.replace(" ", "") for n in names))
    for h in hs:
        values = controller_values(fmt, h, unit=unit, euler=conv)
        lines.append(delimiter.join(decimal_text(v) for v in values))
    return write_atomic(path, "\n".join(lines) + "\n", overwrite=overwrite)
