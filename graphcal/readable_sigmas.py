"""Sigmas people can read: each calibrated pose's uncertainty as a rotation about its own axes and a translation.

The covariance's HALCON parameters give each pose's uncertainty as standard deviations of ``tx, ty, tz`` and of
three Euler angles. Near gimbal lock (the middle angle ``ry`` at +-90 deg) the Euler angles' sigmas blow up while
the pose itself is as well determined as anywhere else: the Franka eye-to-hand set shows ``tool_H_cal`` rx and rz
"+- 40 deg" where the rotation is known to 1.8 deg. This module reads the same uncertainty from the tangent
covariance instead, where it has no singularity:

- **rotation about the pose's own x, y, z axes** (deg): the standard deviations of the rotation vector ``w`` of the
  right perturbation ``parent_H_pose = parent_H_pose_hat Exp([w, v])``, i.e. a small rotation of the pose about
  the axes of its own frame (the frame the pose maps from: the plate's for ``base_H_cal``, the tool's for
  ``cam_H_tool``);
- **total rotation** (deg): ``sqrt(trace Cov(w))``, the RMS angle of that rotation;
- **translation along the parent frame's x, y, z axes** (mm): the standard deviations of the pose's translation
  ``t`` (the pose's origin in its parent frame, what HALCON's ``tx, ty, tz`` are). To first order ``dt = R v``,
  so ``Cov(t) = R Cov(v) R^T`` with ``R`` the pose's rotation (``v``, the tangent translation, is in the pose's
  own frame);
- **total translation** (mm): ``sqrt(trace Cov(t))``, the RMS displacement of the origin (any frame);
- **whether the Euler-angle sigmas mean anything** (:func:`euler_reliability`, rule in docs/quality.md "Reading
  the sigmas").

Inside graphcal everything is metres and radians; the values here are in mm and degrees because people read them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from graphcal.errors import InputError
from graphcal.pose import PoseType, matrix_to_pose_params, rotation_angle

__all__ = [
    "GIMBAL_MARGIN_DEG",
    "EULER_SIGMA_RATIO",
    "ReadableSigmas",
    "pose_sigmas",
    "euler_reliability",
    "readable_sigmas",
]

#: An Euler type's sigmas are unreliable when its middle angle ry is within this many degrees of +-90 deg.
GIMBAL_MARGIN_DEG = 10.0
#: ... or when one of its three angle sigmas exceeds this many times the total rotation sigma. Away from gimbal
#: lock an Euler-angle sigma is at most about the total (the angles' Jacobian is near orthogonal); beyond 3 times,
#: the linearised Euler sigma no longer describes the spread of the angles.
EULER_SIGMA_RATIO = 3.0


@dataclass(frozen=True)
class ReadableSigmas:
    """One pose's uncertainty in the terms people read (one standard deviation).

    Attributes
    ----------
    name : str
        The pose (``'cam_H_tool'``, ``'base_H_cal'``, ``'cam_H_base'``, ``'tool_H_cal'``).
    rotation_deg : (3,) tuple of float
        Rotation about the pose's own x, y, z axes, degrees.
    rotation_total_deg : float
        ``sqrt`` of the trace of the rotation covariance: the RMS rotation angle, degrees.
    translation_mm : (3,) tuple of float
        Translation of the pose's origin along the parent frame's x, y, z axes (comparable with ``tx, ty, tz``), mm.
    translation_total_mm : float
        ``sqrt`` of the trace of the translation covariance: the RMS displacement of the origin, mm.
    euler_reliable : bool
        False when the pose's three rotation-parameter sigmas (Euler angles, or Rodriguez components) are
        not meaningful: near gimbal lock, see :func:`euler_reliability`.
    euler_note : str
        Why they are not ('' when they are).
    """

    name: str
    rotation_deg: tuple
    rotation_total_deg: float
    translation_mm: tuple
    translation_total_mm: float
    euler_reliable: bool = True
    euler_note: str = ""

    @property
    def frames(self) -> tuple[str, str]:
        """(parent, own) frame of the pose, from its name ``parent_H_own``: ``('cam', 'tool')`` for
        ``cam_H_tool``; ``('parent', 'own')`` for a name without ``_H_``."""
        parent, sep, own = self.name.partition("_H_")
        return (parent, own) if sep and parent and own else ("parent", "own")

    def as_dict(self) -> dict:
        """The JSON record (``result.json`` and ``calibrate --json``): mm and degrees as the keys say."""
        return {
            "rotation_deg": [float(v) for v in self.rotation_deg],
            "rotation_total_deg": float(self.rotation_total_deg),
            "translation_mm": [float(v) for v in self.translation_mm],
            "translation_total_mm": float(self.translation_total_mm),
            "euler_reliable": bool(self.euler_reliable),
            "euler_note": self.euler_note,
        }


def _block(tangent, name: str) -> np.ndarray:
    cov = np.asarray(tangent, dtype=float)
    if cov.shape != (6, 6):
        raise InputError(name, f"must be a 6 x 6 tangent covariance [rot (3), trans (3)], got shape {cov.shape}")
    if not np.all(np.isfinite(cov)):
        raise InputError(name, "holds NaN or infinite values")
    return 0.5 * (cov + cov.T)


def _rotation(parent_H_pose, name: str) -> np.ndarray:
    h = np.asarray(parent_H_pose, dtype=float)
    if h.shape != (4, 4) or not np.all(np.isfinite(h)):
        raise InputError(name, f"must be a finite 4 x 4 transform, got shape {h.shape}")
    return h[:3, :3]


def pose_sigmas(tangent, parent_H_pose) -> tuple[np.ndarray, float, np.ndarray, float]:
    """One pose's sigmas from its 6 x 6 block of the tangent covariance.

    Parameters
    ----------
    tangent : (6, 6) float
        Covariance of gtsam's right perturbation ``[w (3), v (3)]`` of the pose,
        ``parent_H_pose = parent_H_pose_hat Exp([w, v])``: ``w`` the rotation vector about the pose's own axes
        (rad), ``v`` the translation in the pose's own frame (metres).
    parent_H_pose : (4, 4) float
        The estimated pose (metres); its rotation ``R`` turns ``v`` into the parent frame.

    Returns
    -------
    rotation_deg : (3,) float
        Standard deviations of ``w``: rotation about the pose's own x, y, z axes, degrees.
    rotation_total_deg : float
        ``sqrt(trace Cov(w))``, degrees.
    translation_mm : (3,) float
        Standard deviations of the translation along the parent's axes, ``sqrt(diag(R Cov(v) R^T))``, mm.
    translation_total_mm : float
        ``sqrt(trace Cov(v))`` (the same in either frame), mm.

    Raises
    ------
    InputError
        A block that is not 6 x 6 and finite, or a pose that is not a finite 4 x 4 array.
    """
    cov = _block(tangent, "tangent")
    rot = _rotation(parent_H_pose, "parent_H_pose")
    rot_cov = cov[:3, :3]
    trans_parent = rot @ cov[3:, 3:] @ rot.T
    rotation_deg = np.degrees(np.sqrt(np.clip(np.diag(rot_cov), 0.0, None)))
    rotation_total_deg = math.degrees(math.sqrt(max(float(np.trace(rot_cov)), 0.0)))
    translation_mm = 1000.0 * np.sqrt(np.clip(np.diag(trans_parent), 0.0, None))
    translation_total_mm = 1000.0 * math.sqrt(max(float(np.trace(cov[3:, 3:])), 0.0))
    return rotation_deg, rotation_total_deg, translation_mm, translation_total_mm


def euler_reliability(parent_H_pose, euler_sigmas_deg, rotation_total_deg: float, pose_type=0) -> tuple[bool, str]:
    """Whether a pose's Euler-angle sigmas describe its uncertainty, and why not.

    The rule (docs/quality.md, "Reading the sigmas"): for an Euler pose type (``gba`` or ``abg``), the sigmas are
    unreliable when the middle angle ``ry`` is within :data:`GIMBAL_MARGIN_DEG` (10 deg) of +-90 deg (gimbal
    lock: ``rx`` and ``rz`` turn about nearly the same axis), or when one of the three angle sigmas is more than
    :data:`EULER_SIGMA_RATIO` (3) times the total rotation sigma (the linearisation has failed although ``ry``
    is farther from the lock). For a Rodriguez type (the values are Gibbs components ``tan(theta/2) n``, not
    angles), they are unreliable when the rotation angle is within the same margin of 180 deg, where the Gibbs
    vector diverges.

    Parameters
    ----------
    parent_H_pose : (4, 4) float
        The estimated pose (metres).
    euler_sigmas_deg : (3,) float
        Standard deviations of the pose type's three rotation parameters (degrees; unitless for Rodriguez types,
        then unused).
    rotation_total_deg : float
        The total rotation sigma (:func:`pose_sigmas`), degrees.
    pose_type : int or graphcal.pose.PoseType
        The HALCON pose type the Euler sigmas are of (default 0: ``R = Rx(rx) Ry(ry) Rz(rz)``).

    Returns
    -------
    reliable : bool
    note : str
        Why not, in words (e.g. ``'near gimbal lock: ry is 1.7 deg from +90 deg'``); '' when reliable.
    """
    rot = _rotation(parent_H_pose, "parent_H_pose")
    pt = pose_type if isinstance(pose_type, PoseType) else PoseType.from_code(pose_type, "pose_type")
    if pt.order_of_rotation == "rodriguez":
        angle = math.degrees(rotation_angle(rot, np.eye(3)))
        if angle > 180.0 - GIMBAL_MARGIN_DEG:
            return False, f"rotation of {angle:.1f} deg, near 180 deg where the Rodriguez vector diverges"
        return True, ""
    h = np.eye(4)
    h[:3, :3] = rot
    middle = float(matrix_to_pose_params(h, pt)[4])  # wrapped to [0, 360)
    middle = (middle + 180.0) % 360.0 - 180.0  # in [-180, 180)
    lock = 90.0 if middle >= 0.0 else -90.0
    where = f"ry is {abs(abs(middle) - 90.0):.1f} deg from {lock:+.0f} deg"
    if abs(math.cos(math.radians(middle))) < math.sin(math.radians(GIMBAL_MARGIN_DEG)):
        return False, f"near gimbal lock: {where}"
    sigmas = np.asarray(euler_sigmas_deg, dtype=float)
    if sigmas.shape != (3,) or not np.all(np.isfinite(sigmas)):
        raise InputError("euler_sigmas_deg", f"must be 3 finite numbers, got {euler_sigmas_deg!r}")
    worst = float(sigmas.max())
    if rotation_total_deg > 0.0 and worst > EULER_SIGMA_RATIO * rotation_total_deg:
        return False, (
            f"an Euler-angle sigma ({worst:.2g} deg) is {worst / rotation_total_deg:.1f} times the rotation "
            f"sigma ({rotation_total_deg:.2g} deg), too close to gimbal lock: {where}"
        )
    return True, ""


def readable_sigmas(covariance, poses: Mapping) -> dict[str, ReadableSigmas]:
    """Both calibrated poses' :class:`ReadableSigmas`, from a result's covariance.

    Parameters
    ----------
    covariance : graphcal.quality.Covariance
        ``tangent`` (12 x 12 or larger: the plate pose's ``[rot (3), trans (3)]``, then the camera pose's; rad and
        metres, body frame), ``standard_deviations`` (of the pose parameters, degrees for the Euler angles),
        ``names`` and ``pose_types`` (plate first).
    poses : dict of str to (4, 4) float
        The calibrated poses by name (``Result.poses``, metres).

    Returns
    -------
    dict of str to ReadableSigmas
        By pose name, plate pose first (the covariance's order).

    Raises
    ------
    InputError
        A tangent smaller than 12 x 12, or a covariance pose missing from ``poses``.
    """
    tangent = np.asarray(covariance.tangent, dtype=float)
    if tangent.ndim != 2 or tangent.shape[0] < 12 or tangent.shape[1] < 12:
        raise InputError("covariance.tangent", f"must be at least 12 x 12, got shape {tangent.shape}")
    sd = np.asarray(covariance.standard_deviations, dtype=float)
    out = {}
    for block, name in enumerate(covariance.names):
        if name not in poses:
            raise InputError("poses", f"has no pose {name!r} (the covariance's pose {block})")
        rows = slice(6 * block, 6 * block + 6)
        rot_deg, rot_total, trans_mm, trans_total = pose_sigmas(tangent[rows, rows], poses[name])
        # The translations along the parent's axes are the pose's tx, ty, tz: a held one's sigma is exactly 0
        # (its rotated tangent leaves a rounding residue of 1e-17 of the others' variances).
        trans_mm = np.where(sd[6 * block : 6 * block + 3] == 0.0, 0.0, trans_mm)
        reliable, note = euler_reliability(
            poses[name], sd[6 * block + 3 : 6 * block + 6], rot_total, covariance.pose_types[block]
        )
        out[name] = ReadableSigmas(
            name=name,
            rotation_deg=tuple(float(v) for v in rot_deg),
            rotation_total_deg=rot_total,
            translation_mm=tuple(float(v) for v in trans_mm),
            translation_total_mm=trans_total,
            euler_reliable=reliable,
            euler_note=note,
        )
    return out
