"""A single AprilTag (36h11 by default): the four outer corners of its black square.

Frame: origin at the tag centre, x right, y down when the tag is seen upright from the front, z into the tag.
Points, in OpenCV's corner order (clockwise in the image): 0 top-left ``(-s/2, -s/2)``, 1 top-right
``(s/2, -s/2)``, 2 bottom-right ``(s/2, s/2)``, 3 bottom-left ``(-s/2, s/2)``, with ``s`` the side of the
black square (the AprilTag convention for the tag size; ViSP's "size: 0.048 m").

Relation to other tag frames: OpenCV's ``SOLVEPNP_IPPE_SQUARE`` marker frame (x right, y up, z toward the
viewer) is this one rotated 180 degrees about x; ViSP's ``vpDetectorAprilTag`` frame (x left, y down, z toward
the viewer, per the Franka data set's SOURCE.md) is this one rotated 180 degrees about y.

Detection: OpenCV's ArUco detector with the ``DICT_APRILTAG_*`` dictionaries (the tag's identity fixes the
corner order), then sub-pixel corners from lines fitted to the four sides of the black square.
"""

from __future__ import annotations

import math
import numbers

import cv2
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.plates._drawing import Drawing, rectangle
from graphcal.plates.base import CalibrationObject, to_uint8
from graphcal.plates.charuco import marker_shapes
from graphcal.plates.registry import PlateEntry, register_plate

__all__ = ["AprilTag", "APRILTAG_FAMILIES"]

# Half width [pixel] of the part of an edge profile whose area places the edge.
_EDGE_HALF_WIDTH = 3.0

#: Tag families and their OpenCV dictionaries.
APRILTAG_FAMILIES = {
    "36h11": "DICT_APRILTAG_36h11",
    "36h10": "DICT_APRILTAG_36h10",
    "25h9": "DICT_APRILTAG_25h9",
    "16h5": "DICT_APRILTAG_16h5",
}


@register_plate
class AprilTag(CalibrationObject):
    """One AprilTag of a given family and id.

    Parameters
    ----------
    tag_id : int
        The tag's id in its family (>= 0).
    size : float
        Side of the tag's black square [m].
    family : str
        '36h11' (default), '36h10', '25h9' or '16h5'.
    margin : float, optional
        White border around the black square on the printed sheet [m] (default two bit cells; the tag
        needs at least one white cell around it).
    """

    manifest_kind = "apriltag"
    manifest_keys = "family ('36h11'), id, size (black square side)"
    manifest_lengths = ("size",)

    @classmethod
    def from_manifest(cls, entry: PlateEntry) -> AprilTag:
        """The tag of a manifest's ``target: {kind: apriltag, family, id, size, unit}``."""
        family, tag_id, size = entry.need("family", "id", "size")
        return cls(tag_id, size, str(family))

    def __init__(self, tag_id: int, size: float, family: str = "36h11", *, margin: float | None = None):
        if family not in APRILTAG_FAMILIES:
            raise InputError("family", f"unknown AprilTag family {family!r}; known: {', '.join(APRILTAG_FAMILIES)}")
        self._dict = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, APRILTAG_FAMILIES[family]))
        n_tags = int(self._dict.bytesList.shape[0])
        if isinstance(tag_id, (bool, np.bool_)) or not isinstance(tag_id, numbers.Integral) or not 0 <= tag_id < n_tags:
            raise InputError("tag_id", f"must be an integer in 0..{n_tags - 1} for family {family}, got {tag_id!r}")
        if (
            isinstance(size, (bool, np.bool_))
            or not isinstance(size, numbers.Real)
            or not math.isfinite(size)
            or size <= 0
        ):
            raise InputError("size", f"must be a length > 0 [m], got {size!r}")
        self.tag_id, self.size, self.family = int(tag_id), float(size), family
        self.cells = self._dict.markerSize + 2  # bit cells across the black square
        cell = self.size / self.cells
        self.margin = 2 * cell if margin is None else float(margin)
        if not (math.isfinite(self.margin) and self.margin >= cell):
            raise InputError("margin", f"must be at least one bit cell ({cell:g} m), got {margin!r}")
        h = self.size / 2.0
        self.points = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        self.points.setflags(write=False)
        self.name = f"AprilTag {family} id {self.tag_id}, {self.size * 1e3:g} mm"
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(self._dict, params)
        self._drawing: Drawing | None = None

    @property
    def drawing(self) -> Drawing:
        if self._drawing is None:
            h, m = self.size / 2.0, self.margin
            shapes = [rectangle(-h - m, -h - m, h + m, h + m, 1.0)]
            shapes += marker_shapes(self._dict, self.tag_id, self.points)
            caption = f"graphcal {self.name} (black square) - print at 100 %"
            self._drawing = Drawing(tuple(shapes), front_y_down=True, caption=caption)
        return self._drawing

    def _detect(self, gray: np.ndarray, camera: CameraModel):
        u8 = to_uint8(gray)
        try:
            corners, ids, _ = self._detector.detectMarkers(u8)
        except cv2.error:
            return None
        if ids is None:
            return None
        ids = np.asarray(ids).ravel()
        hits = np.flatnonzero(ids == self.tag_id)
        if hits.size != 1:
            return None  # absent, or several copies of the tag (ambiguous)
        quad = np.asarray(corners[hits[0]], dtype=np.float64).reshape(4, 2)
        refined = _refine_square(gray, quad, self.cells, camera)
        return np.arange(4), (quad if refined is None else refined), None


def _bilinear(gray: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Exact bilinear interpolation at (x, y) (inside the image), float64 (cv2.remap quantises weights to 1/32)."""
    x0 = np.floor(xs).astype(np.int64)
    y0 = np.floor(ys).astype(np.int64)
    x0 = np.clip(x0, 0, gray.shape[1] - 2)
    y0 = np.clip(y0, 0, gray.shape[0] - 2)
    tx = xs - x0
    ty = ys - y0
    g = gray.astype(np.float64)
    v00 = g[y0, x0]
    v01 = g[y0, x0 + 1]
    v10 = g[y0 + 1, x0]
    v11 = g[y0 + 1, x0 + 1]
    return (v00 * (1 - tx) + v01 * tx) * (1 - ty) + (v10 * (1 - tx) + v11 * tx) * ty


def _to_plane(camera: CameraModel, pixels: np.ndarray) -> np.ndarray:
    """Pixels -> undistorted image-plane coordinates in which straight object lines stay straight."""
    origins, directions = camera.line_of_sight(pixels, check=False)
    if camera.is_telecentric:
        return origins[:, :2]
    return directions[:, :2] / directions[:, 2:3]


def _from_plane(camera: CameraModel, xy: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_to_plane` (a point at z = 1 on the line: any z for telecentric cameras)."""
    return camera.project(np.column_stack([xy, np.ones(len(xy))]), check=False)


def _refine_square(gray: np.ndarray, quad: np.ndarray, cells: int, camera: CameraModel) -> np.ndarray | None:
    """Corners of a dark square on bright ground from lines fitted to sub-pixel edge points of its sides.

    Profiles across each side, from half a bit cell inside (the black border) to half a cell outside (the
    white margin), are laid out in the tag's own coordinates and mapped to the image by the homography of the
    detector's corners, so they follow the perspective; they are sampled bilinearly. Each edge point is placed
    by the area of its step, ``s0 + integral of (outer - p) / (outer - inner)`` over +-3 pixels (exact for a
    blurred or pixel-integrated step, and free of the phase bias of an interpolated half-level crossing). The
    edge points are undistorted with the camera model (lines of sight), a line is fitted to each side there
    (total least squares, one round of outlier rejection), and the corners are the intersections of adjacent
    lines, projected back to pixels. A bit cell at each end of a side is left out. None if a side has too few
    points.
    """
    h, w = gray.shape
    side_len = np.linalg.norm(np.roll(quad, -1, axis=0) - quad, axis=1)
    if float(side_len.min()) / cells < 1.5:
        return None
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    outward = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    hom = cv2.getPerspectiveTransform(unit.astype(np.float32), quad.astype(np.float32)).astype(np.float64)
    cell = 1.0 / cells
    # Profile samples about 0.25 pixel apart: the crossing is interpolated linearly between two samples.
    n_off = max(15, int(4.0 * float(side_len.max()) / cells) | 1)
    offsets = np.linspace(-0.5 * cell, 0.5 * cell, n_off)
    lines = []
    for k in range(4):
        p, q = unit[k], unit[(k + 1) % 4]
        n_along = max(12, int(2 * side_len[k]))
        ts = np.linspace(cell, 1.0 - cell, n_along)
        base = p[None, :] + ts[:, None] * (q - p)[None, :]
        samples = base[:, None, :] + offsets[None, :, None] * outward[k][None, None, :]
        img_pts = _homography(hom, samples.reshape(-1, 2)).reshape(n_along, n_off, 2)
        xs, ys = img_pts[..., 0], img_pts[..., 1]
        if xs.min() < 0 or ys.min() < 0 or xs.max() > w - 1 or ys.max() > h - 1:
            return None
        prof = _bilinear(gray, xs, ys)
        # Levels from the profile's ends, the step's area from its middle (+-_EDGE_HALF_WIDTH pixels: wide
        # enough for the blurred edge, narrow enough to keep the noise out of the integral).
        px_per_unit = float(side_len[k])
        half = min(0.45 * cell, _EDGE_HALF_WIDTH / px_per_unit)
        mid = np.abs(offsets) <= half
        inner = np.median(prof[:, offsets < -half], axis=1) if (offsets < -half).sum() >= 2 else prof[:, 0]
        outer = np.median(prof[:, offsets > half], axis=1) if (offsets > half).sum() >= 2 else prof[:, -1]
        contrast = outer - inner
        good = contrast >= 10
        frac = np.clip((outer[:, None] - prof[:, mid]) / np.where(good, contrast, 1.0)[:, None], 0.0, 1.0)
        om = offsets[mid]
        s_edge = om[0] + np.sum((frac[:, 1:] + frac[:, :-1]) * np.diff(om)[None, :], axis=1) / 2.0
        pts = list((base + s_edge[:, None] * outward[k][None, :])[good])
        if len(pts) < 6:
            return None
        plane = _to_plane(camera, _homography(hom, np.array(pts)))
        line = _fit_line(plane)
        if line is None:
            return None
        lines.append(line)
    out = np.empty((4, 2))
    for k in range(4):
        (c1, d1), (c2, d2) = lines[(k - 1) % 4], lines[k]
        a = np.column_stack([d1, -d2])
        if abs(np.linalg.det(a)) < 1e-12:
            return None
        s_, _ = np.linalg.solve(a, c2 - c1)
        out[k] = c1 + s_ * d1
    out = _from_plane(camera, out)
    if np.max(np.linalg.norm(out - quad, axis=1)) > 0.5 * float(side_len.mean()) / cells:
        return None  # the fit disagrees with the detector: keep the detector's corners
    return out


def _homography(hom: np.ndarray, xy: np.ndarray) -> np.ndarray:
    p = np.column_stack([xy, np.ones(len(xy))]) @ hom.T
    return p[:, :2] / p[:, 2:3]


def _fit_line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Total-least-squares line (point, unit direction), refitted once without points beyond 3 MADs."""
    for _ in range(2):
        c = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
        d, n = vt[0], vt[1]
        r = (pts - c) @ n
        mad = float(np.median(np.abs(r - np.median(r)))) * 1.4826
        keep = np.abs(r) <= max(3.0 * mad, 1e-15)
        if keep.all() or keep.sum() < 6:
            break
        pts = pts[keep]
    return c, d
