"""HALCON's calibration-plate operators: gen_caltab, caltab_points, find_caltab, find_marks_and_pose,
disp_caltab, sim_caltab.

Thin wrappers over :class:`graphcal.plates.HalconCaltab` and :func:`graphcal.plates.render`, with HALCON's
argument order. Images are numpy arrays (H, W) (or (H, W, 3)); regions are boolean masks (H, W); image points
are ``(row, column)`` with ``(0, 0)`` the centre of the top-left pixel; poses are 7-value HALCON poses
(``[Tx, Ty, Tz, Rx, Ry, Rz, Type]``, degrees) in the length unit of the ``.descr`` file (metres). Output
control parameters are returned, in HALCON's order.

As in HALCON, the writing operator (gen_caltab) overwrites existing files; the Pythonic API
(:meth:`HalconCaltab.write_descr`) never does unless asked.
"""

from __future__ import annotations

import numbers
from typing import Any

import cv2
import numpy as np

from graphcal.cameras import camera_from_halcon
from graphcal.errors import InputError
from graphcal.plates.base import as_gray, check_camera
from graphcal.plates.halcon_caltab import GAUSS_SIZES, HalconCaltab
from graphcal.plates.render import render
from graphcal.pose import check_halcon_pose, halcon_pose_to_matrix, matrix_to_halcon_pose

__all__ = ["caltab_points", "gen_caltab", "find_caltab", "find_marks_and_pose", "disp_caltab", "sim_caltab"]


def _plate(cal_plate_descr: Any) -> HalconCaltab:
    if isinstance(cal_plate_descr, HalconCaltab):
        return cal_plate_descr
    return HalconCaltab.from_descr(cal_plate_descr)


def _number(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise InputError(name, f"must be a finite number, got {value!r}")
    return float(value)


def caltab_points(cal_plate_descr: Any) -> tuple[list, list, list]:
    """Read the mark centres of a calibration plate description.

    Parameters
    ----------
    cal_plate_descr : str or os.PathLike
        A ``.descr`` file (as gen_caltab writes it).

    Returns
    -------
    x, y, z : list of float
        Mark centres in the plate frame [m] (x right, y down, z into the plate), row by row from the smallest
        y, x increasing in each row; z is the description's z offset.
    """
    plate = _plate(cal_plate_descr)
    pts = plate.points
    return [float(v) for v in pts[:, 0]], [float(v) for v in pts[:, 1]], [float(v) for v in pts[:, 2]]


def gen_caltab(x_num, y_num, mark_dist, diameter_ratio, cal_plate_descr, cal_plate_ps_file) -> None:
    """Generate a calibration plate description file and a printable PostScript file.

    Parameters
    ----------
    x_num, y_num : int
        Marks per row and per column (> 1).
    mark_dist : float
        Distance between mark centres [m] (> 0).
    diameter_ratio : float
        Mark diameter / mark_dist, in (0, 1).
    cal_plate_descr : str or os.PathLike
        The ``.descr`` file to write (HALCON 12 / 18.11 layout byte for byte, apart from the version line,
        which names graphcal and the date).
    cal_plate_ps_file : str or os.PathLike
        The PostScript file to write: the plate at true scale (1:1 on a page the plate's size plus 10 mm
        margins; print without scaling).

    Notes
    -----
    Both files are written atomically and, as in HALCON, replace existing files.
    """
    plate = HalconCaltab(x_num, y_num, mark_dist, diameter_ratio)
    plate.write_descr(cal_plate_descr, overwrite=True)
    plate.to_ps(cal_plate_ps_file, overwrite=True)


def find_caltab(image, cal_plate_descr, size_gauss=3, mark_thresh=112, min_diam_marks=5) -> np.ndarray:
    """Segment the region of a standard calibration plate (the bright area inside its black frame).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The image (uint8, uint16 or float grey levels).
    cal_plate_descr : str or os.PathLike
        The plate's ``.descr`` file (for the number of marks).
    size_gauss : {0, 3, 5, 7, 9, 11}
        Gaussian smoothing mask size [pixel] (0: none).
    mark_thresh : float
        Grey threshold: the plate is the connected region of (smoothed) grey values >= mark_thresh.
    min_diam_marks : float
        Holes (marks) with a smaller equivalent diameter [pixel] are not counted.

    Returns
    -------
    (H, W) ndarray of bool
        The plate region, marks included: among the bright connected regions with about the plate's number
        of mark holes, the most convex one.

    Raises
    ------
    InputError
        Bad parameters, or no such region in the image (names ``image``).
    """
    gray = as_gray(image)
    plate = _plate(cal_plate_descr)
    if isinstance(size_gauss, bool) or size_gauss not in GAUSS_SIZES:
        raise InputError("size_gauss", f"must be one of {GAUSS_SIZES}, got {size_gauss!r}")
    thresh = _number("mark_thresh", mark_thresh)
    min_diam = _number("min_diam_marks", min_diam_marks)
    if min_diam < 0:
        raise InputError("min_diam_marks", f"must be >= 0, got {min_diam}")
    region = plate.find_region(gray, int(size_gauss), thresh, min_diam)
    if region is None:
        raise InputError(
            "image",
            f"no calibration plate found: no bright region (>= {thresh:g} grey levels) with about {plate.num_points} "
            "mark holes; check mark_thresh and the plate's visibility",
        )
    return region


def find_marks_and_pose(
    image,
    cal_plate_region,
    cal_plate_descr,
    cam_param,
    start_thresh=128,
    delta_thresh=10,
    min_thresh=18,
    alpha=0.9,
    min_cont_length=15,
    max_diam_marks=100,
) -> tuple[list, list, list]:
    """Extract the calibration marks in the plate region and the plate's pose.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
    cal_plate_region : (H, W) array of bool
        The plate region (find_caltab).
    cal_plate_descr : str or os.PathLike
    cam_param : sequence
        HALCON camera parameters (legacy or named tuple, metres).
    start_thresh, delta_thresh, min_thresh : float
        Mark contrast thresholds [grey levels] (graphcal reads HALCON's edge-amplitude thresholds as the
        marks' local contrast): start at start_thresh and lower by delta_thresh down to min_thresh until all
        marks are found and ordered.
    alpha : float
        HALCON's edge-filter smoothing; accepted for compatibility and not used (graphcal measures the
        marks' iso-contours, see docs/plates.md).
    min_cont_length : float
        Marks with a shorter contour [pixel] are ignored.
    max_diam_marks : float
        Marks with a larger diameter [pixel] are ignored.

    Returns
    -------
    r_coord, c_coord : list of float
        Mark centres (row, column) [pixel] in the order of caltab_points: ellipse centres of the marks'
        sub-pixel contours, corrected for perspective (they are the projections of the circle centres).
    start_pose : list of 7
        Pose of the plate in the camera frame (type 0, translation in metres, angles in degrees) from PnP
        on the marks.

    Raises
    ------
    InputError
        Bad parameters, a region that does not match the image, or marks not found (names ``image``).
    """
    gray = as_gray(image)
    plate = _plate(cal_plate_descr)
    region = np.asarray(cal_plate_region)
    if region.shape != gray.shape:
        raise InputError("cal_plate_region", f"must have the image's shape {gray.shape}, got {region.shape}")
    region = region.astype(bool)
    camera = camera_from_halcon(cam_param, "cam_param")
    check_camera(camera, gray, "cam_param")
    if camera.is_telecentric:
        raise InputError("cam_param", "find_marks_and_pose needs a perspective camera (its start pose comes from PnP)")
    values = {
        name: _number(name, v)
        for name, v in (
            ("start_thresh", start_thresh),
            ("delta_thresh", delta_thresh),
            ("min_thresh", min_thresh),
            ("alpha", alpha),
            ("min_cont_length", min_cont_length),
            ("max_diam_marks", max_diam_marks),
        )
    }
    if values["delta_thresh"] <= 0:
        raise InputError("delta_thresh", f"must be > 0, got {values['delta_thresh']}")
    if values["min_thresh"] > values["start_thresh"]:
        raise InputError(
            "min_thresh", f"must be <= start_thresh ({values['start_thresh']}), got {values['min_thresh']}"
        )
    found = plate.find_marks(
        gray,
        region,
        camera,
        start_thresh=values["start_thresh"],
        delta_thresh=values["delta_thresh"],
        min_thresh=values["min_thresh"],
        min_cont_length=values["min_cont_length"],
        max_diam_marks=values["max_diam_marks"],
    )
    if found is None or found[1] is None:
        raise InputError(
            "image",
            f"the {plate.num_points} marks of the plate were not all found in the plate region (or could not "
            "be ordered by the corner triangle); check the region, the thresholds and the focus",
        )
    pixels, pose = found
    return [float(v) for v in pixels[:, 1]], [float(v) for v in pixels[:, 0]], matrix_to_halcon_pose(pose, 0)


def sim_caltab(
    cal_plate_descr, cam_param, cal_plate_pose, gray_background=128, gray_plate=224, gray_marks=32, scale_fac=1.0
) -> np.ndarray:
    """Simulate an image of the calibration plate.

    Parameters
    ----------
    cal_plate_descr : str or os.PathLike
    cam_param : sequence
        HALCON camera parameters (gives the image size).
    cal_plate_pose : sequence of 7
        The plate's pose in the camera frame (HALCON pose, metres).
    gray_background, gray_plate, gray_marks : int
        Grey values (0..255) of the image background, of the plate (rim, white areas) and of the marks (frame,
        triangle and marks). Defaults 128 (HALCON's documented default) and graphcal's 224 and 32.
    scale_fac : float
        Sampling density at the marks' boundaries: ``round(8 * scale_fac)`` samples per pixel side (1..32),
        HALCON's "number of supporting points" knob.

    Returns
    -------
    (H, W) ndarray of uint8
        Boundary pixels are mixed linearly between the grey values by the area covered (no blur, no noise;
        use graphcal.plates.render for those).
    """
    plate = _plate(cal_plate_descr)
    camera = camera_from_halcon(cam_param, "cam_param")
    pose = halcon_pose_to_matrix(check_halcon_pose(cal_plate_pose, "cal_plate_pose"))
    fac = _number("scale_fac", scale_fac)
    if fac <= 0:
        raise InputError("scale_fac", f"must be > 0, got {fac}")
    given = (("gray_background", gray_background), ("gray_plate", gray_plate), ("gray_marks", gray_marks))
    levels = {n: _number(n, v) for n, v in given}
    for n, v in levels.items():
        if not 0 <= v <= 255:
            raise InputError(n, f"must be a grey value in 0..255, got {v}")
    return render(
        plate,
        camera,
        pose,
        white=levels["gray_plate"],
        black=levels["gray_marks"],
        background=levels["gray_background"],
        supersampling=int(np.clip(round(8 * fac), 1, 32)),
    )


def disp_caltab(image, cal_plate_descr, cam_param, cal_plate_pose, scale_fac=1.0) -> np.ndarray:
    """Draw the projected calibration plate over an image.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The image to draw on (converted to grey, then to RGB).
    cal_plate_descr : str or os.PathLike
    cam_param : sequence
        HALCON camera parameters.
    cal_plate_pose : sequence of 7
        The plate's pose in the camera frame (HALCON pose, metres).
    scale_fac : float
        Density of the drawn contours: ``max(8, round(48 * scale_fac))`` points per mark contour.

    Returns
    -------
    (H, W, 3) ndarray of uint8
        RGB image with the marks' projected contours and the lines joining neighbouring marks in green, the
        black frame's projected outline in yellow, and the plate's x axis (red) and y axis (blue) from the
        origin, one mark distance long. Drawn anti-aliased at 1/16 pixel precision.
    """
    gray = as_gray(image)
    plate = _plate(cal_plate_descr)
    camera = camera_from_halcon(cam_param, "cam_param")
    check_camera(camera, gray, "cam_param")
    pose = halcon_pose_to_matrix(check_halcon_pose(cal_plate_pose, "cal_plate_pose"))
    fac = _number("scale_fac", scale_fac)
    if fac <= 0:
        raise InputError("scale_fac", f"must be > 0, got {fac}")
    out = cv2.cvtColor(np.clip(np.rint(gray), 0, 255).astype(np.uint8), cv2.COLOR_GRAY2RGB)
    rot, trans = pose[:3, :3], pose[:3, 3]
    z = plate.z_offset
    shift = 4

    def poly(points_xy: np.ndarray, colour, closed: bool) -> None:
        pts3 = np.column_stack([points_xy, np.full(len(points_xy), z)]) @ rot.T + trans
        ok = camera.valid_mask(pts3)
        if not ok.all():
            return
        px = camera.project(pts3)
        cv2.polylines(out, [np.rint(px * (1 << shift)).astype(np.int32)], closed, colour, 1, cv2.LINE_AA, shift)

    n_cont = max(8, int(round(48 * fac)))
    ang = np.linspace(0, 2 * np.pi, n_cont, endpoint=False)
    green, yellow, red, blue = (0, 255, 0), (255, 255, 0), (255, 0, 0), (0, 0, 255)
    for (x, y, _), r in zip(plate.points, plate.radii):
        poly(np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang)]), green, True)
    grid = plate.points[:, :2].reshape(plate.rows, plate.cols, 2)
    seg = np.linspace(0.0, 1.0, max(2, n_cont // 4))[:, None]
    for line in list(grid) + list(np.transpose(grid, (1, 0, 2))):
        pts = np.concatenate([a + seg * (b - a) for a, b in zip(line[:-1], line[1:])])
        poly(pts, green, False)
    fr = plate.frame
    corners = np.array([[fr[0], fr[3]], [fr[2], fr[3]], [fr[2], fr[1]], [fr[0], fr[1]], [fr[0], fr[3]]])
    poly(np.concatenate([a + seg * (b - a) for a, b in zip(corners[:-1], corners[1:])]), yellow, False)
    d = plate.mark_dist
    poly(seg * np.array([[d, 0.0]]), red, False)
    poly(seg * np.array([[0.0, d]]), blue, False)
    return out
