"""Calibration objects: their points, detection in images, printing at true scale, synthetic rendering.

Every object implements :class:`CalibrationObject`: ``points`` (N, 3) in metres in its own frame, ``detect``
(an :class:`~graphcal.problem.Observation` in the object's point order, pixels as (x = col, y = row)),
``detect_with_pose`` (plus ``cam_H_obj`` from PnP), ``to_svg`` / ``to_pdf``. See docs/plates.md. Each kind
registers its data-set manifest name and how a manifest entry builds it (:mod:`graphcal.plates.registry`).
"""

from graphcal.plates._drawing import Circle, Drawing, Polygon, rectangle
from graphcal.plates.apriltag import APRILTAG_FAMILIES, AprilTag
from graphcal.plates.base import CalibrationObject, as_gray, pnp_pose, reprojection_rms
from graphcal.plates.charuco import CharucoBoard, aruco_dictionary
from graphcal.plates.chessboard import Chessboard
from graphcal.plates.circle_grid import AsymmetricCircleGrid, ModifiedCircleGrid, SymmetricCircleGrid
from graphcal.plates.halcon_caltab import HalconCaltab
from graphcal.plates.registry import PLATE_KINDS, PlateEntry, plate_from_manifest, register_plate
from graphcal.plates.render import DEFAULT_SUPERSAMPLING, render

__all__ = [
    "CalibrationObject",
    "HalconCaltab",
    "Chessboard",
    "AsymmetricCircleGrid",
    "SymmetricCircleGrid",
    "ModifiedCircleGrid",
    "CharucoBoard",
    "AprilTag",
    "APRILTAG_FAMILIES",
    "aruco_dictionary",
    "render",
    "DEFAULT_SUPERSAMPLING",
    "as_gray",
    "pnp_pose",
    "reprojection_rms",
    "PLATE_KINDS",
    "PlateEntry",
    "plate_from_manifest",
    "register_plate",
    "Drawing",
    "Polygon",
    "Circle",
    "rectangle",
]
