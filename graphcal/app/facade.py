"""The same marks through HALCON's operator (:func:`graphcal.halcon.hand_eye_calibration`), for the demos.

Both demos (``graphcal demo`` and :func:`graphcal.demo.run_demo`) compare the Pythonic result with what the
HALCON facade computes from the same marks and the same start values.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from graphcal import halcon
from graphcal.pose import matrix_to_halcon_pose, rotation_angle

__all__ = ["halcon_facade", "facade_poses", "facade_check"]


def halcon_facade(problem, start: Mapping[str, np.ndarray]) -> tuple[list, list, list]:
    """HALCON's ``hand_eye_calibration(..., 'CountIterations', 15)`` on a problem's marks.

    Parameters
    ----------
    problem : graphcal.HandEyeProblem
        Marks only (no pose observations), metres.
    start : dict
        Start values of both unknowns by name, (4, 4) metres (a result's ``start``).

    Returns
    -------
    (BaseFinalPose, CamFinalPose, NumErrors)
        HALCON's outputs: two 7-value poses (metres, degrees, type code) and the 3D errors per iteration, metres.
    """
    x_name, z_name = problem.unknown_names
    obs = problem.observations
    pts = np.concatenate([o.points_cal for o in obs])
    pix = np.concatenate([o.pixels for o in obs])
    rel = [v for m in problem.chain_middles for v in matrix_to_halcon_pose(m, 0)]
    return halcon.hand_eye_calibration(
        list(pts[:, 0]),
        list(pts[:, 1]),
        list(pts[:, 2]),
        list(pix[:, 1]),
        list(pix[:, 0]),
        [o.num_points for o in obs],
        rel,
        matrix_to_halcon_pose(start[z_name], 0),
        matrix_to_halcon_pose(start[x_name], 0),
        problem.camera.to_halcon("legacy"),
        "all",
        "CountIterations",
        15,
        0.0005,
    )


def facade_poses(problem, base_pose, cam_pose) -> dict:
    """The facade's two output poses as (4, 4) matrices (metres) by the problem's unknown names."""
    x_name, z_name = problem.unknown_names
    return {
        name: np.vstack([np.reshape(halcon.pose_to_hom_mat3d(pose), (3, 4)), [0, 0, 0, 1]])
        for name, pose in ((x_name, cam_pose), (z_name, base_pose))
    }


def facade_check(problem, result) -> dict:
    """The facade from the result's start values, and how far its poses are from the result's.

    Returns
    -------
    dict
        ``BaseFinalPose``, ``CamFinalPose``, ``NumErrors`` (HALCON's outputs) and per unknown
        ``<name>_difference``: ``rotation_deg`` and ``translation`` (metres).
    """
    base_pose, cam_pose, num_errors = halcon_facade(problem, result.start)
    out = {"BaseFinalPose": base_pose, "CamFinalPose": cam_pose, "NumErrors": list(num_errors)}
    for name, h in facade_poses(problem, base_pose, cam_pose).items():
        out[f"{name}_difference"] = {
            "rotation_deg": float(np.degrees(rotation_angle(h[:3, :3], result.poses[name][:3, :3]))),
            "translation": float(np.linalg.norm(h[:3, 3] - result.poses[name][:3, 3])),
        }
    return out
