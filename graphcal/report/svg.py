"""A small plotting toolkit that writes SVG: the report's figures, drawn without matplotlib.

A :class:`Figure` is a canvas of ``width`` x ``height`` pixels (the pixels of a 100-dpi figure: 10 pt text is
13.9 px); :class:`Axes` are boxes on it with a linear or log scale per axis, ticks chosen as matplotlib's
``MaxNLocator`` chooses them (1, 2, 2.5, 5 times a power of ten, up to 9 intervals) and labelled as its
``ScalarFormatter`` labels them (:mod:`graphcal.report.ticks`: as many decimals as the step needs, a minus sign
U+2212; ticks that share four or more leading digits, such as Unix stamps over seconds, labelled relative to an
offset written at the axis' end, ``+1.7e9``; decades ``10^k`` on a log axis, every n-th of them where all would
crowd). Lines,
markers and bars of one colour are one ``<path>`` each, with coordinates in tenths of a pixel, so a stream's
thousands of samples stay a few tens of kB of page. Each axes' data are drawn inside a nested ``<svg>`` (its own
viewport clips them), so a page holding several figures needs no element ids.

Pixel coordinates grow rightward and downward from the figure's top-left corner, as in SVG. Data without a place
are left out, as matplotlib leaves them out: a NaN point breaks a line, a non-finite line, span or limit is not drawn
or not used, and a log axis ignores values and limits <= 0 (its limits are then the positive data's; bars stand on
the box's bottom edge). Pixel coordinates are clipped to +-1e7 px before they are written (a point 1e20 px off
the box must not overflow); a line to a point that far off keeps its direction only roughly, which no figure shows
inside its box. Axes with no finite data at all still draw their frame and say "no data".
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

import numpy as np

from graphcal.report.ticks import log_ticks, nice_ticks, tick_format, tick_labels

__all__ = [
    "Axes",
    "Figure",
    "PT",
    "break_at_gaps",
    "segments_path",
    "stroke",
    "text_width",
]

#: Pixels per point (a 100-dpi figure): font sizes below are given in points, as matplotlib's.
PT = 100.0 / 72.0
_FONT = "DejaVu Sans, Verdana, Helvetica, Arial, sans-serif"
#: The average advance of a character, in em (DejaVu Sans' is about 0.6, Helvetica's 0.55): for layout only.
_EM_ADVANCE = 0.58
_GRID = "#b0b0b0"


def text_width(s: str, size_pt: float) -> float:
    """About how wide [px] ``s`` is in the figures' font at ``size_pt`` points."""
    return len(s) * _EM_ADVANCE * size_pt * PT


#: Pixel coordinates are clipped to +-this before they are rounded to integer tenths of a pixel.
_CLIP_PX = 1e7


def _num(v: float) -> str:
    """A coordinate [px] rounded to 0.1 px, without trailing zeros; clipped to +-1e7 px (callers leave NaN out)."""
    t = int(round(min(max(float(v), -_CLIP_PX), _CLIP_PX) * 10.0))
    return str(t // 10) if t % 10 == 0 else f"{t / 10.0:.1f}"


def _path_data(x: np.ndarray, y: np.ndarray) -> str:
    """SVG path data through the points (pixels), relative moves in tenths of a pixel; a non-finite point breaks
    the line."""
    tx = np.round(np.clip(np.asarray(x, dtype=float), -_CLIP_PX, _CLIP_PX) * 10.0)
    ty = np.round(np.clip(np.asarray(y, dtype=float), -_CLIP_PX, _CLIP_PX) * 10.0)
    ok = np.isfinite(tx) & np.isfinite(ty)
    out: list[str] = []
    k, n = 0, len(tx)
    while k < n:
        if not ok[k]:
            k += 1
            continue
        end = k
        while end < n and ok[end]:
            end += 1
        run_x, run_y = tx[k:end].astype(np.int64), ty[k:end].astype(np.int64)
        out.append(f"M{_tenths(run_x[0])} {_tenths(run_y[0])}")
        if end - k > 1:
            dx, dy = np.diff(run_x), np.diff(run_y)
            out.append("l" + " ".join(f"{_tenths(a)} {_tenths(b)}" for a, b in zip(dx.tolist(), dy.tolist())))
        k = end
    return "".join(out)


def _tenths(t: int) -> str:
    if t % 10 == 0:
        return str(t // 10)
    sign, a = ("-", -t) if t < 0 else ("", t)
    return f"{sign}{a // 10}.{a % 10}"


def segments_path(a: np.ndarray, b: np.ndarray) -> str:
    """Path data of segments from pixels ``a`` (N, 2) to ``b`` (N, 2), in tenths of a pixel (segments with a
    non-finite end left out)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    a, b = np.clip(a[ok], -_CLIP_PX, _CLIP_PX), np.clip(b[ok], -_CLIP_PX, _CLIP_PX)
    ta, tb = np.round(a * 10).astype(np.int64), np.round(b * 10).astype(np.int64)
    d = (tb - ta).tolist()
    return "".join(f"M{_tenths(p)} {_tenths(q)}l{_tenths(r)} {_tenths(s)}" for (p, q), (r, s) in zip(ta.tolist(), d))


def break_at_gaps(x, y, factor: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) with a NaN point wherever ``x`` (increasing) jumps by more than ``factor`` times its median step: a
    line drawn through the result stops at gaps in the samples instead of bridging them."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 3:
        return x, y
    step = np.diff(x)
    typical = float(np.median(step))
    gaps = np.flatnonzero(step > factor * typical) + 1 if typical > 0 else np.array([], dtype=int)
    if not len(gaps):
        return x, y
    return np.insert(x, gaps, np.nan), np.insert(y, gaps, np.nan)


def _esc(s: str) -> str:
    return html.escape(s, quote=True)


def _text(x, y, s, size=10.0, anchor="start", colour="#000", weight=None, rotate=None, valign="baseline", sup=None):
    """An SVG text element; ``valign``: 'baseline', 'middle' (centred on y), 'top' (hanging from y); ``sup``: a
    superscript appended (a log axis' exponent)."""
    dy = {"baseline": 0.0, "middle": 0.35, "top": 0.75}[valign]
    attrs = f'x="{_num(x)}" y="{_num(y)}" font-size="{size * PT:.1f}"'
    if anchor != "start":
        attrs += f' text-anchor="{anchor}"'
    if colour != "#000":
        attrs += f' fill="{colour}"'
    if weight:
        attrs += f' font-weight="{weight}"'
    if dy:
        attrs += f' dy="{dy}em"'
    if rotate:
        attrs += f' transform="rotate({rotate:g} {_num(x)} {_num(y)})"'
    body = _esc(s)
    if sup is not None:
        body += f'<tspan dy="-0.45em" font-size="75%">{_esc(sup)}</tspan>'
    return f"<text {attrs}>{body}</text>"


def stroke(colour: str, width: float, alpha: float = 1.0, dash: str | None = None) -> str:
    """The SVG attributes of an unfilled stroke: ``colour`` (CSS), ``width`` [px], ``alpha`` (opacity 0..1), ``dash``
    (an SVG ``stroke-dasharray``, px) or None for a solid line."""
    s = f'fill="none" stroke="{colour}" stroke-width="{round(width, 2):g}"'
    if alpha < 1:
        s += f' stroke-opacity="{alpha:g}"'
    if dash:
        s += f' stroke-dasharray="{dash}"'
    return s + ' stroke-linejoin="round"'


_DASHES = {"-": None, "--": "5.5 2.4", ":": "1.5 2.5", "-.": "9.6 2.4 1.5 2.4"}


def _marker_path(shape: str, x: np.ndarray, y: np.ndarray, r: float) -> str:
    """Markers (pixels, radius ``r``) as one path: 'o' circle, 's' square, '^' and 'v' triangles."""
    parts = []
    r = round(r, 1)
    for a, b in zip(x.tolist(), y.tolist()):
        if not (math.isfinite(a) and math.isfinite(b)):
            continue
        if shape == "o":
            parts.append(f"M{_num(a - r)} {_num(b)}a{r:g} {r:g} 0 1 0 {2 * r:g} 0a{r:g} {r:g} 0 1 0 {-2 * r:g} 0z")
        elif shape == "s":
            parts.append(f"M{_num(a - r)} {_num(b - r)}h{2 * r:g}v{2 * r:g}h{-2 * r:g}z")
        else:
            s = -1.0 if shape == "^" else 1.0
            parts.append(
                f"M{_num(a)} {_num(b + s * r)}L{_num(a + r)} {_num(b - s * r)}L{_num(a - r)} {_num(b - s * r)}z"
            )
    return "".join(parts)


class Figure:
    """An SVG figure of ``width`` x ``height`` pixels (a 100-dpi figure's: ``Figure(750, 500)`` is 7.5 x 5 in)."""

    def __init__(self, width: float, height: float) -> None:
        self.width, self.height = float(width), float(height)
        self._axes: list[Axes] = []
        self._parts: list[str] = []

    def axes(self, left: float, top: float, width: float, height: float, *, xscale="linear", yscale="linear") -> Axes:
        """New axes whose data box spans ``width`` x ``height`` pixels from (``left``, ``top``)."""
        ax = Axes(self, (left, top, width, height), xscale, yscale)
        self._axes.append(ax)
        return ax

    def text(self, x: float, y: float, s: str, **kw) -> None:
        """Text at pixel (x, y): ``size`` (pt), ``anchor`` ('start', 'middle', 'end'), ``colour``, ``weight``,
        ``rotate`` (degrees, clockwise), ``valign`` ('baseline', 'middle', 'top')."""
        self._parts.append(_text(x, y, s, **kw))

    def path(self, d: str, style: str) -> None:
        """Raw path data in figure pixels with its style attributes (the 3D view draws its own geometry)."""
        self._parts.append(f'<path d="{d}" {style}/>')

    def polyline(self, x, y, colour: str, width: float = 1.0, alpha: float = 1.0, style: str = "-") -> None:
        """A line through the pixel points (NaN breaks it)."""
        d = _path_data(np.asarray(x, float), np.asarray(y, float))
        if d:
            self.path(d, stroke(colour, width, alpha, _DASHES[style]))

    def markers(self, x, y, shape: str, colour: str, size: float = 6.0) -> None:
        """Filled markers at the pixel points; ``size`` is the marker's width in points."""
        d = _marker_path(shape, np.asarray(x, float), np.asarray(y, float), 0.5 * size * PT)
        if d:
            self.path(d, f'fill="{colour}"')

    def svg(self, label: str) -> str:
        """The figure as an inline ``<svg>`` element; ``label`` is its accessible name (and tooltip)."""
        body = [a._render() for a in self._axes] + self._parts
        return (
            f'<svg xmlns="http://www.w3.org/2000/svg" class="figure" role="img" aria-label="{_esc(label)}" '
            f'width="{self.width:g}" height="{self.height:g}" viewBox="0 0 {self.width:g} {self.height:g}" '
            f'font-family="{_FONT}"><title>{_esc(label)}</title>'
            f'<rect width="100%" height="100%" fill="#fff"/>' + "".join(body) + "</svg>"
        )


class _Scale:
    """Data to pixels along one axis, linear or log10, ``lo``..``hi`` onto ``p0``..``p1``."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.lo: float | None = None
        self.hi: float | None = None

    def f(self, v):
        v = np.asarray(v, dtype=float)
        if self.kind == "log":
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(v > 0, np.log10(np.where(v > 0, v, 1.0)), np.nan)
        return v

    def to_px(self, v, p0: float, p1: float):
        a, b = self.f(self.lo), self.f(self.hi)
        return p0 + (self.f(v) - a) / (b - a if b != a else 1.0) * (p1 - p0)


class Axes:
    """A data box on a figure: add lines, markers, bars and text in data coordinates, then ticks, labels, a grid,
    a title and a legend are drawn around it when the figure is written.

    Set as attributes: ``title``, ``xlabel``, ``ylabel`` (``\n`` for two lines), ``ylabel_colour``, ``grid_axis``
    ('', 'x', 'y' or 'both'), ``title_size``, ``tick_size``, ``label_size`` (points), ``x_ticks_shown`` (False
    for the upper of two panels that share the x axis). Limits not set are the data's range plus 5 % each side.
    """

    def __init__(self, fig: Figure, box, xscale: str, yscale: str) -> None:
        self.fig, self.box = fig, tuple(float(v) for v in box)
        self.x, self.y = _Scale(xscale), _Scale(yscale)
        self._items: list[tuple] = []  # (kind, data..., legend entry or None)
        self._after: list[str] = []  # text drawn over the data, unclipped
        self._xext: list[np.ndarray] = []
        self._yext: list[np.ndarray] = []
        self.xticks: tuple | None = None  # (values, labels, rotation)
        self.xlabel = self.ylabel = self.title = ""
        self.ylabel_colour = "#000"
        self.title_size = 10.0
        self.tick_size = 10.0  # points, the tick labels'
        self.label_size = 10.0  # points, the axis labels'
        self.grid_axis = ""  # 'x', 'y', 'both'
        self.legend_spec: dict | None = None
        self.side = "left"  # where the y axis is drawn ('right' for a twin)
        self.frame = True
        self._twins: list[Axes] = []
        self.x_ticks_shown = True

    # -- data ------------------------------------------------------------------------------------------------------
    def line(self, x, y, colour: str, width: float = 1.5, style: str = "-", alpha: float = 1.0, marker=None,
             marker_size: float = 6.0, label: str | None = None) -> None:  # fmt: skip
        """A polyline through (x, y) (NaN breaks it), widths in points; optional markers at its points."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        self._extent(x, y)
        self._items.append(("line", x, y, colour, width, style, alpha, marker, marker_size, label))

    def scatter(self, x, y, marker: str, colour: str, size: float = 6.0, label: str | None = None) -> None:
        """Filled markers at (x, y) (data units, two arrays of shape (N,); non-finite points left out): ``marker``
        'o', 's', '^' or 'v', ``size`` the marker's width in points."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        self._extent(x, y)
        self._items.append(("line", x, y, colour, 0.0, None, 1.0, marker, size, label))

    def bars(self, x, heights, width: float, colours, label: str | None = None) -> None:
        """Bars of ``width`` (data units) centred on ``x``, from 0 to ``heights``; ``colours``: one or per bar."""
        x, h = np.asarray(x, dtype=float), np.asarray(heights, dtype=float)
        cols = [colours] * len(x) if isinstance(colours, str) else list(colours)
        self._extent(np.r_[x - width / 2, x + width / 2], np.r_[h, 0.0])
        self._items.append(("bars", x, h, width, cols, label))

    def segments(self, segs, colour: str, width: float = 1.0, alpha: float = 1.0) -> None:
        """Separate segments (N, 2, 2): N times (start, end) in data (x, y), width in points."""
        segs = np.asarray(segs, dtype=float)
        self._extent(segs[:, :, 0].ravel(), segs[:, :, 1].ravel())
        self._items.append(("segments", segs, colour, width, alpha, None))

    def hline(self, y: float, colour: str, width: float = 1.0, style: str = "-", label: str | None = None) -> None:
        """A horizontal line across the box at ``y`` (data units; not drawn if NaN, infinite or <= 0 on a log axis),
        ``width`` in points, ``style`` '-', '--', ':' or '-.'."""
        self._items.append(("hline", float(y), colour, width, style, label))

    def vline(self, x: float, colour: str, width: float = 1.0, style: str = "-", label: str | None = None) -> None:
        """A vertical line across the box at ``x`` (data units; not drawn if not finite), ``width`` in points,
        ``style`` '-', '--', ':' or '-.'."""
        self._items.append(("vline", float(x), colour, width, style, label))

    def vspan(self, x0: float, x1: float, colour: str, alpha: float) -> None:
        """A filled band across the box from ``x0`` to ``x1`` (data units, either order; not drawn if either is not
        finite), at least 0.5 px wide; ``alpha`` its opacity (0..1)."""
        self._items.append(("vspan", float(x0), float(x1), colour, alpha))

    def annotate(self, x: float, y: float, s: str, dx: float = 0.0, dy: float = 0.0, **kw) -> None:
        """Text at data (x, y) moved by (dx, dy) points (dy up, as matplotlib's offset points)."""
        self._items.append(("text", float(x), float(y), s, dx, dy, kw))

    def _extent(self, x, y) -> None:
        self._xext.append(x[np.isfinite(x) & ((x > 0) if self.x.kind == "log" else True)])
        self._yext.append(y[np.isfinite(y) & ((y > 0) if self.y.kind == "log" else True)])

    # -- layout ----------------------------------------------------------------------------------------------------
    def set_xlim(self, lo: float, hi: float) -> None:
        """The x axis' limits (data units; ``lo`` > ``hi`` turns it around). A limit that is not finite, or <= 0 on
        a log axis, is not used: that end is the data's (plus 5 %), as when no limits are set."""
        self.x.lo, self.x.hi = float(lo), float(hi)

    def set_ylim(self, lo: float, hi: float) -> None:
        """The y axis' limits (data units), as :meth:`set_xlim`'s."""
        self.y.lo, self.y.hi = float(lo), float(hi)

    def set_xticks(self, values, labels=None, rotation: float = 0.0, size: float = 10.0) -> None:
        self.xticks = (np.asarray(values, dtype=float), labels, rotation, size)

    def legend(self, loc: str = "upper right", ncol: int = 1, size: float = 8.0, frame: bool = True,
               extra: Sequence[Axes] = ()) -> None:  # fmt: skip
        """A legend of the labelled items (and those of ``extra`` axes, a twin's) at ``loc``: 'upper left',
        'upper right', 'lower right', 'upper center', or 'below' (centred under the axes' x label)."""
        self.legend_spec = {"loc": loc, "ncol": ncol, "size": size, "frame": frame, "extra": list(extra)}

    def twinx(self) -> Axes:
        """Axes over the same box with their own y scale, drawn on the right."""
        twin = self.fig.axes(*self.box)
        twin.side, twin.frame, twin.x_ticks_shown = "right", False, False
        twin.x = self.x
        self._twins.append(twin)
        return twin

    def _auto(self, scale: _Scale, ext: list[np.ndarray]) -> None:
        """The scale's limits: those set where usable (finite; > 0 on a log axis), else the data's range plus 5 %
        each side (a set end that would then pass the other is dropped too)."""

        def usable(v) -> bool:
            return v is not None and math.isfinite(v) and (v > 0 or scale.kind != "log")

        if usable(scale.lo) and usable(scale.hi) and scale.lo != scale.hi:
            return
        auto_lo, auto_hi = _data_limits(scale.kind, ext)
        lo = scale.lo if usable(scale.lo) else auto_lo
        hi = scale.hi if usable(scale.hi) else auto_hi
        if lo >= hi and not (usable(scale.lo) and usable(scale.hi) and lo > hi):  # keep only a turned-round axis
            lo, hi = auto_lo, auto_hi
        scale.lo, scale.hi = float(lo), float(hi)

    def px(self, x):
        """Data x (any shape) to figure pixels (NaN where it has no place)."""
        left, _, w, _ = self.box
        return self.x.to_px(x, left, left + w)

    def py(self, y):
        """Data y (any shape) to figure pixels, downward (NaN where it has no place)."""
        _, top, _, h = self.box
        return self.y.to_px(y, top + h, top)

    # -- drawing ---------------------------------------------------------------------------------------------------
    def _render(self) -> str:
        # A twin shares the x scale, set up by its parent (drawn first) from both their extents.
        self._auto(self.x, self._xext + [e for t in self._twins for e in t._xext])
        self._auto(self.y, self._yext)
        left, top, w, h = self.box
        self._after = []
        out: list[str] = []
        if self.frame:
            out.append(f'<rect x="{_num(left)}" y="{_num(top)}" width="{_num(w)}" height="{_num(h)}" fill="#fff"/>')
        xt, xl, xrot, xsize, xoff = self._ticks_x()
        yt, yl, ymajor, yminor, yoff = self._ticks_y()
        grid = []
        if self.grid_axis in ("x", "both"):
            grid += [f"M{_num(v)} {_num(top)}v{_num(h)}" for v in _finite(self.px(xt))]
        if self.grid_axis in ("y", "both"):
            grid += [f"M{_num(left)} {_num(v)}h{_num(w)}" for v in _finite(self.py(ymajor))]
        if grid:
            out.append(f'<path d="{"".join(grid)}" {stroke(_GRID, 0.8, 0.3)}/>')
        out.append(f'<svg x="{_num(left)}" y="{_num(top)}" width="{_num(w)}" height="{_num(h)}" overflow="hidden">')
        out.append(f'<g transform="translate({_num(-left)} {_num(-top)})">')
        drawn = [d for d in (self._draw(item) for item in self._items) if d]
        out += drawn
        out.append("</g></svg>")
        twin_data = any(len(e) for t in self._twins for e in t._yext)
        if self.frame and not drawn and not self._after and not twin_data:
            out.append(_text(left + w / 2, top + h / 2, "no data", size=self.tick_size, anchor="middle",
                             colour="#737373", valign="middle"))  # fmt: skip
        out += self._after
        out += self._decorations(xt, xl, xrot, xsize, yt, yl, yminor, (xoff, yoff))
        return "".join(out)

    def _draw(self, item) -> str:
        kind = item[0]
        left, top, w, h = self.box
        if kind == "line":
            _, x, y, colour, width, style, alpha, marker, msize, _ = item
            px, py = self.px(x), self.py(y)
            s = ""
            if width > 0:
                d = _path_data(px, py)
                s += f'<path class="line" d="{d}" {stroke(colour, width * PT, alpha, _DASHES[style])}/>' if d else ""
            m = _marker_path(marker, px, py, 0.5 * msize * PT) if marker else ""
            s += f'<path class="marker" d="{m}" fill="{colour}"/>' if m else ""
            return s
        if kind == "bars":
            _, x, hgt, width, cols, _ = item
            x0, x1 = self.px(x - width / 2), self.px(x + width / 2)
            y0, y1 = self.py(np.zeros_like(hgt)), self.py(hgt)
            y0 = np.where(np.isfinite(y0), y0, top + h)  # a log axis: the bars stand on the box's bottom edge
            by_colour: dict[str, list[str]] = {}
            for a, b, c, d, col in zip(x0.tolist(), x1.tolist(), y0.tolist(), y1.tolist(), cols):
                if math.isfinite(a) and math.isfinite(b) and math.isfinite(d):
                    by_colour.setdefault(col, []).append(f"M{_num(a)} {_num(c)}H{_num(b)}V{_num(d)}H{_num(a)}z")
            return "".join(f'<path class="bar" d="{"".join(p)}" fill="{col}"/>' for col, p in by_colour.items())
        if kind == "segments":
            _, segs, colour, width, alpha, _ = item
            a = np.stack([self.px(segs[:, 0, 0]), self.py(segs[:, 0, 1])], axis=-1)
            b = np.stack([self.px(segs[:, 1, 0]), self.py(segs[:, 1, 1])], axis=-1)
            return f'<path d="{segments_path(a, b)}" {stroke(colour, width * PT, alpha)}/>'
        if kind == "hline":
            _, y, colour, width, style, _ = item
            at = float(self.py(y))
            if not (math.isfinite(y) and math.isfinite(at)):
                return ""
            return f'<path d="M{_num(left)} {_num(at)}h{_num(w)}" {stroke(colour, width * PT, 1, _DASHES[style])}/>'
        if kind == "vline":
            _, x, colour, width, style, _ = item
            at = float(self.px(x))
            if not (math.isfinite(x) and math.isfinite(at)):
                return ""
            return f'<path d="M{_num(at)} {_num(top)}v{_num(h)}" {stroke(colour, width * PT, 1, _DASHES[style])}/>'
        if kind == "vspan":
            _, x0, x1, colour, alpha = item
            a, b = sorted((float(self.px(x0)), float(self.px(x1))))
            if not all(math.isfinite(v) for v in (x0, x1, a, b)):
                return ""
            return (
                f'<rect x="{_num(a)}" y="{_num(top)}" width="{_num(max(b - a, 0.5))}" height="{_num(h)}" '
                f'fill="{colour}" fill-opacity="{alpha:g}"/>'
            )
        _, x, y, s, dx, dy, kw = item  # text: over the box's edge too
        if not (math.isfinite(float(self.px(x))) and math.isfinite(float(self.py(y)))):
            return ""  # a value without a place (NaN, or <= 0 on a log axis) gets no label
        kw = dict(kw)
        kw.setdefault("size", 8.0)
        self._after.append(_text(float(self.px(x)) + dx * PT, float(self.py(y)) - dy * PT, s, **kw))
        return ""

    def _ticks_x(self):
        left, _, w, _ = self.box
        if self.xticks is not None:
            values, labels, rot, size = self.xticks
            keep = (values >= min(self.x.lo, self.x.hi) - 1e-9) & (values <= max(self.x.lo, self.x.hi) + 1e-9)
            labels = list(labels) if labels is not None else tick_labels(values)
            return values[keep], [lab for lab, k in zip(labels, keep) if k], rot, size, ""
        ticks = nice_ticks(self.x.lo, self.x.hi, int(np.clip(w / (self.tick_size * PT * 3), 1, 9)))
        labels, offset = tick_format(ticks)
        return ticks, labels, 0.0, self.tick_size, offset

    def _ticks_y(self):
        """(ticks with labels, labels, grid ticks, unlabelled minor ticks, offset text)."""
        _, _, _, h = self.box
        if self.y.kind == "log":
            return (*log_ticks(self.y.lo, self.y.hi, max(1, int(h / (2 * self.tick_size * PT)))), "")
        ticks = nice_ticks(self.y.lo, self.y.hi, int(np.clip(h / (self.tick_size * PT * 2), 1, 9)))
        labels, offset = tick_format(ticks)
        return ticks, labels, ticks, np.array([]), offset

    def _decorations(self, xt, xl, xrot, xsize, yt, yl, yminor, offsets=("", "")) -> list[str]:
        """Frame, ticks, tick labels, offset texts ((x's, y's): at the x axis' right end under its labels, above
        the y axis), axis labels, title and legend."""
        left, top, w, h = self.box
        out = []
        tick = 3.5 * PT
        if self.frame:
            out.append(f'<rect x="{_num(left)}" y="{_num(top)}" width="{_num(w)}" height="{_num(h)}" '
                       f'{stroke("#000", 0.8 * PT)}/>')  # fmt: skip
        below = top + h
        keep = np.isfinite(self.px(xt)) if len(xt) else np.zeros(0, bool)
        xt, xl = np.asarray(xt)[keep], [lab for lab, k in zip(xl, keep) if k]
        if self.x_ticks_shown and len(xt):
            xs = self.px(xt)
            out.append(f'<path d="{"".join(f"M{_num(v)} {_num(below)}v{_num(tick)}" for v in xs)}" '
                       f'{stroke("#000", 0.8 * PT)}/>')  # fmt: skip
            for v, lab in zip(xs.tolist(), xl):
                if xrot:
                    out.append(_text(v + 2, below + tick + 3, lab, size=xsize, anchor="end", rotate=-xrot,
                                     valign="top"))  # fmt: skip
                else:
                    out.append(_text(v, below + tick + 2, lab, size=xsize, anchor="middle", valign="top"))
        depth = _xlabel_depth(xl, xrot, xsize) if self.x_ticks_shown else 0.0
        if self.x_ticks_shown and offsets[0]:
            out.append(_text(left + w, below + tick + depth + 2, offsets[0], size=xsize, anchor="end", valign="top"))
        if self.xlabel:
            out.append(_text(left + w / 2, below + tick + depth + 4, self.xlabel, size=self.label_size,
                             anchor="middle", valign="top"))  # fmt: skip
        right = self.side == "right"
        edge = left + w if right else left
        sign = 1.0 if right else -1.0
        yminor = np.asarray(yminor)[np.isfinite(self.py(yminor))] if len(yminor) else yminor
        keep = np.isfinite(self.py(yt)) if len(yt) else np.zeros(0, bool)
        yt, yl = np.asarray(yt)[keep], [lab for lab, k in zip(yl, keep) if k]
        if len(yminor):
            ys = self.py(yminor)
            out.append(f'<path d="{"".join(f"M{_num(edge)} {_num(v)}h{_num(sign * 2 * PT)}" for v in ys)}" '
                       f'{stroke("#000", 0.6 * PT)}/>')  # fmt: skip
        widest = 0.0
        if len(yt):
            ys = self.py(yt)
            out.append(f'<path d="{"".join(f"M{_num(edge)} {_num(v)}h{_num(sign * tick)}" for v in ys)}" '
                       f'{stroke("#000", 0.8 * PT)}/>')  # fmt: skip
            for v, lab in zip(ys.tolist(), yl):
                base, sup = lab if isinstance(lab, tuple) else (lab, None)
                out.append(_text(edge + sign * (tick + 3), v, base, size=self.tick_size,
                                 anchor="start" if right else "end", valign="middle", sup=sup))  # fmt: skip
                widest = max(
                    widest, text_width(base, self.tick_size) + (text_width(sup, 0.75 * self.tick_size) if sup else 0)
                )
        if offsets[1]:
            out.append(_text(edge, top - 4, offsets[1], size=self.tick_size, anchor="start" if right else "end"))
        if self.ylabel:
            lines = self.ylabel.split("\n")
            # Read from the bottom up on either side, as matplotlib's; the last line nearest the axis.
            x0 = edge + sign * (tick + 10 + widest) + (0.8 * self.label_size * PT if right else 0.0)
            for k, words in enumerate(reversed(lines) if not right else lines):
                xk = x0 + sign * k * 1.2 * self.label_size * PT
                out.append(_text(xk, top + h / 2, words, size=self.label_size, anchor="middle",
                                 colour=self.ylabel_colour, rotate=-90))  # fmt: skip
        if self.title:
            out.append(_text(left + w / 2, top - 6, self.title, size=self.title_size, anchor="middle"))
        if self.legend_spec:
            out += self._legend(self.legend_spec, depth)
        return out

    def _entries(self) -> list[tuple]:
        out = []
        for item in self._items:
            kind, label = item[0], item[-1]
            if kind in ("vspan", "text", "segments") or not label:
                continue
            if kind == "line":
                _, _, _, colour, width, style, alpha, marker, msize, _ = item
                out.append(("line", colour, width, style, alpha, marker, msize, label))
            elif kind == "bars":
                out.append(("bar", item[4][0], 0, None, 1.0, None, 0, label))
            else:
                _, _, colour, width, style, _ = item
                out.append(("line", colour, width, style, 1.0, None, 0, label))
        return out

    def _legend(self, spec: dict, depth: float) -> list[str]:
        entries = self._entries() + [e for ax in spec["extra"] for e in ax._entries()]
        if not entries:
            return []
        size, ncol = spec["size"], max(1, min(spec["ncol"], len(entries)))
        row_h, sample, pad = 1.45 * size * PT, 2.0 * size * PT, 0.5 * size * PT
        col_w = [0.0] * ncol
        for k, e in enumerate(entries):
            col_w[k % ncol] = max(col_w[k % ncol], sample + pad + text_width(e[-1], size))
        nrow = math.ceil(len(entries) / ncol)
        width = sum(col_w) + pad * (ncol + 1)
        height = nrow * row_h + pad
        left, top, w, h = self.box
        loc = spec["loc"]
        gap = 0.5 * size * PT
        if loc == "below":
            x0, y0 = left + (w - width) / 2, top + h + 3.5 * PT + depth + 1.2 * self.label_size * PT + 8
        else:
            x0 = left + gap if "left" in loc else left + w - gap - width if "right" in loc else left + (w - width) / 2
            y0 = top + gap if "upper" in loc else top + h - gap - height
        out = []
        if spec["frame"]:
            out.append(f'<rect x="{_num(x0)}" y="{_num(y0)}" width="{_num(width)}" height="{_num(height)}" rx="3" '
                       f'fill="#fff" fill-opacity="0.9" stroke="#ccc" stroke-width="0.8"/>')  # fmt: skip
        for k, (kind, colour, lw, style, alpha, marker, msize, label) in enumerate(entries):
            col, row = k % ncol, k // ncol
            x = x0 + pad * (col + 1) + sum(col_w[:col])
            y = y0 + pad / 2 + row * row_h + row_h / 2
            if kind == "bar":
                out.append(f'<rect x="{_num(x)}" y="{_num(y - 0.35 * size * PT)}" width="{_num(sample)}" '
                           f'height="{_num(0.7 * size * PT)}" fill="{colour}"/>')  # fmt: skip
            else:
                if lw > 0:
                    out.append(f'<path d="M{_num(x)} {_num(y)}h{_num(sample)}" '
                               f'{stroke(colour, lw * PT, alpha, _DASHES[style])}/>')  # fmt: skip
                if marker:
                    d = _marker_path(marker, np.array([x + sample / 2]), np.array([y]), 0.5 * min(msize, 6) * PT)
                    out.append(f'<path d="{d}" fill="{colour}"/>')
            out.append(_text(x + sample + pad, y, label, size=size, valign="middle"))
        return out


def _data_limits(kind: str, ext: list[np.ndarray]) -> tuple[float, float]:
    """The data's range plus 5 % each side (on a log axis in log10), (0, 1) or (0.1, 10) without finite data."""
    vals = np.concatenate(ext) if ext else np.array([])
    vals = vals[np.isfinite(vals) & ((vals > 0) if kind == "log" else True)]
    if not len(vals):
        return (0.1, 10.0) if kind == "log" else (0.0, 1.0)
    f = np.log10 if kind == "log" else float
    lo, hi = float(f(vals.min())), float(f(vals.max()))
    if hi == lo:
        lo, hi = lo - 0.5 if lo == 0 else lo - 0.05 * abs(lo), hi + 0.5 if hi == 0 else hi + 0.05 * abs(hi)
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    if kind == "log":
        lo, hi = 10.0**lo, 10.0**hi
    return float(lo), float(hi)


def _xlabel_depth(labels, rotation: float, size: float) -> float:
    """How far [px] the x tick labels reach below the ticks."""
    if not labels:
        return 0.0
    if not rotation:
        return 1.2 * size * PT + 2
    longest = max(text_width(str(s), size) for s in labels)
    return longest * math.sin(math.radians(rotation)) + size * PT


def _finite(v) -> list[float]:
    """The finite values of ``v`` (pixels), as floats."""
    v = np.atleast_1d(np.asarray(v, dtype=float))
    return v[np.isfinite(v)].tolist()
