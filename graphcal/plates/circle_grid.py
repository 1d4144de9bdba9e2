"""Circle grids: OpenCV's asymmetric grid and RCT's modified (big-dot) symmetric grid.

Dark dots on white. The dots are found and put in grid order by OpenCV's ``findCirclesGrid``; each centre is
then measured to sub-pixel accuracy and corrected for perspective (:mod:`graphcal.plates._marks`: iso-contour
ellipse fit, then the offset between a projected circle's ellipse centre and its projected centre, iterated
with the PnP pose).

Orientation:
* :class:`AsymmetricCircleGrid` -- rows staggered by half a period; with an odd number of rows the pattern has
  no rotational symmetry, so the order follows from the geometry itself (an even number of rows looks the
  same turned by 180 degrees and is rejected);
* :class:`SymmetricCircleGrid` -- a plain symmetric grid looks the same turned by 180 degrees (90 if square)
  and is rejected unless one dot is bigger (``big_dot_diameter``): RCT's modified circle grid, whose big dot
  is the origin. :class:`ModifiedCircleGrid` is that target with RCT's default sizes.

Frames:
* asymmetric (OpenCV): point ``k = i * cols + j`` at ``((2 j + i mod 2) s, i s, 0)``, x right, y down, z into
  the board; ``s`` is OpenCV's "square size" (half the distance between neighbours in a row);
* modified (RCT ``ModifiedCircleGridTarget``): point ``k = i * cols + j`` at ``(j s, (rows - 1 - i) s, 0)``; the
  big dot is point ``(rows - 1) * cols`` (first of the last row) at the origin; +x along that row, +y toward
  row 0, +z out of the printed face toward the camera.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.plates._drawing import Circle, Drawing, rectangle
from graphcal.plates._lattice import D4, grow_cells, grow_lattice, match_lattice
from graphcal.plates._marks import measure_marks, refine_marks
from graphcal.plates._patches import components_at, windows
from graphcal.plates.base import CalibrationObject, check_count, check_length, grid_candidates, pnp_pose, to_uint8
from graphcal.plates.registry import PlateEntry, register_plate

__all__ = ["AsymmetricCircleGrid", "SymmetricCircleGrid", "ModifiedCircleGrid"]

# At least this fraction of the dots must be measured for a detection.
_MIN_MEASURED = 0.8


def _blob_detector(image_shape: tuple[int, int], max_threshold: float = 245.0, step: float = 10.0) -> Any:
    """OpenCV's blob detector for dark dots; thresholds from 10 up to ``max_threshold`` in steps of ``step``
    (a blob must be found at two of them)."""
    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor = True
    p.blobColor = 0
    p.minThreshold = 10
    p.maxThreshold = float(max_threshold)
    p.thresholdStep = float(step)
    p.minRepeatability = 2
    p.minDistBetweenBlobs = 3
    p.filterByArea = True
    p.minArea = 8
    p.maxArea = float(image_shape[0] * image_shape[1]) / 16.0
    p.filterByCircularity = False
    p.filterByInertia = True
    p.minInertiaRatio = 0.05
    p.filterByConvexity = True
    p.minConvexity = 0.8
    return cv2.SimpleBlobDetector_create(p)


def _keypoint_array(keypoints) -> np.ndarray:
    """OpenCV keypoints -> their positions (M, 2) float64."""
    return np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)


def _dark_components(u8: np.ndarray, threshold: float) -> np.ndarray:
    """Centres (M, 2) [pixel] of the dark connected components (8-connected, grey <= threshold) that could be
    dots: at least 8 pixels and at most 1/16 of the image, off the image border, filling half or more of a
    bounding box at most 4 times as long as wide (a disc fills pi / 4 of its box; a tilted, turned ellipse
    less).

    From the components' outer borders (findContours, a fraction of the cost of connectedComponentsWithStats):
    the centre is the centroid of the border polygon through the boundary pixels' centres, the pixel count
    the polygon's area + half its boundary pixels + 1 (Pick's theorem).
    """
    _, dark = cv2.threshold(u8, threshold, 255, cv2.THRESH_BINARY_INV)
    contours, hierarchy = cv2.findContours(dark, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.empty((0, 2))
    outer = [c for c, h in zip(contours, hierarchy[0]) if h[3] < 0 and len(c) >= 3]
    if not outer:
        return np.empty((0, 2))
    sizes = np.array([len(c) for c in outer])
    pts = np.concatenate(outer).reshape(-1, 2).astype(np.float64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    nxt = np.arange(1, len(pts) + 1)
    nxt[starts + sizes - 1] = starts  # each polygon closed on itself
    x, y = pts[:, 0], pts[:, 1]
    cross = x * y[nxt] - x[nxt] * y
    area = 0.5 * np.add.reduceat(cross, starts)
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = np.add.reduceat((x + x[nxt]) * cross, starts) / (6.0 * area)
        cy = np.add.reduceat((y + y[nxt]) * cross, starts) / (6.0 * area)
    pixels = np.abs(area) + 0.5 * sizes + 1.0
    x0, x1 = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
    y0, y1 = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    w, h = x1 - x0 + 1, y1 - y0 + 1
    rows, cols = u8.shape
    keep = (pixels >= 8) & (pixels <= rows * cols / 16.0) & (np.abs(area) > 0)
    keep &= (x0 > 0) & (y0 > 0) & (x1 < cols - 1) & (y1 < rows - 1)
    keep &= (pixels >= 0.5 * w * h) & (w <= 4 * h) & (h <= 4 * w)
    return np.column_stack([cx, cy])[keep]


def _halfway(u8: np.ndarray, otsu: float, low: float) -> float:
    """The threshold halfway from Otsu's to the bright level (the 99th percentile of the grey levels), or -1
    (nothing is darker) where that is not above ``low`` + 10."""
    hist = cv2.calcHist([u8], [0], None, [256], [0, 256]).ravel()
    mid = 0.5 * (otsu + float(np.searchsorted(np.cumsum(hist), 0.99 * u8.size)))
    return mid if mid > low + 10.0 else -1.0


def _merge_duplicates(keypoints) -> list[tuple[float, float, float]]:
    """Keypoints as (x, y, size), those closer than a third of the larger one's size merged (mean position).

    Under noise the blob detector can report one big dot twice (its centre moves between thresholds).
    """
    items = sorted(((k.pt[0], k.pt[1], k.size) for k in keypoints), key=lambda t: -t[2])
    kept: list[list[float]] = []
    for x, y, size in items:
        for group in kept:
            if (group[0] - x) ** 2 + (group[1] - y) ** 2 < (group[2] / 3.0) ** 2:
                n = group[3]
                group[0] = (group[0] * n + x) / (n + 1)
                group[1] = (group[1] * n + y) / (n + 1)
                group[3] = n + 1
                break
        else:
            kept.append([x, y, size, 1])
    return [(g[0], g[1], g[2]) for g in kept]


def _canvas_detector(image_shape: tuple[int, int]) -> Any:
    """A one-threshold blob detector for the redrawn canvas (black discs on white)."""
    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor = True
    p.blobColor = 0
    p.minThreshold = 127
    p.maxThreshold = 129
    p.thresholdStep = 10
    p.minRepeatability = 1
    p.minDistBetweenBlobs = 1
    p.filterByArea = True
    p.minArea = 1
    p.maxArea = float(image_shape[0] * image_shape[1])
    p.filterByCircularity = False
    p.filterByInertia = False
    p.filterByConvexity = False
    return cv2.SimpleBlobDetector_create(p)


def _blob_radii(gray: np.ndarray, seeds: np.ndarray, half: int) -> np.ndarray:
    """Rough radius [pixel] of the dark blob at each seed (component area at a local mid-level threshold)."""
    out = np.full(len(seeds), np.nan)
    if len(seeds) == 0:
        return out
    centres = np.rint(np.asarray(seeds, dtype=np.float64)[:, ::-1]).astype(int)
    for idx, stack, origin in windows(gray, centres, np.full(len(seeds), half), min_side=1):
        local = centres[idx] - origin
        inside = np.all((local >= 0) & (local < stack.shape[1:]), axis=1) & (stack[0].size >= 9)
        idx, stack, local = idx[inside], stack[inside], local[inside]
        if len(idx) == 0:
            continue
        flat = stack.reshape(len(idx), -1)
        k_lo, k_hi = int(0.02 * (flat.shape[1] - 1)), int(0.98 * (flat.shape[1] - 1))
        ordered = np.sort(flat, axis=1)
        # The threshold in the image's own precision, as a scalar comparison with the patch would use.
        mid = (0.5 * (ordered[:, k_lo].astype(np.float64) + ordered[:, k_hi])).astype(stack.dtype)
        blobs, found = components_at(stack < mid[:, None, None], local, connectivity=8)
        out[idx[found]] = np.sqrt(np.count_nonzero(blobs[found], axis=(1, 2)) / math.pi)
    return out


def _snap(centres: np.ndarray, points: np.ndarray, tolerance: float = 1.0) -> np.ndarray | None:
    """Each centre (N, 2) replaced by the nearest of the points (M, 2); None unless that is a different point
    for every centre, each within ``tolerance`` pixels."""
    d = np.sum((centres[:, None, :] - points[None, :, :]) ** 2, axis=2)
    nearest = np.argmin(d, axis=1)
    if len(np.unique(nearest)) != len(centres) or d[np.arange(len(centres)), nearest].max() > tolerance**2:
        return None
    return points[nearest]


def _draw_canvas(shape: tuple[int, int], keypoints, scale: float = 1.0) -> np.ndarray:
    """White canvas with the keypoints drawn as black discs of ``scale`` times their size (at least 1 pixel
    in radius; 1/16 pixel precision)."""
    canvas = np.full(shape, 255, dtype=np.uint8)
    for k in keypoints:
        centre = (int(round(k.pt[0] * 16)), int(round(k.pt[1] * 16)))
        cv2.circle(canvas, centre, max(16, int(round(k.size * 8 * scale))), 0, -1, cv2.LINE_8, 4)
    return canvas


class _CircleGrid(CalibrationObject):
    """Shared detection of dark-dot grids (subclasses: the layout, the cue, the flags)."""

    rows: int
    cols: int
    spacing: float
    radii: np.ndarray
    _symmetric: bool

    @property
    def _pattern_size(self) -> tuple[int, int]:
        return self.cols, self.rows

    def _find_grid(self, u8: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]] | None:
        """Blob centres (M, 2) and the blob of each object point in one or more of the grid's orders, or None.

        First the dark components at one threshold (a little above Otsu's) linked into their lattice
        (:mod:`graphcal.plates._lattice`): when the object's lattice is on them exactly once, that is the order
        (most views). Then the same at a threshold halfway to the bright level, with the blobs of a coarse pass
        (thresholds 15 apart) up to a little above Otsu's, and up to 245. Otherwise OpenCV's findCirclesGrid
        (:meth:`_opencv_grid`) on the blobs of the finer pass (thresholds 10 apart) and more.
        """
        flags = cv2.CALIB_CB_SYMMETRIC_GRID if self._symmetric else cv2.CALIB_CB_ASYMMETRIC_GRID
        otsu, _ = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        top = float(np.clip(otsu + 40.0, 60.0, 245.0))
        # The dark components at a little above Otsu's threshold (one pass: dots on a sheet that is evenly
        # lit; the 20 grey levels keep faint dots whole), then halfway from it to the bright level (grey dots
        # on a sheet brighter than the rest of the image: Otsu's threshold falls between sheet and
        # background); then blobs at thresholds 15 apart (two thirds of the cost of a pass 10 apart; as many
        # of RCT's views succeed) up to a little above Otsu's, then up to 245.
        low = min(otsu + 20.0, 245.0)
        passes = [lambda: _dark_components(u8, low), lambda: _dark_components(u8, _halfway(u8, otsu, low))]
        for highest in (top, 245.0) if top < 245.0 else (top,):
            passes.append(lambda h=highest: _keypoint_array(_blob_detector(u8.shape, h, step=15.0).detect(u8)))
        for blob_pass in passes:
            points = blob_pass()
            if not self.num_points <= len(points) <= 4 * self.num_points + 100:
                continue
            grown = grow_cells(points, int(np.ptp(self._lattice, axis=0).max()))
            if grown is not None:
                placements = match_lattice(*grown, self._lattice)
                if len(placements) == 1:
                    return points, placements
        limited = _blob_detector(u8.shape, max_threshold=top)
        centres = self._opencv_grid(u8, flags, limited, limited.detect(u8))
        return None if centres is None else (centres.reshape(-1, 2).astype(np.float64), [np.arange(self.num_points)])

    def _opencv_grid(self, u8: np.ndarray, flags: int, limited, first) -> np.ndarray | None:
        """The dots' centres in one of the grid's orders (OpenCV's findCirclesGrid), or None.

        OpenCV's grid search is sensitive to its blob list: under noise the blob detector can report a big dot
        twice, and near the sheet's own grey level noise joins dots into spurious blobs. Several inputs are
        tried in turn (the result is validated afterwards by the measurement, the homography residual and the
        cue). First the blobs of one pass with thresholds up to a little above Otsu's, redrawn as discs on a
        clean canvas (so that the grid search costs no second pass over the image) with the grid's centres put
        back on the blobs' own positions; this succeeds on most views. Then the same with the blobs of the full
        threshold range, and then, in turn: the image with the first thresholds, the image with the full range
        and the full range's blobs redrawn at their size; each plainly, then with clustering. The search also
        explodes on clutter (thousands of blobs in noise or texture): with too many blobs, only the canvas of the
        blobs of the dots' size is tried, or none.
        """
        cap = 4 * self.num_points + 100
        # First the blobs of the limited detector's pass (``first``), searched on a redrawn canvas (no second
        # pass over the image).
        if self.num_points <= len(first) <= cap:
            centres = self._on_canvas(u8.shape, first, flags)
            if centres is not None:
                return centres
        full = _blob_detector(u8.shape)
        keypoints = full.detect(u8)
        attempts = []
        if len(keypoints) > cap:
            sizes = np.array([k.size for k in keypoints])
            hist, edges = np.histogram(np.log(sizes), bins=30)
            mode = float(np.exp(0.5 * (edges[np.argmax(hist)] + edges[np.argmax(hist) + 1])))
            keypoints = [k for k in keypoints if 0.6 * mode <= k.size <= 2.6 * mode]
            if len(keypoints) > cap:
                return None
        else:
            if len(keypoints) >= self.num_points:
                centres = self._on_canvas(u8.shape, keypoints, flags)
                if centres is not None:
                    return centres
            # (The limited detector's blobs on the image itself can only make a grid if there are enough.)
            attempts += [(u8, limited), (u8, full)] if len(first) >= self.num_points else [(u8, full)]
        if len(keypoints) < self.num_points:
            return None
        attempts.append((_draw_canvas(u8.shape, keypoints), _canvas_detector(u8.shape)))
        for extra in (0, cv2.CALIB_CB_CLUSTERING):
            for image, detector in attempts:
                ok, centres = cv2.findCirclesGrid(image, self._pattern_size, flags=flags | extra, blobDetector=detector)
                if ok and centres is not None and len(centres) == self.num_points:
                    return centres
        return None

    def _on_canvas(self, shape: tuple[int, int], keypoints, flags: int) -> np.ndarray | None:
        """The grid searched among blobs already found: findCirclesGrid on a canvas with the blobs redrawn (a
        cheap one-threshold pass; discs of half the blobs' size, so that a big dot's disc cannot merge with a
        neighbour's), its centres put back on the blobs' own positions. (N, 2) float32 or None."""
        canvas = _draw_canvas(shape, keypoints, scale=0.5)
        ok, centres = cv2.findCirclesGrid(canvas, self._pattern_size, flags=flags, blobDetector=_canvas_detector(shape))
        if not ok or centres is None or len(centres) != self.num_points:
            return None
        points = np.array([k.pt for k in keypoints], dtype=np.float64)
        # A blob reported twice (a few pixels apart) is one disc on the canvas, centred between the two.
        tolerance = max(1.0, 0.25 * float(np.median([k.size for k in keypoints])))
        snapped = _snap(centres.reshape(-1, 2).astype(np.float64), points, tolerance)
        return None if snapped is None else snapped.astype(np.float32)

    def _choose(self, cands, areas: np.ndarray) -> int | None:
        """Index of the right candidate ordering (the subclass's cue), or None.

        ``areas`` are the dots' rough areas [pixel^2] in the detector's order (``cands[k][0]`` permutes it).
        """
        return 0 if len(cands) == 1 else None

    _lattice_xy: np.ndarray

    @property
    def _lattice(self) -> np.ndarray:
        """(N, 2) integer coordinates of the points on the grid's square lattice, in the points' order."""
        return self._lattice_xy

    def _grow(self, u8: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]] | None:
        """Fallback ordering by growing the dots' lattice (strong perspective, where OpenCV's search fails).

        Blobs (duplicates merged) are linked into a square lattice from a seed near their centre: the seed's
        nearest neighbours give two lattice steps; then, ring by ring, a homography lattice -> image fitted to
        the blobs assigned so far predicts the neighbouring lattice cells, each taking the nearest free blob
        within 0.3 of the local step. The lattice cells found are matched to the object's lattice under the
        eight lattice symmetries and a translation.

        Returns
        -------
        (blobs, orderings) or None
            Blob centres (M, 2) and, per symmetry that matches, the blob index of each object point (N,).
        """
        detector = _blob_detector(u8.shape)
        blobs = np.array([(x, y) for x, y, _ in _merge_duplicates(detector.detect(u8))], dtype=np.float64)
        if len(blobs) < self.num_points or len(blobs) > 4 * self.num_points + 100:
            return None
        cells = grow_lattice(blobs)
        if cells is None or len(cells) < self.num_points:
            return None
        found = np.array(list(cells.keys()))
        index = dict(cells)
        model = self._lattice
        orderings = []
        for g in D4:
            mapped = model @ g.T
            for f in found:
                t = f - mapped[0]
                target = [tuple(int(v) for v in m + t) for m in mapped]
                if all(c in index for c in target):
                    orderings.append(np.array([index[c] for c in target]))
        if not orderings:
            return None
        return blobs, orderings

    def _detect(self, gray: np.ndarray, camera: CameraModel):
        u8 = to_uint8(gray)
        grown = self._find_grid(u8)
        if grown is None:
            grown = self._grow(u8)
            if grown is None:
                return None
        blobs, orderings = grown
        used = np.unique(np.concatenate(orderings))
        # Nearest-neighbour distance of the dots [pixel], for window sizes and tolerances.
        pts = blobs[used]
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
        np.fill_diagonal(d, np.inf)
        step = float(np.median(d.min(axis=1)))
        seeds = blobs.copy()
        rough = np.full(len(blobs), np.nan)
        rough[used] = _blob_radii(gray, blobs[used], max(3, int(0.6 * step)))
        fallback = np.nanmedian(rough[used]) if np.isfinite(rough[used]).any() else 0.2 * step
        rough = np.where(np.isfinite(rough), rough, fallback)
        measured = np.full((len(blobs), 2), np.nan)
        measured[used] = measure_marks(gray, seeds[used], rough[used])[0]
        good = np.isfinite(measured[:, 0])
        # A dot that cannot be measured (cut by the image border, touching clutter) is left out of the
        # observation; its seed still serves for the grid order.
        if good[used].sum() < max(4, int(np.ceil(_MIN_MEASURED * self.num_points))):
            return None
        positions = np.where(good[:, None], measured, seeds)
        model = self.points[:, :2].reshape(self.rows, self.cols, 2)
        cands, seen = [], set()
        for order in orderings:
            grid = positions[order].reshape(self.rows, self.cols, 2)
            for perm, h in grid_candidates(grid, model, self.z_toward_viewer, tolerance_px=max(1.5, 0.2 * step)):
                absolute = order[perm]
                key = absolute.tobytes()
                if key not in seen:
                    seen.add(key)
                    cands.append((absolute, h))
        if not cands:
            return None
        k = self._choose(cands, np.pi * rough**2)
        if k is None:
            return None
        perm = cands[k][0]
        keep = np.flatnonzero(good[perm])  # object indices with a measured dot
        ordered = positions[perm][keep]
        pixels, pose = refine_marks(
            camera,
            np.array(self.points[keep]),
            np.array(self.radii[keep]),
            ordered,
            lambda p, q: pnp_pose(camera, p, q),
        )
        return keep, pixels, pose


@register_plate
class AsymmetricCircleGrid(_CircleGrid):
    """OpenCV's asymmetric circle grid.

    Parameters
    ----------
    cols : int
        Dots per row (OpenCV's pattern width, e.g. 4 for the 4 x 11 sample pattern), >= 2.
    rows : int
        Number of rows, odd and >= 3 (even counts look the same turned by 180 degrees).
    spacing : float
        OpenCV's "square size" [m]: the row pitch; neighbours in a row are ``2 * spacing`` apart.
    diameter : float
        Dot diameter [m], less than ``sqrt(2) * spacing`` (diagonal neighbours would touch).

    Raises
    ------
    InputError
        Bad counts (an even number of rows is rejected), sizes <= 0, dots that would touch.
    """

    _symmetric = False
    manifest_kind = "asymmetric_circle_grid"
    manifest_keys = "cols, rows (odd), spacing (OpenCV's square size), diameter"
    manifest_lengths = ("spacing", "diameter")

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> AsymmetricCircleGrid:
        """The grid of a manifest's ``target: {kind: asymmetric_circle_grid, cols, rows, spacing, diameter}``."""
        return cls(*entry.need("cols", "rows", "spacing", "diameter"))

    def __init__(self, cols: int, rows: int, spacing: float, diameter: float):
        self.cols = check_count("cols", cols)
        self.rows = check_count("rows", rows, minimum=3)
        if self.rows % 2 == 0:
            raise InputError(
                "rows",
                f"an asymmetric circle grid with an even number of rows ({self.rows}) looks the same turned by "
                "180 degrees, so its order would depend on the view; use an odd number of rows (e.g. 4 x 11)",
            )
        self.spacing = check_length("spacing", spacing)
        self.diameter = check_length("diameter", diameter)
        if not self.diameter < math.sqrt(2.0) * self.spacing:
            raise InputError(
                "diameter", f"dots of {diameter} m touch at spacing {spacing} m (need < sqrt(2) * spacing)"
            )
        i, j = np.divmod(np.arange(self.rows * self.cols), self.cols)
        self.points = np.column_stack([(2 * j + i % 2) * self.spacing, i * self.spacing, np.zeros(i.size)])
        self.points.setflags(write=False)
        self.radii = np.full(self.num_points, self.diameter / 2.0)
        self.radii.setflags(write=False)
        self.name = f"asymmetric circle grid {self.cols}x{self.rows}, {self.spacing * 1e3:g} mm"
        x, y = 2 * j + i % 2, i
        self._lattice_xy = np.column_stack([(x + y) // 2, (x - y) // 2])
        self._drawing: Drawing | None = None

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            s = self.spacing
            x1 = (2 * (self.cols - 1) + 1) * s
            y1 = (self.rows - 1) * s
            shapes = [rectangle(-2 * s, -2 * s, x1 + 2 * s, y1 + 2 * s, 1.0)]
            shapes += [Circle((x, y), r, 0.0) for (x, y, _), r in zip(self.points, self.radii)]
            caption = f"graphcal {self.name}, dots {self.diameter * 1e3:g} mm - print at 100 %"
            self._drawing = Drawing(tuple(shapes), front_y_down=True, caption=caption)
        return self._drawing


@register_plate
class SymmetricCircleGrid(_CircleGrid):
    """A symmetric grid of dots with one big dot as the origin (RCT's modified circle grid).

    Parameters
    ----------
    rows, cols : int
        Rows and dots per row, >= 2.
    spacing : float
        Distance between neighbouring dot centres [m].
    diameter : float
        Diameter of the ordinary dots [m] (< spacing).
    big_dot_diameter : float
        Diameter of the origin dot [m] (> diameter, < 2 * spacing - diameter). Required: without it the grid
        looks the same turned by 180 degrees and is rejected.

    Raises
    ------
    InputError
        No big dot (the grid has no orientation cue), bad counts or sizes.

    Notes
    -----
    Frame (RCT): point ``k = i * cols + j`` is ``(j * spacing, (rows - 1 - i) * spacing, 0)``; the big dot is
    point ``(rows - 1) * cols`` at the origin; z points out of the printed face (toward the camera).
    """

    _symmetric = True
    manifest_kind = "modified_circle_grid"
    manifest_keys = "rows, cols, spacing, diameter, big_dot_diameter (RCT's target, big dot = origin)"
    manifest_lengths = ("spacing", "diameter", "big_dot_diameter")

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> SymmetricCircleGrid:
        """The grid of a manifest's ``target: {kind: modified_circle_grid, rows, cols, spacing, diameter,
        big_dot_diameter, unit}``."""
        rows, cols, spacing, diameter, big = entry.need("rows", "cols", "spacing", "diameter", "big_dot_diameter")
        return SymmetricCircleGrid(rows, cols, spacing, diameter, big_dot_diameter=big)

    def __init__(self, rows: int, cols: int, spacing: float, diameter: float, *, big_dot_diameter: float | None = None):
        self.rows = check_count("rows", rows)
        self.cols = check_count("cols", cols)
        self.spacing = check_length("spacing", spacing)
        self.diameter = check_length("diameter", diameter)
        if big_dot_diameter is None:
            raise InputError(
                "big_dot_diameter",
                "a symmetric circle grid looks the same turned by 180 degrees, so its order would depend on the "
                "view; give the diameter of its big origin dot (RCT's modified circle grid, ModifiedCircleGrid), "
                "or use AsymmetricCircleGrid or HalconCaltab",
            )
        self.big_dot_diameter = check_length("big_dot_diameter", big_dot_diameter)
        if not self.diameter < self.spacing:
            raise InputError("diameter", f"dots of {diameter} m touch at spacing {spacing} m")
        if not self.diameter * 1.2 <= self.big_dot_diameter < 2 * self.spacing - self.diameter:
            raise InputError(
                "big_dot_diameter",
                f"must be at least 1.2 x the dot diameter ({1.2 * self.diameter:g} m) and below "
                f"2 * spacing - diameter ({2 * self.spacing - self.diameter:g} m), got {big_dot_diameter}",
            )
        i, j = np.divmod(np.arange(self.rows * self.cols), self.cols)
        self.points = np.column_stack([j * self.spacing, (self.rows - 1 - i) * self.spacing, np.zeros(i.size)])
        self.points.setflags(write=False)
        self.big_index = (self.rows - 1) * self.cols
        radii = np.full(self.num_points, self.diameter / 2.0)
        radii[self.big_index] = self.big_dot_diameter / 2.0
        self.radii = radii
        self.radii.setflags(write=False)
        self.name = f"modified circle grid {self.cols}x{self.rows}, {self.spacing * 1e3:g} mm"
        self._lattice_xy = np.column_stack([j, i])
        self._drawing: Drawing | None = None

    @property
    def z_toward_viewer(self) -> bool:
        return True

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            s = self.spacing
            x1 = (self.cols - 1) * s
            y1 = (self.rows - 1) * s
            shapes = [rectangle(-s, -s, x1 + s, y1 + s, 1.0)]
            shapes += [Circle((x, y), r, 0.0) for (x, y, _), r in zip(self.points, self.radii)]
            caption = (
                f"graphcal {self.name}, dots {self.diameter * 1e3:g} mm, origin dot "
                f"{self.big_dot_diameter * 1e3:g} mm - print at 100 %"
            )
            self._drawing = Drawing(tuple(shapes), front_y_down=False, caption=caption)
        return self._drawing

    def _choose(self, cands, areas: np.ndarray) -> int | None:
        big = int(np.argmax(areas))
        others = np.delete(areas, big)
        if not areas[big] > 1.5 * float(np.median(others)):
            return None  # no dot is clearly bigger
        hits = [k for k, (perm, _) in enumerate(cands) if perm[self.big_index] == big]
        return hits[0] if len(hits) == 1 else None


class ModifiedCircleGrid(SymmetricCircleGrid):
    """RCT's modified circle grid target (``ModifiedCircleGridTarget``), with its printed defaults.

    Parameters
    ----------
    rows, cols : int
        Default 10 x 10.
    spacing : float
        Default 0.0254 m (RCT's test sets).
    diameter, big_dot_diameter : float
        Default 0.010 m and 0.020 m (as printed on RCT's sheet).

    Notes
    -----
    See :class:`SymmetricCircleGrid` for the frame; it matches RCT's, so poses relative to the target agree
    with RCT's ``target_mount_to_target``.
    """

    def __init__(
        self,
        rows: int = 10,
        cols: int = 10,
        spacing: float = 0.0254,
        diameter: float = 0.010,
        big_dot_diameter: float = 0.020,
    ):
        super().__init__(rows, cols, spacing, diameter, big_dot_diameter=big_dot_diameter)
