"""ChArUco boards: chessboard corners identified by the ArUco markers in the white squares.

Frame (OpenCV >= 4.6 ``cv2.aruco.CharucoBoard``): origin at the board's top-left outer corner, x along the
``squares_x`` squares, y along the ``squares_y`` squares (down), z into the board. Corner ``id`` is the inner
chessboard corner ``((j + 1) square, (i + 1) square, 0)`` with ``id = i * (squares_x - 1) + j``; ``points``
lists all corners by id and a detection returns the detected subset in increasing id order (partial views
are allowed). Boards printed by older OpenCV with an even number of rows (``legacy=True``) place the
markers differently; their corner frame is the same.

The markers make the order unique, so every size is accepted. Detection: OpenCV's ``CharucoDetector``
(marker detection, local homographies, corner interpolation), then ``cornerSubPix`` on the corners.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.plates._drawing import Drawing, Polygon, rectangle
from graphcal.plates.base import CalibrationObject, to_uint8
from graphcal.plates.registry import PlateEntry, register_plate

__all__ = ["CharucoBoard", "aruco_dictionary"]


def aruco_dictionary(dictionary: Any, parameter: str = "dictionary") -> tuple[Any, str]:
    """An OpenCV ArUco dictionary from its name ('DICT_6X6_250'), its OpenCV number (10) or itself.

    Returns
    -------
    (cv2.aruco.Dictionary, str)
        The dictionary and a name for messages.
    """
    if isinstance(dictionary, cv2.aruco.Dictionary):
        return dictionary, "custom dictionary"
    if isinstance(dictionary, str):
        key = dictionary.strip().upper()
        if not key.startswith("DICT_"):
            key = "DICT_" + key
        code = getattr(cv2.aruco, key, None)
        if not isinstance(code, int):
            names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n.upper() == n)
            raise InputError(parameter, f"unknown ArUco dictionary {dictionary!r}; known: {', '.join(names)}")
        return cv2.aruco.getPredefinedDictionary(code), key
    if isinstance(dictionary, numbers.Integral) and not isinstance(dictionary, bool):
        codes = {getattr(cv2.aruco, n): n for n in dir(cv2.aruco) if n.startswith("DICT_") and n.upper() == n}
        if int(dictionary) not in codes:
            raise InputError(parameter, f"unknown ArUco dictionary number {dictionary}")
        return cv2.aruco.getPredefinedDictionary(int(dictionary)), codes[int(dictionary)]
    raise InputError(
        parameter, f"must be a dictionary name, an OpenCV dictionary number or a Dictionary, got {dictionary!r}"
    )


def marker_shapes(dictionary: Any, marker_id: int, corners: np.ndarray) -> list:
    """Shapes of one ArUco marker whose outer corners (TL, TR, BR, BL) are given in the object frame.

    A black square, then the white cells of the marker's bit pattern (runs of cells in a row merged).
    """
    bits = dictionary.markerSize
    cells = bits + 2
    img = cv2.aruco.generateImageMarker(dictionary, int(marker_id), cells, borderBits=1)
    tl, tr, br, bl = (np.asarray(c, dtype=float)[:2] for c in corners)
    ex = (tr - tl) / cells
    ey = (bl - tl) / cells
    shapes: list = [Polygon(np.array([tl, tr, br, bl]), 0.0)]
    for r in range(cells):
        c = 0
        while c < cells:
            if img[r, c] > 127:
                c0 = c
                while c < cells and img[r, c] > 127:
                    c += 1
                p0 = tl + ex * c0 + ey * r
                shapes.append(Polygon(np.array([p0, p0 + ex * (c - c0), p0 + ex * (c - c0) + ey, p0 + ey]), 1.0))
            else:
                c += 1
    return shapes


@register_plate
class CharucoBoard(CalibrationObject):
    """A ChArUco board (OpenCV's ``CharucoBoard``).

    Parameters
    ----------
    squares_x, squares_y : int
        Squares along x and along y (RCT's "cols 5, rows 7" board is ``squares_x=5, squares_y=7``), >= 2.
    square : float
        Square side [m].
    marker : float
        Marker side [m], < square.
    dictionary : str, int or cv2.aruco.Dictionary
        ArUco dictionary: a name ('DICT_6X6_250', '6X6_250') or OpenCV's number (10 = DICT_6X6_250).
    legacy : bool
        OpenCV < 4.6 marker layout (only differs for an even ``squares_y``).
    min_corners : int
        Fewest detected corners for a detection (>= 4; default 6); collinear sets are refused.
    margin : float, optional
        White border of the printed sheet [m] (default half a square).

    Attributes
    ----------
    points : ((squares_x - 1) * (squares_y - 1), 3) ndarray
        Inner corners by id [m], board frame.
    """

    _uint8_detection = True  # (OpenCV's 8-bit detector and cornerSubPix see nothing else)
    manifest_kind = "charuco"
    manifest_keys = "squares_x, squares_y, square, marker, dictionary (name or OpenCV number), legacy (optional)"
    manifest_lengths = ("square", "marker")

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> CharucoBoard:
        """The board of a manifest's ``target: {kind: charuco, squares_x, squares_y, square, marker, ...}``."""
        sx, sy, square, marker = entry.need("squares_x", "squares_y", "square", "marker")
        return cls(sx, sy, square, marker, entry.get("dictionary", "DICT_6X6_250"), legacy=bool(entry.get("legacy")))

    def __init__(
        self,
        squares_x: int,
        squares_y: int,
        square: float,
        marker: float,
        dictionary: Any = "DICT_6X6_250",
        *,
        legacy: bool = False,
        min_corners: int = 6,
        margin: float | None = None,
    ):
        for name, v in (("squares_x", squares_x), ("squares_y", squares_y)):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral) or v < 2:
                raise InputError(name, f"must be an integer >= 2, got {v!r}")
        for name, v in (("square", square), ("marker", marker)):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
                raise InputError(name, f"must be a length > 0 [m], got {v!r}")
        if not marker < square:
            raise InputError("marker", f"must be smaller than the square ({square} m), got {marker}")
        if isinstance(min_corners, bool) or not isinstance(min_corners, numbers.Integral) or min_corners < 4:
            raise InputError("min_corners", f"must be an integer >= 4, got {min_corners!r}")
        self.squares_x, self.squares_y = int(squares_x), int(squares_y)
        self.square, self.marker = float(square), float(marker)
        self.margin = 0.5 * self.square if margin is None else float(margin)
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise InputError("margin", f"must be a length >= 0 [m], got {margin!r}")
        self.min_corners = int(min_corners)
        self._dict, dict_name = aruco_dictionary(dictionary)
        self.board = cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square, self.marker, self._dict)
        self.board.setLegacyPattern(bool(legacy))
        self.legacy = bool(legacy)
        self.points = np.array(self.board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        self.points.setflags(write=False)
        self.name = f"ChArUco {self.squares_x}x{self.squares_y} squares, {self.square * 1e3:g} mm, {dict_name}"
        self._detector = cv2.aruco.CharucoDetector(self.board)
        self._drawing: Drawing | None = None

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            s, m = self.square, self.margin
            w, h = self.squares_x * s, self.squares_y * s
            shapes: list = [rectangle(-m, -m, w + m, h + m, 1.0)]
            marker_corners = [np.asarray(c, dtype=float).reshape(4, 3) for c in self.board.getObjPoints()]
            ids = np.asarray(self.board.getIds()).ravel()
            has_marker = set()
            for c in marker_corners:
                centre = c[:, :2].mean(axis=0)
                has_marker.add((int(centre[0] // s), int(centre[1] // s)))
            for b in range(self.squares_y):
                for a in range(self.squares_x):
                    if (a, b) not in has_marker:
                        shapes.append(rectangle(a * s, b * s, (a + 1) * s, (b + 1) * s, 0.0))
            for mid, c in zip(ids, marker_corners):
                shapes += marker_shapes(self._dict, int(mid), c)
            caption = f"graphcal {self.name}, markers {self.marker * 1e3:g} mm - print at 100 %"
            self._drawing = Drawing(tuple(shapes), front_y_down=True, caption=caption)
        return self._drawing

    def _detect(self, gray: np.ndarray, camera: CameraModel):
        u8 = to_uint8(gray)
        try:
            corners, ids, _, _ = self._detector.detectBoard(u8)
        except cv2.error:
            return None
        if ids is None or corners is None or len(ids) < self.min_corners:
            return None
        ids = np.asarray(ids).ravel().astype(int)
        pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
        if self.board.checkCharucoCornersCollinear(ids.reshape(-1, 1)):
            return None
        order = np.argsort(ids)
        ids, pts = ids[order], pts[order]
        # Refine: window of about 0.2 squares (the markers start 0.5 (square - marker) from each corner).
        step = self._square_px(ids, pts)
        if step is not None:
            inset = 0.5 * (self.square - self.marker) / self.square
            win = int(np.clip(round(min(0.3, 0.8 * inset) * step), 2, 10))
            crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)
            pts = cv2.cornerSubPix(u8, pts.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit)
            pts = pts.reshape(-1, 2).astype(np.float64)
        return ids, pts, None

    def _square_px(self, ids: np.ndarray, pts: np.ndarray) -> float | None:
        """Median image distance [pixel] between detected corners that are board neighbours."""
        nx = self.squares_x - 1
        pos = {int(i): p for i, p in zip(ids, pts)}
        d = []
        for i, p in pos.items():
            if i % nx != nx - 1 and i + 1 in pos:
                d.append(np.linalg.norm(pos[i + 1] - p))
            if i + nx in pos:
                d.append(np.linalg.norm(pos[i + nx] - p))
        return float(np.median(d)) if d else None
