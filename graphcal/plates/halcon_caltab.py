"""HALCON's standard calibration plate with rectangularly arranged circular marks (``gen_caltab``).

Geometry (halcon-conventions.md section 4; HALCON's gen_caltab documentation): ``x_num`` x ``y_num`` black
circular marks at spacing ``mark_dist`` = d, diameter ``diameter_ratio`` * d, on white, inside a black frame;
a black triangle in the frame's (-x, -y) corner (top left when the plate is seen unrotated) fixes the
orientation. Plate frame: origin at the barycentre of the marks on the plate surface, x right, y down, z into
the plate. Sizes: frame outer border at +-(x_num + 1) d / 2 and +-(y_num + 1) d / 2, frame width d / 4, rim
0.1 d beyond the frame, triangle from (min x, min y + d) to (min x + d, min y) (the two points of the ``t``
line) with the frame corner.

Marks are listed row by row from the smallest y, x increasing in each row; a detection reports them in that
order. The ``.descr`` text is written exactly as HALCON 12-18 writes it (see :func:`descr_text`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import FileFormatError, InputError
from graphcal.io.halcon_text import halcon_date_line, parse_number, significant_lines, three_digit_exponent
from graphcal.io.limits import read_limited
from graphcal.plates._drawing import Circle, Drawing, Polygon, rectangle, write_atomic, write_ps
from graphcal.plates._marks import measure_marks, refine_marks
from graphcal.plates.base import (
    MAX_PLATE_LENGTH,
    CalibrationObject,
    _apply_h,
    check_count,
    check_length,
    pnp_pose,
    sample_mean,
)
from graphcal.plates.registry import PlateEntry, register_plate

__all__ = ["HalconCaltab", "format_descr_number", "GAUSS_SIZES"]

#: Filter sizes find_caltab accepts (HALCON's gauss_image sizes; 0 = no smoothing).
GAUSS_SIZES = (0, 3, 5, 7, 9, 11)
# Mark thresholds the Pythonic detection tries (Otsu's first), grey levels.
_REGION_THRESHOLDS = (None, 112, 128, 96, 144, 80, 160, 64, 176, 48)


def format_descr_number(value: float) -> str:
    """A number as gen_caltab writes it: C ``%g`` (6 significant digits), three-digit exponent.

    Parameters
    ----------
    value : float
        A length [m] or count.

    Returns
    -------
    str
        ``"0"`` for zero (never ``-0``), otherwise ``%g`` with a signed three-digit exponent if any.

    Notes
    -----
    HALCON 7.1 wrote ``-3.46945e-018`` for a mark at x = 0 (float noise printed by ``%g`` with the Windows
    three-digit exponent); HALCON 12 and 18.11 write exact decimals such as ``0.015375`` and ``0.0009375``,
    consistent with ``%g`` on values computed without accumulated rounding (docs/plates.md).
    """
    v = float(value)
    if v == 0.0:
        return "0"
    return three_digit_exponent(f"{v:g}")


@register_plate
class HalconCaltab(CalibrationObject):
    """HALCON's rectangular-grid calibration plate (the ``.descr`` plate of gen_caltab / caltab_points).

    Parameters
    ----------
    x_num, y_num : int
        Marks per row (x) and per column (y), >= 2 (HALCON's default 7 x 7).
    mark_dist : float
        Distance between neighbouring mark centres [m] (default 0.0125).
    diameter_ratio : float
        Mark diameter / mark_dist, in (0, 1) (default 0.5).

    Attributes
    ----------
    points : (x_num * y_num, 3) ndarray
        Mark centres [m], plate frame, row by row from the smallest y (HALCON's order); z = the plate's
        z offset (0 for gen_caltab plates).
    radii : (N,) ndarray
        Mark radii [m].
    rows, cols : int
        ``y_num`` and ``x_num``.
    z_offset : float
        z of the plate surface in the plate frame [m] (the ``z`` line).
    rim, frame : (4,) ndarray
        ``(min x, max y, max x, min y)`` of the plate's rim and of the black frame's outer border [m].
    frame_width : float
        Width of the black frame [m].
    triangle : (4,) ndarray or None
        The two points ``(x1, y1, x2, y2)`` [m] of the triangular orientation mark (None: no triangle; then
        marks are ordered from the mark nearest the image's top-left corner, as HALCON does).

    Notes
    -----
    Use :meth:`from_descr` to read a ``.descr`` file (any plate HALCON's gen_caltab wrote).
    """

    manifest_kind = "halcon_caltab"
    manifest_keys = "file (a .descr), or x_num, y_num, mark_dist, diameter_ratio"
    manifest_lengths = ("mark_dist",)
    manifest_unitless_with = ("file",)  # a .descr file gives its own lengths

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> HalconCaltab:
        """The plate of a manifest's ``target: {kind: halcon_caltab, file}`` (a ``.descr`` in the data set's
        folder) or ``{kind: halcon_caltab, x_num, y_num, mark_dist, diameter_ratio, unit}``."""
        if entry.has("file"):
            path = entry.path("file")
            if not path.exists():
                raise entry.error("file", f"{path}: no such file (the plate's .descr)")
            return cls.from_descr(path)
        return cls(*entry.need("x_num", "y_num", "mark_dist", "diameter_ratio"))

    def __init__(self, x_num: int = 7, y_num: int = 7, mark_dist: float = 0.0125, diameter_ratio: float = 0.5):
        x_num = check_count("x_num", x_num)
        y_num = check_count("y_num", y_num)
        d = check_length("mark_dist", mark_dist)
        ratio = check_length("diameter_ratio", diameter_ratio)
        if not ratio < 1.0:
            raise InputError("diameter_ratio", f"must be < 1 (marks would touch), got {ratio}")
        half_w = (x_num + 1) * d / 2.0
        half_h = (y_num + 1) * d / 2.0
        xs = [(j - (x_num - 1) / 2.0) * d for j in range(x_num)]
        ys = [(i - (y_num - 1) / 2.0) * d for i in range(y_num)]
        marks = np.array([[x, y, d * ratio / 2.0] for y in ys for x in xs])
        self._init(
            rows=y_num,
            cols=x_num,
            z_offset=0.0,
            rim=np.array([-half_w - 0.1 * d, half_h + 0.1 * d, half_w + 0.1 * d, -half_h - 0.1 * d]),
            frame=np.array([-half_w, half_h, half_w, -half_h]),
            triangle=np.array([-half_w, -half_h + d, -half_w + d, -half_h]),
            frame_width=d / 4.0,
            marks=marks,
            mark_dist=d,
            source=None,
        )

    # ------------------------------------------------------------------ construction
    def _init(self, *, rows, cols, z_offset, rim, frame, triangle, frame_width, marks, mark_dist, source) -> None:
        self.rows, self.cols = int(rows), int(cols)
        self.z_offset = float(z_offset)
        self.rim = np.asarray(rim, dtype=float)
        self.frame = np.asarray(frame, dtype=float)
        self.triangle = None if triangle is None else np.asarray(triangle, dtype=float)
        self.frame_width = float(frame_width)
        self._marks = np.asarray(marks, dtype=float)
        self.mark_dist = float(mark_dist)
        self.source = source
        self.points = np.column_stack([self._marks[:, :2], np.full(len(self._marks), self.z_offset)])
        self.points.setflags(write=False)
        self.radii = self._marks[:, 2].copy()
        self.radii.setflags(write=False)
        self.name = f"HALCON {self.cols}x{self.rows} plate, {self.mark_dist * 1e3:g} mm"
        self._drawing: Drawing | None = None

    @classmethod
    def from_descr(cls, path: Any) -> HalconCaltab:
        """Read a HALCON ``.descr`` plate description (as gen_caltab writes it).

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        HalconCaltab

        Raises
        ------
        FileFormatError
            Names the file and line: unknown keys, wrong value counts, non-numbers, a key twice, missing
            ``r``/``c``/``o``/``i``/``w``, a mark count that is not ``r * c``, marks that are not a
            rectangular grid listed row by row.
        InputError
            If the file cannot be read.
        """
        text = read_limited(path, "text", "cal_plate_descr").decode("latin-1")
        source = Path(os.fspath(path))
        counts = {"r": 1, "c": 1, "z": 1, "o": 4, "i": 4, "t": 4, "w": 1}
        found: dict[str, tuple[list[float], int]] = {}
        marks: list[list[float]] = []
        first_mark_line = None
        for lineno, s in significant_lines(text):
            tokens = s.split()
            key = tokens[0]
            if key in counts:
                if key in found:
                    raise FileFormatError(
                        source, f"key {key!r} given twice (first on line {found[key][1]})", line=lineno
                    )
                values = tokens[1:]
                if len(values) != counts[key]:
                    raise FileFormatError(
                        source, f"'{key}' needs {counts[key]} value(s), got {len(values)}", line=lineno
                    )
                found[key] = (_numbers(values, source, lineno, key), lineno)
                continue
            if len(tokens) != 3:
                raise FileFormatError(
                    source, f"expected a key (r, c, z, o, i, t, w) or a mark 'x y radius', got {s!r}", line=lineno
                )
            if first_mark_line is None:
                first_mark_line = lineno
            marks.append(_numbers(tokens, source, lineno, "mark"))
        required = (
            ("r", "number of rows"),
            ("c", "number of columns"),
            ("o", "rim"),
            ("i", "frame border"),
            ("w", "frame width"),
        )
        for key, what in required:
            if key not in found:
                raise FileFormatError(source, f"no '{key}' line ({what}) found")
        rows, cols = found["r"][0][0], found["c"][0][0]
        for key, v in (("r", rows), ("c", cols)):
            if v != int(v) or v < 2:
                raise FileFormatError(source, f"'{key}' must be an integer >= 2, got {v:g}", line=found[key][1])
        rows, cols = int(rows), int(cols)
        if len(marks) != rows * cols:
            raise FileFormatError(
                source, f"found {len(marks)} marks, but r * c = {rows} * {cols} = {rows * cols}", line=first_mark_line
            )
        m = np.array(marks)
        if np.any(m[:, 2] <= 0):
            raise FileFormatError(source, f"mark {int(np.argmax(m[:, 2] <= 0)) + 1} has a radius <= 0")
        grid = m[:, :2].reshape(rows, cols, 2)
        dx = np.diff(grid[:, :, 0], axis=1)
        dy = np.diff(grid[:, :, 1], axis=0)
        if np.any(dx <= 0) or np.any(dy <= 0):
            raise FileFormatError(
                source,
                "the marks are not listed row by row with x and y increasing (HALCON's order)",
                line=first_mark_line,
            )
        spacing = float(np.median(np.concatenate([dx.ravel(), dy.ravel()])))
        obj = cls.__new__(cls)
        obj._init(
            rows=rows,
            cols=cols,
            z_offset=found["z"][0][0] if "z" in found else 0.0,
            rim=found["o"][0],
            frame=found["i"][0],
            triangle=found["t"][0] if "t" in found else None,
            frame_width=found["w"][0][0],
            marks=m,
            mark_dist=spacing,
            source=source,
        )
        return obj

    # ------------------------------------------------------------------ .descr text
    def descr_text(self, halcon_version_line: str | None = None) -> str:
        """The ``.descr`` file text, in gen_caltab's layout (HALCON 12 / 18.11, byte for byte).

        Parameters
        ----------
        halcon_version_line : str, optional
            The second line (default ``# graphcal <version> --  <date>``); HALCON writes
            ``# HALCON Version 12.0 --  Fri Mar 17 10:07:06 2017``.

        Returns
        -------
        str
            Lines joined by ``\\n`` and ending with one.
        """
        f = format_descr_number
        version = halcon_date_line() if halcon_version_line is None else str(halcon_version_line).rstrip("\r\n")
        if not version.startswith("#"):
            version = "# " + version
        fr = self.frame
        width = fr[2] - fr[0]
        height = fr[1] - fr[3]
        lines = [
            "# Plate Description Version 2",
            version,
            "# Description of the standard calibration plate",
            "# used for the camera calibration in HALCON",
            "# (generated by gen_caltab)",
            "#",
            "#",
            "",
            f"# {self.rows} rows x {self.cols} columns",
            f"# Width, height of calibration plate [meter]: {f(width)}, {f(height)}",
            f"# Distance between mark centers [meter]: {f(self.mark_dist)}",
            "",
            "# Number of marks in y-dimension (rows)",
            f"r {self.rows}",
            "",
            "# Number of marks in x-dimension (columns)",
            f"c {self.cols}",
            "",
            "#   offset of coordinate system in z-dimension [meter] (optional):",
            f"z {f(self.z_offset)}",
            "",
            "# Rectangular border (rim and black frame) of calibration plate",
            "#   rim of the calibration plate (min x, max y, max x, min y) [meter]:",
            "o " + " ".join(f(v) for v in self.rim),
            "#   outer border of the black frame (min x, max y, max x, min y) [meter]:",
            "i " + " ".join(f(v) for v in self.frame) + " ",
            "#   triangular corner mark given by two corner points (x,y, x,y) [meter]",
            "#   (optional):",
        ]
        if self.triangle is not None:
            lines.append("t " + " ".join(f(v) for v in self.triangle))
        lines += [
            "",
            "#   width of the black frame [meter]:",
            f"w {f(self.frame_width)}",
            "",
            "# calibration marks:  x y radius [meter]",
        ]
        m = self._marks.reshape(self.rows, self.cols, 3)
        for i in range(self.rows):
            lines += ["", f"# calibration marks at y = {f(m[i, 0, 1])} m"]
            lines += [f"{f(x)} {f(y)} {f(r)}" for x, y, r in m[i]]
        return "\n".join(lines) + "\n"

    def write_descr(self, path: Any, *, overwrite: bool = False, halcon_version_line: str | None = None) -> Path:
        """Write the ``.descr`` file (atomically; an existing file only with ``overwrite=True``).

        Parameters
        ----------
        path : str or os.PathLike
        overwrite : bool
        halcon_version_line : str, optional
            See :meth:`descr_text`.

        Returns
        -------
        pathlib.Path
        """
        data = self.descr_text(halcon_version_line).encode("ascii", errors="replace")
        return write_atomic(path, data, overwrite=overwrite)

    def to_ps(self, path: Any, *, overwrite: bool = False) -> Path:
        """Write the plate as a PostScript page at true scale (gen_caltab's second file).

        Parameters
        ----------
        path : str or os.PathLike
            Target file; its folder must exist.
        overwrite : bool
            False (default): an existing file is never replaced (InputError).

        Returns
        -------
        pathlib.Path
            The file written (atomically). The page is the plate's rim plus 10 mm margins and a caption
            line; print without scaling.
        """
        return write_ps(self.drawing, path, overwrite=overwrite, title=self.name)

    # ------------------------------------------------------------------ appearance
    def _triangle_corner(self) -> np.ndarray:
        """The frame corner the triangle sits in."""
        x1, y1, x2, y2 = self.triangle
        fr = self.frame
        corners = np.array([[fr[0], fr[3]], [fr[2], fr[3]], [fr[2], fr[1]], [fr[0], fr[1]]])
        mid = np.array([(x1 + x2) / 2, (y1 + y2) / 2])
        return corners[int(np.argmin(np.sum((corners - mid) ** 2, axis=1)))]

    def _triangle_probe(self) -> tuple[np.ndarray, float]:
        """A point well inside the visible part of the triangle (inside the frame) and its clearance [m]."""
        x1, y1, x2, y2 = self.triangle
        q = self._triangle_corner()
        w = self.frame_width
        fr = self.frame
        sx = 1.0 if q[0] == fr[0] else -1.0  # direction into the plate from the corner
        sy = 1.0 if q[1] == fr[3] else -1.0
        inner = q + np.array([sx * w, sy * w])
        p1, p2 = np.array([x1, y1]), np.array([x2, y2])
        # The hypotenuse p1-p2 meets the inner frame lines x = inner.x and y = inner.y.
        d = p2 - p1

        def on_line(axis: int, value: float) -> np.ndarray:
            t = (value - p1[axis]) / d[axis] if d[axis] else 0.0
            return p1 + t * d

        a = on_line(0, inner[0])
        b = on_line(1, inner[1])
        tri = np.array([inner, a, b])
        la = np.linalg.norm(tri[1] - tri[2])
        lb = np.linalg.norm(tri[0] - tri[2])
        lc = np.linalg.norm(tri[0] - tri[1])
        per = la + lb + lc
        if per <= 0:
            return inner, 0.0
        incentre = (la * tri[0] + lb * tri[1] + lc * tri[2]) / per
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
        return incentre, 2.0 * area / per

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            o, fr, w = self.rim, self.frame, self.frame_width
            shapes = [
                rectangle(o[0], o[3], o[2], o[1], 1.0),
                rectangle(fr[0], fr[3], fr[2], fr[1], 0.0),
                rectangle(fr[0] + w, fr[3] + w, fr[2] - w, fr[1] - w, 1.0),
            ]
            if self.triangle is not None:
                x1, y1, x2, y2 = self.triangle
                shapes.append(Polygon(np.array([[x1, y1], [x2, y2], self._triangle_corner()]), 0.0))
            shapes += [Circle((x, y), r, 0.0) for (x, y, _), r in zip(self.points, self.radii)]
            caption = (
                f"{self.name}, marks {self.radii[0] * 2e3:g} mm - print at 100 % "
                f"(frame {float(fr[2] - fr[0]) * 1e3:g} mm wide)"
            )
            self._drawing = Drawing(tuple(shapes), front_y_down=True, caption=caption, z=self.z_offset)
        return self._drawing

    # ------------------------------------------------------------------ detection
    def find_region(
        self, gray: np.ndarray, size_gauss: int = 3, mark_thresh: float | None = 112, min_diam_marks: float = 5
    ) -> np.ndarray | None:
        """The plate region: the bright area inside the black frame, marks included (HALCON's find_caltab).

        Parameters
        ----------
        gray : (H, W) float
            Grey image.
        size_gauss : {0, 3, 5, 7, 9, 11}
            Gaussian filter size [pixel] (0: no smoothing).
        mark_thresh : float or None
            Grey threshold: pixels >= it are bright. None: Otsu's threshold of the smoothed image.
        min_diam_marks : float
            Holes (marks) with a smaller equivalent diameter [pixel] are ignored (noise).

        Returns
        -------
        (H, W) ndarray of bool or None
            The connected bright region with about the right number of mark-sized holes that is the most
            convex, holes filled; None if there is none.
        """
        smooth = gray if size_gauss == 0 else cv2.GaussianBlur(gray, (size_gauss, size_gauss), 0)
        if mark_thresh is None:
            thr, _ = cv2.threshold(
                np.clip(smooth, 0, 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU
            )
            mark_thresh = float(thr) + 0.5
        bright = (smooth >= mark_thresh).astype(np.uint8)
        contours, hierarchy = cv2.findContours(bright, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
        if hierarchy is None:
            return None
        hier = hierarchy[0]
        n_marks = self.num_points
        slack = max(2, n_marks // 5)
        min_hole_area = math.pi * (float(min_diam_marks) / 2.0) ** 2
        best = None
        for k, cont in enumerate(contours):
            if hier[k][3] != -1:
                continue  # a hole
            holes = 0
            child = hier[k][2]
            while child != -1:
                if cv2.contourArea(contours[child]) + len(contours[child]) / 2.0 >= min_hole_area:
                    holes += 1
                child = hier[child][0]
            if abs(holes - n_marks) > slack:
                continue
            area = cv2.contourArea(cont)
            hull = cv2.contourArea(cv2.convexHull(cont))
            if area <= 0 or hull <= 0:
                continue
            score = (area / hull, area)
            if best is None or score > best[0]:
                best = (score, k)
        if best is None:
            return None
        mask = np.zeros(gray.shape, np.uint8)
        cv2.drawContours(mask, contours, best[1], 1, thickness=cv2.FILLED)
        return mask.astype(bool)

    def find_marks(
        self,
        gray: np.ndarray,
        region: np.ndarray,
        camera: CameraModel,
        *,
        start_thresh: float = 128,
        delta_thresh: float = 10,
        min_thresh: float = 18,
        min_cont_length: float = 15,
        max_diam_marks: float = 100,
    ) -> tuple[np.ndarray, np.ndarray | None] | None:
        """The marks inside a plate region, in the plate's order, corrected for perspective, and the pose.

        Parameters
        ----------
        gray : (H, W) float
            Grey image.
        region : (H, W) bool
            The plate region (:meth:`find_region`).
        camera : CameraModel
        start_thresh, delta_thresh, min_thresh : float
            Contrast thresholds [grey levels]: the marks must have a local contrast (ring minus interior) of at
            least the threshold, which starts at ``start_thresh`` and is lowered by ``delta_thresh`` down to
            ``min_thresh`` until exactly the plate's number of marks is found and ordered.
        min_cont_length : float
            Marks with a shorter contour (circumference) [pixel] are ignored.
        max_diam_marks : float
            Marks with a larger diameter [pixel] are ignored.

        Returns
        -------
        (pixels, cam_H_cal) or None
            ``pixels`` (N, 2) (x = col, y = row) of the mark centres in the plate's order and the plate pose
            (4, 4) [m] (None for telecentric cameras); None if the marks are not found.
        """
        ys, xs = np.nonzero(region)
        if ys.size == 0:
            return None
        y0, y1 = max(int(ys.min()) - 2, 0), min(int(ys.max()) + 3, gray.shape[0])
        x0, x1 = max(int(xs.min()) - 2, 0), min(int(xs.max()) + 3, gray.shape[1])
        sub = gray[y0:y1, x0:x1]
        reg = region[y0:y1, x0:x1]
        vals = np.clip(sub[reg], 0, 255).astype(np.uint8).reshape(1, -1)
        thr, _ = cv2.threshold(vals, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        dark = ((sub < thr) & reg).astype(np.uint8)
        n_lab, labels, stats, cents = cv2.connectedComponentsWithStats(dark, connectivity=8)
        border = reg & ~cv2.erode(reg.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        touching = np.unique(labels[border & (labels > 0)])
        seeds, radii = [], []
        for lab in range(1, n_lab):
            if lab in touching:
                continue
            area = stats[lab, cv2.CC_STAT_AREA]
            r = math.sqrt(area / math.pi)
            diam = max(stats[lab, cv2.CC_STAT_WIDTH], stats[lab, cv2.CC_STAT_HEIGHT])
            if 2 * math.pi * r < min_cont_length or diam > max_diam_marks or area < 5:
                continue
            seeds.append(cents[lab] + (x0, y0))
            radii.append(r)
        if len(seeds) < self.num_points:
            return None
        seeds = np.array(seeds)
        radii = np.array(radii)
        centres, contrast, axes = measure_marks(gray, seeds, radii)
        ok = np.isfinite(centres[:, 0])
        med = np.median(radii[ok]) if ok.any() else 0.0
        ok &= (radii > 0.3 * med) & (radii < 3.0 * med)
        centres, contrast, axes = centres[ok], contrast[ok], axes[ok]
        t = float(start_thresh)
        step = max(float(delta_thresh), 1e-9)
        tried = set()
        while t >= float(min_thresh) - 1e-9:
            sel = contrast >= t
            key = int(sel.sum())
            if key == self.num_points and key not in tried:
                tried.add(key)
                ordered = self._order(gray, centres[sel], axes[sel])
                if ordered is not None:
                    pixels, pose = refine_marks(
                        camera,
                        np.array(self.points),
                        np.array(self.radii),
                        ordered,
                        lambda p, q: pnp_pose(camera, p, q),
                    )
                    return pixels, pose
            elif key > self.num_points:
                break
            t -= step
        return None

    def _order(self, gray: np.ndarray, centres: np.ndarray, axes: np.ndarray) -> np.ndarray | None:
        """Mark centres in the plate's order (grid from the hull's corners, orientation from the triangle)."""
        n = len(centres)
        hull = cv2.convexHull(centres.astype(np.float32)).reshape(-1, 2)
        per = cv2.arcLength(hull.reshape(-1, 1, 2), True)
        quad = None
        for frac in (0.02, 0.03, 0.05, 0.07, 0.1):
            approx = cv2.approxPolyDP(hull.reshape(-1, 1, 2), frac * per, True).reshape(-1, 2)
            if len(approx) == 4:
                quad = approx.astype(float)
                break
        if quad is None:
            return None
        corner_idx = [int(np.argmin(np.sum((centres - q) ** 2, axis=1))) for q in quad]
        if len(set(corner_idx)) != 4:
            return None
        corners = centres[corner_idx]
        # Visually clockwise (positive shoelace area with y down), as the plate's TL, TR, BR, BL.
        area2 = np.sum(corners[:, 0] * np.roll(corners[:, 1], -1) - np.roll(corners[:, 0], -1) * corners[:, 1])
        if area2 < 0:
            corners = corners[::-1]
        rows, cols = self.rows, self.cols
        gj, gi = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
        grid = np.column_stack([gj.ravel(), gi.ravel()])
        grid_corners = np.array([[0, 0], [cols - 1, 0], [cols - 1, rows - 1], [0, rows - 1]], dtype=float)
        candidates = []
        for shift in range(4):
            img_c = np.roll(corners, -shift, axis=0)
            h = cv2.getPerspectiveTransform(grid_corners.astype(np.float32), img_c.astype(np.float32))
            assign = None
            for _ in range(3):
                pred = _apply_h(h, grid)
                d2 = np.sum((pred[:, None, :] - centres[None, :, :]) ** 2, axis=2)
                near = np.argmin(d2, axis=1)
                nearest_d = np.sqrt(d2[np.arange(len(grid)), near])
                step_px = _local_step(pred, rows, cols)
                if len(set(near.tolist())) != n or np.any(nearest_d > 0.35 * step_px):
                    assign = None
                    break
                assign = near
                h, _ = cv2.findHomography(grid, centres[near], 0)
                if h is None:
                    assign = None
                    break
            if assign is not None:
                candidates.append((assign, h))
        if not candidates:
            return None
        if self.triangle is None:
            # HALCON: without a triangle, row-major from the mark nearest the image's top-left corner.
            best = min(candidates, key=lambda c: float(centres[c[0][0]].sum()))
            return centres[best[0]]
        probe, clearance = self._triangle_probe()
        first = self.points[0, :2]
        step_x = (self.points[1, 0] - self.points[0, 0]) or 1.0
        step_y = (self.points[self.cols, 1] - self.points[0, 1]) or 1.0
        probe_grid = np.array([[(probe[0] - first[0]) / step_x, (probe[1] - first[1]) / step_y]])
        scores = []
        for _, h in candidates:
            p = _apply_h(h, probe_grid)
            scale = _local_step(_apply_h(h, grid), rows, cols) / max(abs(step_x), abs(step_y))
            rad = max(1.0, 0.5 * clearance * scale)
            scores.append(float(sample_mean(gray, p, rad)[0]))
        scores = np.array(scores)
        if not np.isfinite(scores).any():
            return None
        k = int(np.nanargmin(scores))
        others = np.delete(scores, k)
        if others.size and np.isfinite(others).any():
            # The triangle must be clearly darker than the other corners' probes.
            bright_ref = float(np.nanmin(others))
            dark_ref = float(np.percentile(gray[np.isfinite(gray)], 1))
            if not scores[k] < 0.5 * (bright_ref + dark_ref) + 0.0:
                return None
        return centres[candidates[k][0]]

    def _detect(self, gray: np.ndarray, camera: CameraModel):
        for thr in _REGION_THRESHOLDS:
            region = self.find_region(gray, 3, thr, 5)
            if region is None:
                continue
            found = self.find_marks(gray, region, camera)
            if found is not None:
                pixels, pose = found
                return np.arange(self.num_points), pixels, pose
        return None


def _local_step(pred: np.ndarray, rows: int, cols: int) -> float:
    """Median distance [pixel] between neighbouring predicted grid nodes."""
    g = pred.reshape(rows, cols, 2)
    dx = np.linalg.norm(np.diff(g, axis=1), axis=2).ravel()
    dy = np.linalg.norm(np.diff(g, axis=0), axis=2).ravel()
    return float(np.median(np.concatenate([dx, dy])))


# The most marks a .descr may hold (HALCON's largest plates have a few hundred).
_MAX_MARKS = 100_000


def _numbers(tokens: list[str], source: Path, lineno: int, key: str) -> list[float]:
    """The numbers of a .descr line: lengths in metres (and r, c counts), each at most MAX_PLATE_LENGTH."""
    values = [parse_number(tok, source, lineno, f"'{key}' value {{token!r}} is {{problem}}") for tok in tokens]
    count = key in ("r", "c")
    for tok, v in zip(tokens, values):
        if abs(v) > (_MAX_MARKS if count else MAX_PLATE_LENGTH):
            limit = f"at most {_MAX_MARKS}" if count else f"|value| <= {MAX_PLATE_LENGTH:g} m"
            raise FileFormatError(source, f"'{key}' value {tok} is out of range for a plate ({limit})", lineno)
    return values
