"""Chessboards: the inner corners of a black-and-white checker pattern.

Frame and order: origin at the first inner corner, x along a row of ``cols`` corners, y along a column of
``rows`` corners, z into the board (x right, y down when the board is seen from the front); point
``k = i * cols + j`` is ``(j * square, i * square, 0)``, as OpenCV's calibration samples and ViSP use.

Orientation cue: the printed board has ``(cols + 1) x (rows + 1)`` squares; the corner square beyond point 0
is black. When ``cols + rows`` is odd, turning the board by 180 degrees swaps the colour of every square, so
of the two orders that keep the board's handedness (a physical board is never seen mirrored) exactly one
predicts the observed colours of the inner squares; point 0 is then the inner corner next to a black corner
square. When ``cols + rows`` is even the board looks the same turned by 180 degrees (and by 90 degrees if
square) and the order cannot be fixed: such boards are rejected at construction.

Detection: OpenCV's ``findChessboardCorners`` (default flags), else ``findChessboardCornersSB``
(sector-based), then ``cornerSubPix`` over about 0.3 squares, then the order above.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.plates._drawing import Drawing, rectangle
from graphcal.plates.base import (
    CalibrationObject,
    _apply_h,
    check_count,
    check_length,
    grid_candidates,
    sample_mean,
    to_uint8,
)
from graphcal.plates.registry import PlateEntry, register_plate

__all__ = ["Chessboard"]

# Images larger than this (pixels along the longer side) are searched at reduced size first.
_SEARCH_SIZE = 1024


@register_plate
class Chessboard(CalibrationObject):
    """A chessboard with ``cols`` x ``rows`` inner corners.

    Parameters
    ----------
    cols : int
        Inner corners per row (along x), >= 2 (OpenCV's pattern width; 9 for a "9 x 6" board).
    rows : int
        Inner corners per column (along y), >= 2. ``cols + rows`` must be odd (see the module notes).
    square : float
        Side of a square [m].
    margin : float, optional
        White border around the squares on the printed sheet [m] (default one square).

    Raises
    ------
    InputError
        Counts < 2, ``cols + rows`` even (the board looks alike when turned), square <= 0.
    """

    _uint8_detection = True  # (OpenCV's 8-bit detector and cornerSubPix see nothing else)
    manifest_kind = "chessboard"
    manifest_keys = "cols, rows (inner corners), square"
    manifest_lengths = ("square",)

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> Chessboard:
        """The board of a manifest's ``target: {kind: chessboard, cols, rows, square, unit}``."""
        cols, rows, square = entry.need("cols", "rows", "square")
        return cls(cols, rows, square)

    def __init__(self, cols: int, rows: int, square: float, *, margin: float | None = None):
        self.cols = check_count("cols", cols)
        self.rows = check_count("rows", rows)
        if (self.cols + self.rows) % 2 == 0:
            raise InputError(
                "cols, rows",
                f"a {self.cols} x {self.rows} chessboard looks the same turned by 180 degrees (both counts "
                f"{'even' if self.cols % 2 == 0 else 'odd'}), so its corner order would depend on the view; use "
                "a board whose inner-corner counts differ in parity (e.g. 9 x 6), or a ChArUco board",
            )
        self.square = check_length("square", square)
        self.margin = self.square if margin is None else check_length("margin", margin, allow_zero=True)
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        self.points = np.column_stack([j.ravel() * self.square, i.ravel() * self.square, np.zeros(j.size)])
        self.points.setflags(write=False)
        self.name = f"chessboard {self.cols}x{self.rows} inner corners, {self.square * 1e3:g} mm"
        self._drawing: Drawing | None = None

    @functools.cached_property
    def _inner_squares(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (M, 2) [m] of the inner squares (a, b), 1 <= a < cols, 1 <= b < rows, spanning
        [(a - 1) s, a s] x [(b - 1) s, b s], and which are black (a + b even)."""
        s = self.square
        a, b = np.meshgrid(np.arange(1, self.cols), np.arange(1, self.rows))
        centres = np.column_stack([(a.ravel() - 0.5) * s, (b.ravel() - 0.5) * s])
        return centres, (a.ravel() + b.ravel()) % 2 == 0

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            s, m = self.square, self.margin
            shapes = [rectangle(-s - m, -s - m, self.cols * s + m, self.rows * s + m, 1.0)]
            for b in range(self.rows + 1):
                for a in range(self.cols + 1):
                    if (a + b) % 2 == 0:
                        shapes.append(rectangle((a - 1) * s, (b - 1) * s, a * s, b * s, 0.0))
            caption = f"graphcal {self.name} - print at 100 % ({self.cols + 1} x {self.rows + 1} squares)"
            self._drawing = Drawing(tuple(shapes), front_y_down=True, caption=caption)
        return self._drawing

    def _find_corners(self, u8: np.ndarray) -> np.ndarray | None:
        size = (self.cols, self.rows)
        scale = 1.0
        search = u8
        longest = max(u8.shape)
        if longest > _SEARCH_SIZE:
            scale = _SEARCH_SIZE / longest
            search = cv2.resize(u8, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        # The classic detector first (OpenCV's default flags; its FAST_CHECK pre-test is left out: on an image
        # that shows the board it costs about as much as the search itself, and an image without one goes on
        # to the second detector anyway), then the sector-based one (more robust to blur and low contrast;
        # its exhaustive mode costs seconds and is not used); cornerSubPix refines whichever succeeded.
        ok, corners = cv2.findChessboardCorners(
            search, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not ok:
            flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
            ok, corners = cv2.findChessboardCornersSB(search, size, flags=flags)
            if not ok:
                return None
        pts = corners.reshape(-1, 2).astype(np.float64)
        if scale != 1.0:
            # Back to full resolution (pixel centres at integers: x_full + 0.5 = (x_small + 0.5) / scale).
            pts = (pts + 0.5) / scale - 0.5
        # Gradient-orthogonality refinement (cornerSubPix) over a window of about 0.3 squares: more accurate
        # than the detectors' own estimates on blurred, noisy, tilted views (docs/plates.md, bench/detection.py).
        step = _min_step(pts.reshape(self.rows, self.cols, 2))
        win = int(np.clip(round(0.3 * step), 2, 12))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)
        refined = cv2.cornerSubPix(u8, pts.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit)
        return refined.reshape(-1, 2).astype(np.float64)

    def _detect(self, gray: np.ndarray, camera: CameraModel):
        u8 = to_uint8(gray)
        pts = self._find_corners(u8)
        if pts is None:
            return None
        grid = pts.reshape(self.rows, self.cols, 2)
        model = self.points[:, :2].reshape(self.rows, self.cols, 2)
        step = _min_step(grid)
        cands = grid_candidates(grid, model, self.z_toward_viewer, tolerance_px=max(2.0, 0.25 * step))
        if not cands:
            return None
        # Colour cue: a candidate order predicts which squares are black (square (a, b), spanning
        # [(a - 1) s, a s] x [(b - 1) s, b s], is black when a + b is even). With cols + rows odd, the turned
        # order predicts every square's colour inverted, so the inner squares (always in view) decide.
        centres, black = self._inner_squares
        # All candidates' square centres sampled in one call.
        sampled = sample_mean(gray, np.vstack([_apply_h(h, centres) for _, h in cands]), max(1.0, 0.2 * step))
        scores = []
        for grey in sampled.reshape(len(cands), -1):
            ok = np.isfinite(grey)
            if not (ok & black).any() or not (ok & ~black).any():
                scores.append(np.nan)
                continue
            scores.append(float(np.mean(grey[ok & ~black]) - np.mean(grey[ok & black])))
        scores = np.array(scores)
        good = np.flatnonzero(scores > 10.0)
        if len(good) != 1:
            return None
        k = int(good[0])
        return np.arange(self.num_points), pts[cands[k][0]], None


def _min_step(grid: np.ndarray) -> float:
    dx = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    dy = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    return float(min(np.median(dx), np.median(dy)))
