"""The chessboard's ambiguity: an image whose marks were detected in reversed order.

A chessboard detector (OpenCV's ``findChessboardCorners``) may list one image's corners from the other end: the
same pixels paired with the plate points in reverse. For a grid that is symmetric under the reversal (every
chessboard's inner corners) the image's own plate pose fit (PnP) then fits as well as ever, but the plate pose it
gives is the true one turned 180 deg about the plate's normal through the marks' centre: ``cam_H_cal @ T``, with
``T`` the turn (:func:`plate_turn`). Nothing in the image betrays it; the robot pose does: the chain of the other
images misses that image's plate pose by 180 deg, and meets it once turned back. The chain test
(:func:`graphcal.mistakes.diagnose`, its ``turns``) names it so, rather than blaming the robot pose.

Frames and units: ``points_cal`` (N, 3) in the plate frame, metres; the turn maps plate coordinates into plate
coordinates (4, 4).
"""

from __future__ import annotations

import numpy as np

__all__ = ["plate_turn", "plate_turns"]

# Marks off their best plane by more than this fraction of the plate's size: no plate normal to turn about.
_PLANAR = 1e-6


def plate_turn(points_cal) -> np.ndarray | None:
    """The 180 deg turn about the plate's normal through the marks' centroid, (4, 4) in the plate frame.

    ``points_cal`` (N, 3) float, metres. None when the marks are fewer than 3, collinear, not in one plane (a 3D
    target has no such ambiguity) or not a set the turn maps onto itself in reversed order. The turn is an
    involution: turning a turned pose gives it back.
    """
    points = np.asarray(points_cal, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3 or not np.all(np.isfinite(points)):
        return None
    centre = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - centre)
    if s[0] <= 0 or s[1] <= _PLANAR * s[0] or s[2] > _PLANAR * s[0]:
        return None
    normal = vt[2]
    turn = np.eye(4)
    turn[:3, :3] = 2.0 * np.outer(normal, normal) - np.eye(3)  # rotation by pi about the normal
    turn[:3, 3] = centre - turn[:3, :3] @ centre
    # Reversed corners are that turn only where it maps the k-th point onto the (N-1-k)-th (a full grid in row
    # order); a partial or asymmetric set of marks cannot be reversed so, and a bad pose there is a bad pose.
    size = float(np.ptp(points, axis=0).max())
    if not np.allclose(points @ turn[:3, :3].T + turn[:3, 3], points[::-1], rtol=0.0, atol=1e-9 * size):
        return None
    return turn


def plate_turns(problem) -> list:
    """Each image's :func:`plate_turn` (None for a measured plate pose or a target that has none)."""
    from graphcal.problem import Observation

    return [plate_turn(o.points_cal) if isinstance(o, Observation) else None for o in problem.observations]


def reversed_images(problem, poses, images) -> tuple:
    """The images among ``images`` whose corners look reversed against a calibration of the others: the chain
    ``poses[x] @ A_i @ poses[z]`` (``poses`` by the problem's unknown names, metres) misses the image's plate pose
    (PnP) grossly but meets it turned (:func:`plate_turn`) within the chain test's bad-pose bounds
    (:data:`graphcal.explanations.BAD_POSE_ROTATION`, :data:`~graphcal.explanations.BAD_POSE_TRANSLATION`)."""
    from graphcal.chain_fit import rotation_angle_of
    from graphcal.explanations import BAD_POSE_ROTATION, BAD_POSE_TRANSLATION
    from graphcal.initialize import plate_poses

    x_name, z_name = problem.unknown_names
    turns = plate_turns(problem)
    middles = problem.chain_middles
    found = []
    for i in images:
        if turns[i] is None:
            continue
        try:
            plate = plate_poses(problem, [i])[0]
        except Exception:  # noqa: BLE001 - an image without a plate pose is no reversed one
            continue
        chain = poses[x_name] @ middles[i] @ poses[z_name]

        def near(pose, chain=chain):
            rot = rotation_angle_of(pose[:3, :3].T @ chain[:3, :3])
            return rot < BAD_POSE_ROTATION and float(np.linalg.norm(chain[:3, 3] - pose[:3, 3])) < BAD_POSE_TRANSLATION

        if not near(plate) and near(plate @ turns[i]):
            found.append(int(i))
    return tuple(found)
