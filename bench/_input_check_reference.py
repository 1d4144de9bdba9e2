"""The input-pose check as it was before issue 14 (graphcal.input_check at commit 6d5a760): one pair at a time.

Kept for bench/input_check.py (the speed-up is measured against it in the same process) and for
tests/test_input_check.py (the vectorised check must find the same pairs and counts). Not part of graphcal; do not
change it: it is the reference.
"""

from __future__ import annotations

import math

import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError
from graphcal.pose import as_transforms

__all__ = ["input_pose_diagnostics", "screw_parameters"]

_K = 3.0
_MIN_FRACTION = 0.1


def screw_parameters(h: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Screw angle (rad, in [0, pi]), pitch (translation along the axis, length unit) and unit axis of a (4, 4)."""
    r, t = h[:3, :3], h[:3, 3]
    c = (np.trace(r) - 1.0) / 2.0
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = 0.5 * np.linalg.norm(w)
    theta = math.atan2(s, c)
    if s > 1e-9:
        axis = w / (2.0 * s)
    elif c > 0:
        axis = np.array([0.0, 0.0, 1.0])  # no rotation: any axis; the pitch is then |t| along t
        if np.linalg.norm(t) > 0:
            axis = t / np.linalg.norm(t)
    else:
        vals, vecs = np.linalg.eigh(r + r.T)
        axis = vecs[:, -1]
    return theta, float(axis @ t), axis


def input_pose_diagnostics(
    base_H_tool,
    cam_H_cal,
    rotation_tolerance: float = 0.05,
    translation_tolerance: float = 0.005,
    robot: str = "articulated",
    images=None,
) -> list[Diagnostic]:
    """What is inconsistent or badly distributed in the input poses, as diagnostics; empty when all is well.

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        Robot poses, the tool in the base frame (as the controller reports them), for both setups.
    cam_H_cal : (M, 4, 4) float
        Plate poses in the camera frame (from the marks, e.g. PnP).
    rotation_tolerance : float
        Expected rotation accuracy of the poses, radians (HALCON's typical 0.05).
    translation_tolerance : float
        Expected translation accuracy, in the poses' length unit (typical 0.005 m).
    robot : {'articulated', 'scara'}
        The kind of robot: a SCARA robot rotates about one axis only.
    images : sequence of int, optional
        The number of each pose's image (default 0 .. M-1), which the diagnostics' ``images`` refer to.

    Returns
    -------
    list of Diagnostic
        Codes 'input-pose-pair' (per inconsistent pair, images (i, j)), 'input-poses-not-rotated',
        'input-poses-few-rotated', 'input-robot-not-scara', 'input-robot-maybe-scara', 'input-poses-not-tilted',
        'input-poses-few-tilted'; all 'warning'.
    """
    robot_poses = as_transforms(base_H_tool, "base_H_tool")
    plates = as_transforms(cam_H_cal, "cam_H_cal")
    if len(robot_poses) != len(plates):
        raise InputError("cam_H_cal", f"has {len(plates)} poses but base_H_tool has {len(robot_poses)}")
    if len(robot_poses) < 2:
        raise InputError("base_H_tool", f"needs at least 2 poses, got {len(robot_poses)}")
    for name, value in (("rotation_tolerance", rotation_tolerance), ("translation_tolerance", translation_tolerance)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise InputError(name, f"must be a finite number >= 0, got {value!r}")
    if robot not in ("articulated", "scara"):
        raise InputError("robot", f"must be 'articulated' or 'scara', got {robot!r}")
    numbers = list(range(len(robot_poses))) if images is None else [int(i) for i in images]
    if len(numbers) != len(robot_poses):
        raise InputError("images", f"has {len(numbers)} numbers for {len(robot_poses)} poses")
    axes, inconsistent = _pair_motions(robot_poses, plates, rotation_tolerance, translation_tolerance)
    out = [
        Diagnostic(
            "input-pose-pair",
            "warning",
            "Inconsistent pose pair ({image[0]},{image[1]}): the robot moved by a different rotation or screw "
            "translation than the camera saw (differences {rotation_deg:.3g} deg, {translation:.3g} in length): "
            "check that robot pose and image {image[0]} and {image[1]} belong together and that the robot poses "
            "are base_H_tool.",
            images=(numbers[i], numbers[j]),
            parameters={"rotation_deg": dtheta, "translation": dd},
        )
        for i, j, dtheta, dd in inconsistent
    ]
    return out + _axis_diagnostics(axes, len(robot_poses), _K * rotation_tolerance, robot)


def _pair_motions(robot_poses, plates, rotation_tolerance, translation_tolerance):
    """The rotation axes of the robot's relative motions that rotate enough, and the inconsistent pairs."""
    m = len(robot_poses)
    axes = []
    inconsistent = []
    for i in range(m):
        for j in range(i + 1, m):
            a = np.linalg.solve(plates[i], plates[j])
            b = np.linalg.solve(robot_poses[i], robot_poses[j])
            theta_a, d_a, _ = screw_parameters(a)
            theta_b, d_b, axis_b = screw_parameters(b)
            theta_m = 0.5 * (theta_a + theta_b)
            d_m = 0.5 * (abs(d_a) + abs(d_b))
            tol_r = _K * 0.5 * math.sin(theta_m / 2.0) * rotation_tolerance
            tol_t = _K * math.sqrt(
                0.25 * math.sin(theta_m / 2.0) ** 2 * translation_tolerance**2
                + 0.0625 * d_m**2 * math.cos(theta_m / 2.0) ** 2 * rotation_tolerance**2
            )
            q0_a, q0_b = math.cos(theta_a / 2.0), math.cos(theta_b / 2.0)
            q4_a, q4_b = abs(0.5 * d_a * math.sin(theta_a / 2.0)), abs(0.5 * d_b * math.sin(theta_b / 2.0))
            if abs(q0_a - q0_b) > tol_r or abs(q4_a - q4_b) > tol_t:
                inconsistent.append((i, j, math.degrees(abs(theta_a - theta_b)), abs(abs(d_a) - abs(d_b))))
            if theta_b > _K * rotation_tolerance:
                axes.append(axis_b)
    return axes, inconsistent


def _axis_diagnostics(axes, m: int, min_angle: float, robot: str) -> list[Diagnostic]:
    """Whether the robot rotates enough (``min_angle``, rad), and about axes tilted enough against each other."""
    pairs = m * (m - 1) // 2
    limit = {"limit_deg": math.degrees(min_angle)}
    if len(axes) < 2:
        return [
            Diagnostic(
                "input-poses-not-rotated",
                "warning",
                "There are not enough rotated calibration poses available: rotate the tool by more than "
                "{limit_deg:.3g} deg between poses.",
                parameters=limit,
            )
        ]
    out = []
    if len(axes) < 4 or len(axes) < _MIN_FRACTION * pairs:
        out.append(
            Diagnostic(
                "input-poses-few-rotated",
                "warning",
                "Only few rotated robot poses: {rotated} of {pairs} pose pairs rotate by more than {limit_deg:.3g} "
                "deg; add poses with larger rotations.",
                parameters={"rotated": len(axes), "pairs": pairs, **limit},
            )
        )
    tilted = 0
    axis_pairs = 0
    for p in range(len(axes)):
        for q in range(p + 1, len(axes)):
            axis_pairs += 1
            if math.acos(min(1.0, abs(float(axes[p] @ axes[q])))) > min_angle:
                tilted += 1
    counts = {"tilted": tilted, "axis_pairs": axis_pairs, **limit}
    if robot == "scara" and tilted > 0:
        out.append(
            Diagnostic(
                "input-robot-not-scara",
                "warning",
                "The robot might be an articulated robot: its rotation axes are tilted against each other, which a "
                "SCARA robot cannot do; calibrate it as an articulated robot.",
                parameters=counts,
            )
        )
    elif robot == "articulated":
        if tilted == 0:
            out.append(
                Diagnostic(
                    "input-robot-maybe-scara",
                    "warning",
                    "The robot might be a SCARA robot: all rotations are about parallel axes, so one translation is "
                    "not observable; calibrate it as a SCARA robot or tilt the tool about other axes.",
                    parameters=counts,
                )
            )
        elif tilted < 3:
            out.append(
                Diagnostic(
                    "input-poses-not-tilted",
                    "warning",
                    "Not enough tilted robot poses: only {tilted} pairs of rotation axes differ by more than "
                    "{limit_deg:.3g} deg; rotate the tool about different axes.",
                    parameters=counts,
                )
            )
        elif tilted < _MIN_FRACTION * axis_pairs:
            out.append(
                Diagnostic(
                    "input-poses-few-tilted",
                    "warning",
                    "Only few tilted robot poses: {tilted} of {axis_pairs} pairs of rotation axes differ by more than "
                    "{limit_deg:.3g} deg; rotate the tool about more varied axes.",
                    parameters=counts,
                )
            )
    return out
