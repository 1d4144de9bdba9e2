"""Whether the robot rotates enough, about axes tilted enough against each other: the rotation-axis part of HALCON's
input-pose check (``check_hand_eye_calibration_input_poses``, halcon-conventions.md, section 5.4).

The axes are those of the robot motions between pose pairs (:mod:`graphcal.input_check` computes them) that
rotate by more than the check's smallest angle. Too few of them, or too few pairs of them tilted against each other,
leave a translation unobservable (a SCARA robot's, whose axes are all parallel); a robot declared SCARA whose axes
tilt is an articulated one. The tilt count is one matrix product per block of axes.

Frames and units: unit axes (N, 3) in the robot base frame; angles in radians, degrees in the messages.
"""

from __future__ import annotations

import math

import numpy as np

from graphcal.diagnostics import Diagnostic

__all__ = ["MIN_FRACTION", "AXIS_LIMIT", "tilted_pairs", "axis_diagnostics"]

#: The share of the pose pairs that must rotate, and of the axis pairs that must be tilted (a tenth).
MIN_FRACTION = 0.1
#: More kept rotation axes are thinned evenly for the tilt count (its cost grows as their square).
AXIS_LIMIT = 4000
_AXIS_BLOCK = 1024


def tilted_pairs(axes: np.ndarray, min_angle: float) -> tuple[int, int]:
    """How many pairs of ``axes`` (N, 3) are more than ``min_angle`` (rad) apart (sign-insensitive), of how many.

    Axes beyond :data:`AXIS_LIMIT` are thinned evenly first (the counts are then of the kept axes).
    """
    if len(axes) > AXIS_LIMIT:
        axes = axes[np.linspace(0, len(axes) - 1, AXIS_LIMIT).round().astype(int)]
    n = len(axes)
    tilted = 0
    # arccos(|a . b|) > min_angle  <=>  |a . b| < cos(min_angle), as |a . b| <= 1 (rounding aside).
    limit = math.cos(min_angle) if min_angle < math.pi / 2 else 0.0
    for start in range(0, n, _AXIS_BLOCK):
        block = axes[start : start + _AXIS_BLOCK]
        below = np.abs(block @ axes[start + 1 :].T) < limit
        # Row r of the block pairs with axes start + r + 1 on, i.e. columns >= r of axes[start + 1:].
        upper = np.arange(below.shape[1])[None, :] >= np.arange(len(block))[:, None]
        tilted += int(np.count_nonzero(below & upper))
    return tilted, n * (n - 1) // 2


def axis_diagnostics(axes, pairs: int, min_angle: float, robot: str) -> list[Diagnostic]:
    """Whether the robot rotates enough (``min_angle``, rad), and about axes tilted enough against each other
    (``axes`` of the rotated ones among ``pairs`` pose pairs compared)."""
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
    if len(axes) < 4 or len(axes) < MIN_FRACTION * pairs:
        out.append(
            Diagnostic(
                "input-poses-few-rotated",
                "warning",
                "Only few rotated robot poses: {rotated} of {pairs} pose pairs rotate by more than {limit_deg:.3g} "
                "deg, and the check wants at least 4 such pairs and a tenth of all; "
                + (
                    "add more robot poses, each rotated by more than {limit_deg:.3g} deg against the others."
                    if len(axes) == pairs
                    else "add poses with larger rotations."
                ),
                parameters={"rotated": len(axes), "pairs": pairs, **limit},
            )
        )
    tilted, axis_pairs = tilted_pairs(axes, min_angle)
    counts = {"tilted": tilted, "axis_pairs": axis_pairs, **limit}
    if robot == "scara" and tilted > 0:
        out.append(
            Diagnostic(
                "input-robot-not-scara",
                "warning",
                "The robot might be an articulated robot: its rotation axes are tilted against each other (by more "
                "than {limit_deg:.3g} deg), which a SCARA robot cannot do; calibrate it as an articulated robot.",
                parameters=counts,
            )
        )
    elif robot == "articulated":
        if tilted == 0:
            out.append(
                Diagnostic(
                    "input-robot-maybe-scara",
                    "warning",
                    "The robot might be a SCARA robot: all rotations are about parallel axes (within {limit_deg:.3g}"
                    " deg), so one translation is not observable; calibrate it as a SCARA robot or tilt the tool "
                    "about other axes.",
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
        elif tilted < MIN_FRACTION * axis_pairs:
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
