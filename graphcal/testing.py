"""Helpers for tests of code that uses graphcal (graphcal's own tests use them): scenes for the cases that need a
particular motion or a particular fault, with their known truth.

Metres and radians; poses are (4, 4) arrays named by their frames. Every scene is a
:class:`graphcal.synthetic.SyntheticScene` (``problem``, ``truth``, ``cam_H_cal``).
"""

from __future__ import annotations

import numpy as np

from graphcal.pose import invert, rotation_about_axis
from graphcal.problem import HandEyeProblem
from graphcal.synthetic import SyntheticScene, scara_robot_poses, scene_from_robot_poses

__all__ = ["scara_scene", "with_image_replaced"]


def _pose(rotation: np.ndarray, translation) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = rotation
    h[:3, 3] = translation
    return h


def _rotation(axis: str, deg: float) -> np.ndarray:
    return rotation_about_axis({"x": [1.0, 0, 0], "z": [0, 0, 1.0]}[axis], np.radians(deg))


def scara_scene(setup: str = "moving", num_images: int = 15, rotate: bool = True, seed: int = 1) -> SyntheticScene:
    """A SCARA robot (every rotation about the base's z axis, or none with ``rotate=False``) with known truth.

    Moving camera: the camera 0.1 m in front of the flange, the plate on the table 0.55 m from the base; stationary:
    the camera 0.8 m above the table looking down, the plate under the flange facing it. 0.2 px mark noise.
    """
    if setup == "moving":
        truth = {
            "cam_H_tool": invert(_pose(_rotation("z", 10.0), [0.005, -0.004, 0.10])),
            "base_H_cal": _pose(_rotation("z", 30.0) @ _rotation("x", 180.0), [0.55, 0.10, 0.0]),
        }
        poses = scara_robot_poses(num_images, seed=seed, centre=(0.55, 0.10, 0.45), spread=0.02, rotate=rotate)
    else:
        truth = {
            "cam_H_base": invert(_pose(_rotation("z", 5.0) @ _rotation("x", 180.0), [0.55, 0.10, 0.80])),
            "tool_H_cal": _pose(_rotation("z", 20.0), [0.004, -0.006, 0.05]),
        }
        poses = scara_robot_poses(num_images, seed=seed, centre=(0.55, 0.10, 0.35), spread=0.03, rotate=rotate)
        poses[:, :3, :3] = poses[:, :3, :3] @ _rotation("x", 180.0)  # tool z up: the plate faces the camera
    return scene_from_robot_poses(setup, poses, truth, pixel_noise=0.2, seed=seed)


def with_image_replaced(problem: HandEyeProblem, image: int, source: int) -> HandEyeProblem:
    """The problem with image ``image``'s observation replaced by a copy of image ``source``'s (the robot poses
    and image names unchanged): an image that no longer matches its robot pose."""
    observations = list(problem.observations)
    observations[image] = problem.observations[source]
    return HandEyeProblem(problem.setup, problem.camera, observations, problem.base_H_tool, problem.image_names)
