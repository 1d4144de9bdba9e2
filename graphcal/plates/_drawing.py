"""What a calibration object looks like: flat shapes in its own frame, and their printable vector files.

A :class:`Drawing` is a list of filled shapes (convex polygons and circles) in the object's plane, painted in
order over each other (painter's algorithm). The first shape is the object's outline, the sheet it is
printed on; what lies outside it is not part of the object. Each shape has a reflectance: 0 black, 1 white.

The same drawing serves two purposes, so that a printed object and a rendered one cannot disagree:

* :meth:`Drawing.paint` evaluates the reflectance at points of the plane (the renderer samples it);
* :func:`write_svg`, :func:`write_pdf` and :func:`write_ps` print it at true scale.

Coordinates are metres in the object frame (z = 0 plane). ``front_y_down`` tells how the object is seen
from its printed side: True when its y axis points down with x to the right (z into the object: HALCON's
plate, chessboards, OpenCV boards), False when y points up (z out of the face, toward the viewer: RCT's
modified circle grid). The vector files show the printed side as a viewer sees it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import InputError
from graphcal.io.atomic import check_target, write_atomic

__all__ = ["Polygon", "Circle", "Drawing", "write_svg", "write_pdf", "write_ps", "write_atomic", "check_target"]

# Cells of the acceleration grid of Drawing.paint, per side of the outline's bounding box.
_GRID_CELLS = 64
# Page margin around the object in the vector files [m] and the caption's text height [m].
_MARGIN = 0.010
_CAPTION_HEIGHT = 0.003


@dataclass(frozen=True, eq=False)
class Polygon:
    """A filled convex polygon.

    Parameters
    ----------
    vertices : (K, 3 <= K) array_like of float
        Corners in order (either direction), object frame, metres.
    value : float
        Reflectance, 0 (black) to 1 (white).
    """

    vertices: np.ndarray
    value: float

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float).reshape(-1, 2)
        if len(v) < 3:
            raise InputError("vertices", f"a polygon needs at least 3 corners, got {len(v)}")
        # Counter-clockwise in the (x, y) frame, so that "inside" is "left of every edge".
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if area2 < 0:
            v = v[::-1].copy()
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "value", float(self.value))
        box = (float(v[:, 0].min()), float(v[:, 1].min()), float(v[:, 0].max()), float(v[:, 1].max()))
        object.__setattr__(self, "_box", box)
        # Axis-aligned rectangles get a faster test.
        is_rect = len(v) == 4 and all(
            (v[k, 0] == v[(k + 1) % 4, 0]) != (v[k, 1] == v[(k + 1) % 4, 1]) for k in range(4)
        )
        object.__setattr__(self, "_is_rect", bool(is_rect))

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) [m]."""
        return self._box

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Which points (x, y) lie inside (boundary included)."""
        if self._is_rect:
            x0, y0, x1, y1 = self._box
            inside = x >= x0
            inside &= x <= x1
            inside &= y >= y0
            inside &= y <= y1
            return inside
        inside = np.ones(x.shape, dtype=bool)
        v = self.vertices
        for k in range(len(v)):
            (x0, y0), (x1, y1) = v[k], v[(k + 1) % len(v)]
            inside &= (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) >= 0.0
        return inside


@dataclass(frozen=True)
class Circle:
    """A filled circle (disc).

    Parameters
    ----------
    centre : (2,) array_like of float
        Object frame, metres.
    radius : float
        Metres, > 0.
    value : float
        Reflectance, 0 (black) to 1 (white).
    """

    centre: tuple
    radius: float
    value: float

    def __post_init__(self) -> None:
        c = tuple(float(v) for v in np.asarray(self.centre, dtype=float).ravel())
        if len(c) != 2:
            raise InputError("centre", f"must have 2 values, got {len(c)}")
        if not self.radius > 0:
            raise InputError("radius", f"must be > 0, got {self.radius}")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "value", float(self.value))

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        (cx, cy), r = self.centre, self.radius
        return cx - r, cy - r, cx + r, cy + r

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx = x - self.centre[0]
        dy = y - self.centre[1]
        return dx * dx + dy * dy <= self.radius * self.radius


def rectangle(xmin: float, ymin: float, xmax: float, ymax: float, value: float) -> Polygon:
    """An axis-aligned filled rectangle."""
    return Polygon(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]), value)


@dataclass(frozen=True, eq=False)
class Drawing:
    """Filled shapes painted in order; the first is the object's outline.

    Parameters
    ----------
    shapes : sequence of Polygon or Circle
        Painter's order. ``shapes[0]`` is the outline (the sheet).
    front_y_down : bool
        True if the object's y axis points down when its printed side is seen with x to the right.
    caption : str
        One line printed under the object in the vector files ("" for none).
    z : float
        The printed face is the plane z = ``z`` of the object frame [m] (HALCON's ``z`` offset; usually 0).
    """

    shapes: tuple
    front_y_down: bool = True
    caption: str = ""
    z: float = 0.0

    def __post_init__(self) -> None:
        shapes = tuple(self.shapes)
        if not shapes:
            raise InputError("shapes", "a drawing needs at least its outline")
        object.__setattr__(self, "shapes", shapes)

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the outline [m]."""
        return self.shapes[0].bbox

    def paint(self, xy: Any) -> np.ndarray:
        """Reflectance at points of the object's plane.

        Parameters
        ----------
        xy : (N, 2) array_like of float
            Points (x, y) in the object frame [m], in the plane of the printed face.

        Returns
        -------
        (N,) ndarray of float
            The value of the last shape containing each point (0 black ... 1 white); NaN outside the outline.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        x = np.ascontiguousarray(xy[:, 0])
        y = np.ascontiguousarray(xy[:, 1])
        out = np.full(len(x), np.nan)
        outline = self.shapes[0]
        inside = np.flatnonzero(outline.contains(x, y))
        if inside.size == 0:
            return out
        out[inside] = outline.value
        if len(self.shapes) == 1:
            return out
        xi, yi = x[inside], y[inside]
        # Bin the points into a coarse grid over the outline's box, sorted by cell, so that each shape only
        # tests the points of the cells its bounding box covers.
        x0, y0, x1, y1 = outline.bbox
        cw = max(x1 - x0, 1e-12) / _GRID_CELLS
        ch = max(y1 - y0, 1e-12) / _GRID_CELLS
        cx = np.clip(((xi - x0) / cw).astype(np.int64), 0, _GRID_CELLS - 1)
        cy = np.clip(((yi - y0) / ch).astype(np.int64), 0, _GRID_CELLS - 1)
        cell = cy * _GRID_CELLS + cx
        order = np.argsort(cell, kind="stable")
        starts = np.searchsorted(cell[order], np.arange(_GRID_CELLS * _GRID_CELLS + 1))
        values = out[inside]
        for shape in self.shapes[1:]:
            bx0, by0, bx1, by1 = shape.bbox
            c0 = max(int((bx0 - x0) / cw), 0)
            c1 = min(int((bx1 - x0) / cw), _GRID_CELLS - 1)
            r0 = max(int((by0 - y0) / ch), 0)
            r1 = min(int((by1 - y0) / ch), _GRID_CELLS - 1)
            if c1 < c0 or r1 < r0:
                continue
            pieces = [order[starts[r * _GRID_CELLS + c0] : starts[r * _GRID_CELLS + c1 + 1]] for r in range(r0, r1 + 1)]
            idx = np.concatenate(pieces) if len(pieces) > 1 else pieces[0]
            if idx.size == 0:
                continue
            hit = idx[shape.contains(xi[idx], yi[idx])]
            values[hit] = shape.value
        out[inside] = values
        return out


# ============================================================================================== files
def _page(drawing: Drawing) -> tuple[float, float, float, float, float]:
    """Page width and height [m] and the map object -> page: (x_offset, y_offset, y_sign).

    Page coordinates have their origin at the top-left corner and y down (the viewer's view of the printed
    side); page = (x - x_offset, y_sign * y - y_offset).
    """
    x0, y0, x1, y1 = drawing.bbox
    caption = (_CAPTION_HEIGHT * 2.5) if drawing.caption else 0.0
    width = (x1 - x0) + 2 * _MARGIN
    height = (y1 - y0) + 2 * _MARGIN + caption
    if drawing.front_y_down:
        return width, height, x0 - _MARGIN, y0 - _MARGIN, 1.0
    return width, height, x0 - _MARGIN, -y1 - _MARGIN, -1.0


def _page_shapes(drawing: Drawing):
    """Yield ('polygon', (K, 2) page mm) or ('circle', (cx, cy, r) page mm), with the grey value."""
    _, _, xo, yo, ys = _page(drawing)
    for shape in drawing.shapes:
        if isinstance(shape, Polygon):
            v = shape.vertices
            pts = np.column_stack([(v[:, 0] - xo) * 1e3, (ys * v[:, 1] - yo) * 1e3])
            yield "polygon", pts, shape.value
        else:
            cx, cy = shape.centre
            yield "circle", ((cx - xo) * 1e3, (ys * cy - yo) * 1e3, shape.radius * 1e3), shape.value


def _num(v: float) -> str:
    """A compact, exact-enough decimal for vector files (1e-6 mm resolution)."""
    text = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _grey_hex(value: float) -> str:
    g = int(round(min(max(value, 0.0), 1.0) * 255))
    return f"#{g:02x}{g:02x}{g:02x}"


def _escape_xml(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def svg_text(drawing: Drawing) -> str:
    """The SVG document of a drawing at true scale (user unit = 1 mm)."""
    width, height, _, _, _ = _page(drawing)
    w_mm, h_mm = width * 1e3, height * 1e3
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{_num(w_mm)}mm" height="{_num(h_mm)}mm" '
        f'viewBox="0 0 {_num(w_mm)} {_num(h_mm)}">',
        f'<rect x="0" y="0" width="{_num(w_mm)}" height="{_num(h_mm)}" fill="#ffffff"/>',
    ]
    for kind, geom, value in _page_shapes(drawing):
        colour = _grey_hex(value)
        if kind == "polygon":
            pts = " ".join(f"{_num(px)},{_num(py)}" for px, py in geom)
            lines.append(f'<polygon points="{pts}" fill="{colour}"/>')
        else:
            cx, cy, r = geom
            lines.append(f'<circle cx="{_num(cx)}" cy="{_num(cy)}" r="{_num(r)}" fill="{colour}"/>')
    if drawing.caption:
        size = _CAPTION_HEIGHT * 1e3
        lines.append(
            f'<text x="{_num(_MARGIN * 1e3)}" y="{_num(h_mm - _MARGIN * 1e3 * 0.6)}" '
            'font-family="Helvetica, Arial, sans-serif" '
            f'font-size="{_num(size)}" fill="#000000">{_escape_xml(drawing.caption)}</text>'
        )
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


_KAPPA = 4.0 * (math.sqrt(2.0) - 1.0) / 3.0  # Bezier approximation of a quarter circle (error 2.7e-4 r)


def _circle_path(cx: float, cy: float, r: float, move: str, curve: str) -> list[str]:
    """Four cubic Bezier arcs; ``move``/``curve`` are the operator names (PDF: m/c, PostScript: moveto/curveto)."""
    k = _KAPPA * r
    n = _num
    return [
        f"{n(cx + r)} {n(cy)} {move}",
        f"{n(cx + r)} {n(cy + k)} {n(cx + k)} {n(cy + r)} {n(cx)} {n(cy + r)} {curve}",
        f"{n(cx - k)} {n(cy + r)} {n(cx - r)} {n(cy + k)} {n(cx - r)} {n(cy)} {curve}",
        f"{n(cx - r)} {n(cy - k)} {n(cx - k)} {n(cy - r)} {n(cx)} {n(cy - r)} {curve}",
        f"{n(cx + k)} {n(cy - r)} {n(cx + r)} {n(cy - k)} {n(cx + r)} {n(cy)} {curve}",
    ]


def _ps_string(text: str) -> str:
    safe = text.encode("latin-1", errors="replace").decode("latin-1")
    return "(" + safe.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)") + ")"


_PT_PER_MM = 72.0 / 25.4


def pdf_bytes(drawing: Drawing) -> bytes:
    """A one-page PDF of a drawing at true scale (page = object + margins)."""
    width, height, _, _, _ = _page(drawing)
    w_pt, h_pt = width * 1e3 * _PT_PER_MM, height * 1e3 * _PT_PER_MM
    ops = [f"{_num(_PT_PER_MM)} 0 0 {_num(-_PT_PER_MM)} 0 {_num(h_pt)} cm"]  # mm, y down, origin top-left
    for kind, geom, value in _page_shapes(drawing):
        ops.append(f"{_num(value)} g")
        if kind == "polygon":
            ops.append(f"{_num(geom[0, 0])} {_num(geom[0, 1])} m")
            ops.extend(f"{_num(px)} {_num(py)} l" for px, py in geom[1:])
            ops.append("h f")
        else:
            ops.extend(_circle_path(*geom, "m", "c"))
            ops.append("h f")
    if drawing.caption:
        size = _CAPTION_HEIGHT * 1e3
        x, y = _MARGIN * 1e3, height * 1e3 - _MARGIN * 1e3 * 0.6
        ops.append(f"0 g BT /F1 {_num(size)} Tf 1 0 0 -1 {_num(x)} {_num(y)} Tm {_ps_string(drawing.caption)} Tj ET")
    content = ("\n".join(ops) + "\n").encode("latin-1")
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_num(w_pt)} {_num(h_pt)}] /Contents 4 0 R "
            "/Resources << /Font << /F1 5 0 R >> >> >>"
        ).encode("ascii"),
        b"<< /Length " + str(len(content)).encode("ascii") + b" >>\nstream\n" + content + b"endstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n".encode("ascii")
    out += b"0000000000 65535 f \n"
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode("ascii")
    out += f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode("ascii")
    return bytes(out)


def ps_text(drawing: Drawing, title: str = "graphcal calibration object") -> str:
    """A PostScript (EPS-compatible) page of a drawing at true scale."""
    width, height, _, _, _ = _page(drawing)
    w_pt, h_pt = width * 1e3 * _PT_PER_MM, height * 1e3 * _PT_PER_MM
    lines = [
        "%!PS-Adobe-3.0",
        f"%%Title: {title}",
        "%%Creator: graphcal",
        f"%%BoundingBox: 0 0 {int(math.ceil(w_pt))} {int(math.ceil(h_pt))}",
        f"%%HiResBoundingBox: 0 0 {_num(w_pt)} {_num(h_pt)}",
        "%%Pages: 1",
        "%%EndComments",
        "%%Page: 1 1",
        f"<< /PageSize [{_num(w_pt)} {_num(h_pt)}] >> setpagedevice",
        "gsave",
        f"0 {_num(h_pt)} translate {_num(_PT_PER_MM)} {_num(-_PT_PER_MM)} scale",
    ]
    for kind, geom, value in _page_shapes(drawing):
        lines.append(f"{_num(value)} setgray newpath")
        if kind == "polygon":
            lines.append(f"{_num(geom[0, 0])} {_num(geom[0, 1])} moveto")
            lines.extend(f"{_num(px)} {_num(py)} lineto" for px, py in geom[1:])
        else:
            lines.extend(_circle_path(*geom, "moveto", "curveto"))
        lines.append("closepath fill")
    if drawing.caption:
        size = _CAPTION_HEIGHT * 1e3
        x, y = _MARGIN * 1e3, height * 1e3 - _MARGIN * 1e3 * 0.6
        lines.append(
            f"0 setgray /Helvetica findfont {_num(size)} scalefont setfont "
            f"gsave {_num(x)} {_num(y)} moveto 1 -1 scale {_ps_string(drawing.caption)} show grestore"
        )
    lines += ["grestore", "showpage", "%%EOF"]
    return "\n".join(lines) + "\n"


def write_svg(drawing: Drawing, path: Any, *, overwrite: bool = False) -> Path:
    """Write a drawing as SVG at true scale (atomic; no overwrite unless asked)."""
    return write_atomic(path, svg_text(drawing).encode("utf-8"), overwrite=overwrite)


def write_pdf(drawing: Drawing, path: Any, *, overwrite: bool = False) -> Path:
    """Write a drawing as a one-page PDF at true scale (atomic; no overwrite unless asked)."""
    return write_atomic(path, pdf_bytes(drawing), overwrite=overwrite)


def write_ps(
    drawing: Drawing, path: Any, *, overwrite: bool = False, title: str = "graphcal calibration object"
) -> Path:
    """Write a drawing as a PostScript page at true scale (atomic; no overwrite unless asked)."""
    return write_atomic(path, ps_text(drawing, title).encode("latin-1", errors="replace"), overwrite=overwrite)


def polygons_bbox(shapes: Sequence) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) over shapes."""
    boxes = np.array([s.bbox for s in shapes])
    return float(boxes[:, 0].min()), float(boxes[:, 1].min()), float(boxes[:, 2].max()), float(boxes[:, 3].max())
