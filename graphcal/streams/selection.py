"""Which camera samples the robot stream can be trusted at: inside it, no gap, slow and smooth enough.

A camera sample stamped ``t`` (camera clock) needs the robot pose at ``t - d`` (robot clock), interpolated between
two robot samples ``dt`` apart (:mod:`graphcal.streams.stream`). That pose is wrong by about

* ``a dt^2 / 8`` where the robot accelerates by ``a`` (the geodesic between samples cuts the curve's corner);
* ``v * (time-stamp error)`` where it moves at speed ``v``; the stamp errors are unknown, so the speeds are capped;
* anything, across a gap in the robot stream.

A camera sample whose own pose jumps away from its neighbours' (:mod:`graphcal.streams.screening`) is left out too.

Samples that fail a test are left out, with the first reason that applies (counted per reason).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from graphcal.errors import InputError
from graphcal.streams.screening import jump_samples
from graphcal.streams.stream import PoseStream

__all__ = ["SelectionLimits", "Selection", "select_samples", "REASONS"]

#: The reasons a camera sample is left out, in the order they are tested.
REASONS = {
    "jump": "its pose jumps away from its neighbours' (a gross pose: a poor detection or another frame's stamp)",
    "outside": "outside the robot stream (no robot sample on both sides)",
    "gap": "in a gap of the robot stream",
    "fast": "the robot moves faster than the speed limits",
    "accelerating": "the robot accelerates so much that interpolation errs by more than the limits",
}


@dataclass(frozen=True)
class SelectionLimits:
    """The limits of :func:`select_samples` (radians, metres, seconds).

    Parameters
    ----------
    max_gap : float
        A robot segment longer than ``max_gap`` times the stream's median period is a gap.
    max_rotation_speed : float
        rad/s (default 60 deg/s).
    max_translation_speed : float
        m/s.
    max_rotation_error : float
        The largest interpolation error ``a dt^2 / 8`` allowed in rotation, rad (default 0.02 deg).
    max_translation_error : float
        The same in translation, m (default 0.1 mm).
    """

    max_gap: float = 2.5
    max_rotation_speed: float = np.radians(60.0)
    max_translation_speed: float = 0.5
    max_rotation_error: float = np.radians(0.02)
    max_translation_error: float = 1e-4

    def __post_init__(self) -> None:
        for name in (
            "max_gap",
            "max_rotation_speed",
            "max_translation_speed",
            "max_rotation_error",
            "max_translation_error",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InputError(name, f"must be a finite number > 0, got {value!r}")
        if self.max_gap < 1:
            raise InputError("max_gap", f"is a multiple of the robot stream's median period, >= 1, got {self.max_gap}")


@dataclass(frozen=True)
class Selection:
    """Which camera samples are used.

    Attributes
    ----------
    used : (K,) int
        Indices into the target stream of the samples used, increasing.
    reasons : list of str or None
        Per target-stream sample, the key of :data:`REASONS` it was left out for, or None if used.
    """

    used: np.ndarray
    reasons: list

    def counts(self) -> dict:
        """{'used': n, reason: n, ...} (only the reasons that occurred)."""
        c = Counter(r for r in self.reasons if r is not None)
        return {"used": int(len(self.used)), **{k: int(c[k]) for k in REASONS if c[k]}}

    def describe(self) -> str:
        """'1650 of 1703 camera samples used (40 in a gap of the robot stream, ...)'."""
        counts = self.counts()
        left = [f"{counts[k]} {REASONS[k]}" for k in REASONS if k in counts]
        text = f"{counts['used']} of {len(self.reasons)} camera samples used"
        return text + (f" (left out: {'; '.join(left)})" if left else "")


def _accelerations(robot: PoseStream) -> tuple[np.ndarray, np.ndarray]:
    """(N-1,) per robot segment, the largest rotation (rad/s^2) and translation (m/s^2) acceleration between it and
    its neighbours (body velocities differenced)."""
    mid, vel = robot.body_velocities()
    if len(mid) < 2:
        return np.zeros(len(mid)), np.zeros(len(mid))
    acc = np.diff(vel, axis=0) / np.diff(mid)[:, None]
    rot, trans = np.linalg.norm(acc[:, :3], axis=1), np.linalg.norm(acc[:, 3:], axis=1)
    pad = np.zeros(1)
    # Segment k touches the changes k-1 -> k and k -> k+1.
    rot = np.maximum(np.concatenate([pad, rot]), np.concatenate([rot, pad]))
    trans = np.maximum(np.concatenate([pad, trans]), np.concatenate([trans, pad]))
    return rot, trans


def select_samples(
    robot: PoseStream, target: PoseStream, offset: float, limits: SelectionLimits, jumps=None
) -> Selection:
    """The target-stream samples at which ``robot`` can be interpolated well at ``offset``, less those whose poses
    jump away from their neighbours' (``jump``).

    Parameters
    ----------
    robot : PoseStream
        ``base_H_tool`` on the robot clock.
    target : PoseStream
        The camera samples (camera clock).
    offset : float
        Camera clock minus robot clock, s.
    limits : SelectionLimits
    jumps : (J,) int, optional
        The target samples that jump (:func:`graphcal.streams.screening.jump_samples`, computed when not given).
    """
    jumped = set((jump_samples(target) if jumps is None else np.asarray(jumps, dtype=int)).tolist())
    dt = np.diff(robot.times)
    period = float(np.median(dt))
    _, vel = robot.body_velocities()
    rot_acc, trans_acc = _accelerations(robot)
    tau = target.times - offset
    # One robot period of margin at both ends: the refined offset moves the samples by a little.
    inside = (tau >= robot.times[0] + period) & (tau <= robot.times[-1] - period)
    reasons: list = []
    for j, t in enumerate(tau):
        if j in jumped:
            reasons.append("jump")
            continue
        if not inside[j]:
            reasons.append("outside")
            continue
        k = robot.segment(t)
        # The neighbouring segments too: the refined offset may move the sample into them.
        near = slice(max(k - 1, 0), min(k + 2, len(dt)))
        if np.max(dt[near]) > limits.max_gap * period:
            reasons.append("gap")
        elif (
            np.linalg.norm(vel[k, :3]) > limits.max_rotation_speed
            or np.linalg.norm(vel[k, 3:]) > limits.max_translation_speed
        ):
            reasons.append("fast")
        elif (
            rot_acc[k] * dt[k] ** 2 / 8 > limits.max_rotation_error
            or trans_acc[k] * dt[k] ** 2 / 8 > limits.max_translation_error
        ):
            reasons.append("accelerating")
        else:
            reasons.append(None)
    used = np.array([j for j, r in enumerate(reasons) if r is None], dtype=int)
    return Selection(used, reasons)
