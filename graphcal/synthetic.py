"""Synthetic hand-eye scenes with known ground truth: the embedded default of ``make demo`` and of the tests.

A scene is a plate, a camera, true unknown poses and robot poses derived so that the chain holds exactly; the
marks are the projections of the plate points, plus Gaussian pixel noise if asked. All lengths are metres.

Geometry (as in reference/gtsam-notes.md, section 3): the camera sees the plate from 0.25-0.45 m, tilted up to
35 degrees off the plate normal, rolled up to +-90 degrees about its optical axis, aim point jittered by +-10 mm;
views in which any mark leaves the image (with a 10 px margin) are drawn again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graphcal.cameras import CameraModel, DivisionCamera
from graphcal.errors import InputError
from graphcal.pose import invert, rotation_about_axis
from graphcal.problem import HandEyeProblem, Observation, unknown_names

__all__ = [
    "SyntheticScene",
    "halcon_plate_points",
    "default_camera",
    "make_scene",
    "true_poses",
    "scene_from_robot_poses",
    "scara_robot_poses",
]


def halcon_plate_points(rows: int = 7, cols: int = 7, spacing: float = 0.0125) -> np.ndarray:
    """(rows*cols, 3) mark centres of a HALCON-style plate in its own frame, metres.

    Origin at the plate centre, x right, y down, z into the plate (z = 0 on the surface); marks row by row from
    the smallest y, x increasing within a row (the order of HALCON's ``caltab_points``).
    """
    xs = (np.arange(cols) - (cols - 1) / 2) * spacing
    ys = (np.arange(rows) - (rows - 1) / 2) * spacing
    return np.array([[x, y, 0.0] for y in ys for x in xs])


def default_camera() -> DivisionCamera:
    """A 1280 x 1024 area-scan division camera: 12 mm lens, 6 um pixels (f = 2000 px), kappa = -600 1/m^2."""
    return DivisionCamera(focus=0.012, kappa=-600.0, sx=6.0e-6, sy=6.0e-6, cx=641.3, cy=509.8, width=1280, height=1024)


def _transform(rotation: np.ndarray, translation) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = rotation
    h[:3, 3] = translation
    return h


def _rz(deg: float) -> np.ndarray:
    return rotation_about_axis([0.0, 0.0, 1.0], np.radians(deg))


def _rx(deg: float) -> np.ndarray:
    return rotation_about_axis([1.0, 0.0, 0.0], np.radians(deg))


def _ry(deg: float) -> np.ndarray:
    return rotation_about_axis([0.0, 1.0, 0.0], np.radians(deg))


def true_poses(setup: str) -> dict[str, np.ndarray]:
    """The default true unknowns of :func:`make_scene`, by name (metres).

    moving: the camera 83 mm in front of the flange, turned 92 degrees about the tool z axis; the plate on the
    table 0.55 m in front of the base, yawed 30 degrees, facing up (2 degrees off level). stationary: the camera
    0.9 m above the table looking down (4 degrees off vertical); the plate 80 mm in front of the flange, turned 15
    degrees.
    """
    x_name, z_name = unknown_names(setup)
    if setup == "moving":
        tool_H_cam = _transform(_rz(92.0) @ _rx(4.0), [0.031, -0.018, 0.083])
        base_H_cal = _transform(_rz(30.0) @ _rx(178.0) @ _ry(1.5), [0.55, 0.10, 0.02])
        return {x_name: invert(tool_H_cam), z_name: base_H_cal}
    base_H_cam = _transform(_rz(-75.0) @ _rx(176.0) @ _ry(2.0), [0.62, 0.05, 0.90])
    tool_H_cal = _transform(_rz(15.0) @ _rx(3.0), [0.012, -0.021, 0.080])
    return {x_name: invert(base_H_cam), z_name: tool_H_cal}


@dataclass(frozen=True)
class SyntheticScene:
    """A problem and the truth it was made from.

    Attributes
    ----------
    problem : HandEyeProblem
    truth : dict of str to (4, 4) float
        The true unknowns by name (``'cam_H_tool'``, ``'base_H_cal'`` or ``'cam_H_base'``, ``'tool_H_cal'``).
    cam_H_cal : (M, 4, 4) float
        The true plate pose in the camera frame for each image.
    pixel_noise : float
        Standard deviation of the Gaussian noise added to each mark coordinate, pixels.
    """

    problem: HandEyeProblem
    truth: dict
    cam_H_cal: np.ndarray
    pixel_noise: float


def make_scene(
    setup: str = "moving",
    *,
    camera: CameraModel | None = None,
    num_images: int = 20,
    points_cal: np.ndarray | None = None,
    pixel_noise: float = 0.2,
    truth: dict | None = None,
    distance: tuple[float, float] = (0.25, 0.45),
    max_tilt_deg: float = 35.0,
    seed: int = 0,
) -> SyntheticScene:
    """Make a synthetic scene with exact robot poses.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    camera : CameraModel, optional
        Default :func:`default_camera`.
    num_images : int
        Number of images (>= 3).
    points_cal : (N, 3) float, optional
        Plate points in the plate frame, metres; default the 7 x 7 HALCON plate at 12.5 mm.
    pixel_noise : float
        Gaussian noise per mark coordinate, pixels (>= 0).
    truth : dict, optional
        True unknowns by name; default :func:`true_poses`.
    distance : (float, float)
        Range of camera-to-plate distances, metres.
    max_tilt_deg : float
        Largest angle between the optical axis and the plate normal, degrees.
    seed : int
        Seed of the random generator (views and noise).
    """
    x_name, z_name = unknown_names(setup)
    if num_images < 3:
        raise InputError("num_images", f"must be >= 3, got {num_images}")
    if pixel_noise < 0 or not np.isfinite(pixel_noise):
        raise InputError("pixel_noise", f"must be a finite number >= 0, got {pixel_noise}")
    camera = default_camera() if camera is None else camera
    points = halcon_plate_points() if points_cal is None else np.asarray(points_cal, dtype=float)
    truth = true_poses(setup) if truth is None else {k: np.asarray(v, dtype=float) for k, v in truth.items()}
    if set(truth) != {x_name, z_name}:
        raise InputError("truth", f"must name {x_name!r} and {z_name!r}, got {sorted(truth)}")
    x_true, z_true = truth[x_name], truth[z_name]
    rng = np.random.default_rng(seed)
    centre = points.mean(axis=0)
    views, observations, robot = [], [], []
    attempts = 0
    while len(views) < num_images:
        attempts += 1
        if attempts > 200 * num_images:
            raise InputError("camera", "could not place the plate inside the image; check the camera and distance")
        cal_H_cam = _random_view(rng, centre, distance, max_tilt_deg)
        cam_H_cal = invert(cal_H_cam)
        p_cam = points @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3]
        if not camera.valid_mask(p_cam).all():
            continue
        uv = camera.project(p_cam)
        margin = 10.0
        if (
            (uv < margin).any()
            or (uv[:, 0] > camera.width - 1 - margin).any()
            or (uv[:, 1] > camera.height - 1 - margin).any()
        ):
            continue
        middle = invert(x_true) @ cam_H_cal @ invert(z_true)
        views.append(cam_H_cal)
        observations.append(Observation(points, uv + rng.normal(0.0, pixel_noise, uv.shape)))
        # The problem takes base_H_tool: the middle is tool_H_base for a moving camera, base_H_tool otherwise.
        robot.append(invert(middle) if setup == "moving" else middle)
    problem = HandEyeProblem(setup, camera, observations, np.array(robot))
    return SyntheticScene(problem, {x_name: x_true, z_name: z_true}, np.array(views), float(pixel_noise))


def _random_view(rng, centre, distance, max_tilt_deg) -> np.ndarray:
    """cal_H_cam of a camera looking at the plate (its z axis roughly along the plate's z, into the plate)."""
    dist = rng.uniform(*distance)
    tilt = np.radians(rng.uniform(0.0, max_tilt_deg))
    azimuth = rng.uniform(0.0, 2 * np.pi)
    roll = np.radians(rng.uniform(-90.0, 90.0))
    tilt_axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    rot = rotation_about_axis(tilt_axis, tilt) @ rotation_about_axis([0.0, 0.0, 1.0], roll)
    aim = centre + np.r_[rng.uniform(-0.01, 0.01, 2), 0.0]
    position = aim + rot @ np.array([0.0, 0.0, -dist])
    return _transform(rot, position)


def scene_from_robot_poses(
    setup: str,
    base_H_tool: np.ndarray,
    truth: dict,
    *,
    camera: CameraModel | None = None,
    points_cal: np.ndarray | None = None,
    pixel_noise: float = 0.2,
    seed: int = 0,
) -> SyntheticScene:
    """A scene whose robot poses are given (SCARA motion, pure translations, ...) instead of drawn from views.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    base_H_tool : (M, 4, 4) float
        Robot poses, metres.
    truth : dict
        The true unknowns by name (see :func:`true_poses`).
    camera, points_cal, pixel_noise, seed
        As in :func:`make_scene`. Every mark must project inside the image, else InputError names the image.
    """
    x_name, z_name = unknown_names(setup)
    camera = default_camera() if camera is None else camera
    points = halcon_plate_points() if points_cal is None else np.asarray(points_cal, dtype=float)
    x_true, z_true = np.asarray(truth[x_name], dtype=float), np.asarray(truth[z_name], dtype=float)
    rng = np.random.default_rng(seed)
    views, observations = [], []
    for i, robot in enumerate(np.asarray(base_H_tool, dtype=float)):
        middle = invert(robot) if setup == "moving" else robot
        cam_H_cal = x_true @ middle @ z_true
        p_cam = points @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3]
        if not camera.valid_mask(p_cam).all():
            raise InputError(f"base_H_tool[{i}]", "puts plate points behind the camera")
        uv = camera.project(p_cam)
        if (uv < 0).any() or (uv[:, 0] > camera.width - 1).any() or (uv[:, 1] > camera.height - 1).any():
            raise InputError(f"base_H_tool[{i}]", "puts plate points outside the image")
        views.append(cam_H_cal)
        observations.append(Observation(points, uv + rng.normal(0.0, pixel_noise, uv.shape)))
    problem = HandEyeProblem(setup, camera, observations, np.asarray(base_H_tool, dtype=float))
    return SyntheticScene(problem, {x_name: x_true, z_name: z_true}, np.array(views), float(pixel_noise))


def scara_robot_poses(
    num_images: int = 15, *, seed: int = 0, rotate: bool = True, centre=(0.55, 0.10, 0.35), spread: float = 0.03
) -> np.ndarray:
    """(M, 4, 4) poses of a SCARA-like robot: tool z pointing down, rotations about base z only, metres.

    ``rotate=False`` gives pure translations (the tool keeps one orientation).
    """
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(num_images):
        yaw = rng.uniform(-60.0, 60.0) if rotate else 0.0
        h = _transform(_rz(yaw) @ _rx(180.0), np.asarray(centre) + rng.uniform(-spread, spread, 3))
        poses.append(h)
    return np.array(poses)
