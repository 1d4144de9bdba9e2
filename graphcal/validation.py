"""Judge a calibration on its own data: leave-one-image-out prediction.

For each image ``k`` with marks: calibrate without it, predict its marks from its robot pose through the
calibrated chain ``X A_k Z``, and compare with the measured marks. The pixel RMS over all predicted marks needs no
reference result, and it punishes both over-fitting and model error (robot inaccuracy, wrong intrinsics). The same
protocol with OpenCV's closed form (``calibrateHandEye`` PARK on PnP plate poses, the plate pose as the chordal
mean of the per-image chain) gives the baseline most users have today.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from graphcal.errors import InputError
from graphcal.initialize import plate_poses, project_to_rotation
from graphcal.pose import invert
from graphcal.problem import HandEyeProblem

__all__ = ["LeaveOneOut", "leave_one_out", "opencv_park"]

METHODS = ("graphcal", "opencv-park")


@dataclass(frozen=True)
class LeaveOneOut:
    """Leave-one-image-out prediction errors.

    Attributes
    ----------
    method : str
    images : tuple of int
        The images predicted (those with marks).
    rms_per_image : (K,) float
        RMS distance between predicted and measured marks of each left-out image, pixels.
    rms : float
        RMS over all predicted marks, pixels.
    """

    method: str
    images: tuple
    rms_per_image: np.ndarray
    rms: float


def opencv_park(middles: np.ndarray, cam_H_cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X, Z of ``cam_H_cal_i = X A_i Z`` by OpenCV's calibrateHandEye (PARK) and a chordal-mean plate pose.

    OpenCV's "gripper2base" is ``inv(A_i)`` (moving camera: base_H_tool; stationary: tool_H_base) and its result
    "cam2gripper" is ``inv(X)``.
    """
    inv_a = np.array([invert(a) for a in middles])
    r, t = cv2.calibrateHandEye(
        [np.ascontiguousarray(h[:3, :3]) for h in inv_a],
        [np.ascontiguousarray(h[:3, 3:4]) for h in inv_a],
        [np.ascontiguousarray(c[:3, :3]) for c in cam_H_cal],
        [np.ascontiguousarray(c[:3, 3:4]) for c in cam_H_cal],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    x_inv = np.eye(4)
    x_inv[:3, :3] = project_to_rotation(r)
    x_inv[:3, 3] = np.ravel(t)
    zs = inv_a @ x_inv @ cam_H_cal
    z = np.eye(4)
    z[:3, :3] = project_to_rotation(zs[:, :3, :3].sum(axis=0))
    z[:3, 3] = zs[:, :3, 3].mean(axis=0)
    return invert(x_inv), z


def leave_one_out(problem: HandEyeProblem, method: str = "graphcal", **calibrate_options) -> LeaveOneOut:
    """Leave-one-image-out prediction RMS of ``problem``'s marks, pixels.

    Parameters
    ----------
    problem : HandEyeProblem
        Needs at least 4 images, and marks in the images to predict.
    method : {'graphcal', 'opencv-park'}
    **calibrate_options
        Passed to :func:`graphcal.calibrate` (graphcal method only), e.g. ``robust='huber'``,
        ``robot_noise=(rad, m)`` or ``refine_intrinsics=True`` (the left-out image is then predicted with the
        camera refined without it).
    """
    from graphcal.calibration import calibrate

    if method not in METHODS:
        raise InputError("method", f"must be one of {METHODS}, got {method!r}")
    if problem.num_images < 4:
        raise InputError("problem", f"leave-one-out needs at least 4 images, got {problem.num_images}")
    if not problem.mark_images:
        raise InputError("problem", "has no images with marks to predict")
    x_name, z_name = problem.unknown_names
    plates = plate_poses(problem) if method == "opencv-park" else None
    full = calibrate(problem, **calibrate_options) if method == "graphcal" else None
    per_image, sq_sum, count = [], 0.0, 0
    for k in problem.mark_images:
        others = [i for i in range(problem.num_images) if i != k]
        camera = problem.camera
        if method == "graphcal":
            start = {x_name: full.poses[x_name], z_name: full.poses[z_name]}
            result = calibrate(problem.subset(others), start=start, **calibrate_options)
            x, z = result.poses[x_name], result.poses[z_name]
            camera = result.camera  # refined, with refine_intrinsics
        else:
            x, z = opencv_park(problem.chain_middles[others], plates[others])
        obs = problem.observations[k]
        chain = x @ problem.chain_middles[k] @ z
        p_cam = obs.points_cal @ chain[:3, :3].T + chain[:3, 3]
        predicted = camera.project(p_cam, check=False)
        sq = np.sum((predicted - obs.pixels) ** 2, axis=1)
        per_image.append(math.sqrt(float(np.mean(sq))))
        sq_sum += float(np.sum(sq))
        count += len(sq)
    return LeaveOneOut(method, problem.mark_images, np.array(per_image), math.sqrt(sq_sum / count))
