"""The sandwich covariance of the exact-robot estimate under the error budget (:mod:`graphcal.budget`).

``H^-1 (s_px^2 H_marks + H_other + S) H^-1`` with ``S = sum_g L_g^T D L_g`` over the robot poses, ``L_g`` the
levers of a pose's images summed (``L_i = M_i^T J_C,i^T J_theta,i``, ``M_i`` the image's map of a robot-pose
error), ``D = diag(rot_var I3, trans_var I3)``. The products the error sizes only scale are formed once per fit
(:class:`SandwichParts`); the bread and meat of any budget are then sums of them. Units: whitened (the residuals
over the solve's pixel sigma), the variances in rad^2 and length unit^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graphcal import _linalg

__all__ = [
    "sandwich",
    "marks_gram",
    "SandwichParts",
    "sandwich_parts",
    "sandwich_of_normals",
    "budget_covariance",
    "covariance_of_sandwich",
]


def sandwich(
    pose: np.ndarray,
    params: np.ndarray,
    robot_map: np.ndarray,
    rot_var: float,
    trans_var: float,
    pixel_var: float,
    other_info: np.ndarray | None = None,
    pose_group: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The objective's Hessian ``H`` and the covariance of its gradient under the budget (the sandwich's bread
    and meat), over the free variables (n, n) each.

    Parameters
    ----------
    pose, params : (M, R, 6) and (M, R, n) float
        The images' compressed Jacobians (:meth:`graphcal.engine.chain_batch.ChainBatch.compressed_systems`).
    robot_map : (M, 6, 6) float
        Per image, d C_i (camera frame) / d robot-pose error (tool frame).
    rot_var, trans_var : float
        The robot-pose error's variances (rad^2, length unit^2).
    pixel_var : float
        The per-mark variance, whitened units.
    other_info : (n, n) float, optional
        The information of the other measurements at their own (estimated or given) scale: pose observations,
        priors.
    pose_group : (M,) int, optional
        Per image, the label of its robot pose (:func:`graphcal.repeats.pose_labels`): images that repeat a pose
        share its error, their levers add before the square. (Copies of one image are left out before the fit:
        :func:`graphcal.calibration.calibrate` uses each once.)
    """
    parts = sandwich_parts(pose.transpose(0, 2, 1) @ params, marks_gram(params), robot_map, pose_group)
    return parts.sandwich(rot_var, trans_var, pixel_var, other_info)


def marks_gram(params: np.ndarray) -> np.ndarray:
    """``sum_i params_i^T params_i`` (n, n) of the images' compressed Jacobians (M, R, n): one product over the
    stacked rows."""
    flat = params.reshape(-1, params.shape[2])
    return flat.T @ flat


@dataclass(frozen=True)
class SandwichParts:
    """The products of a fit's sandwich that the error sizes only scale: formed once per fit, then the bread and
    meat of any budget are sums of them (:meth:`sandwich`).

    Attributes
    ----------
    h_marks : (n, n) float
        The marks' information ``sum_i J_theta,i^T J_theta,i``.
    rot, trans : (n, n) float
        ``sum_g L_g^T E L_g`` over the robot poses, ``L_g`` the levers of a pose's images summed (``L_i = M_i^T
        J_C,i^T J_theta,i``), ``E`` the selector of the rotation (translation) rows: ``S = rot_var rot + trans_var
        trans``.
    """

    h_marks: np.ndarray
    rot: np.ndarray
    trans: np.ndarray

    def sandwich(self, rot_var: float, trans_var: float, pixel_var: float,
                 other_info: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """(H, meat) as :func:`sandwich`'s."""
        other = 0.0 if other_info is None else other_info
        meat = pixel_var * self.h_marks + other
        if rot_var:
            meat = meat + rot_var * self.rot
        if trans_var:
            meat = meat + trans_var * self.trans
        return self.h_marks + other, meat


def sandwich_parts(cross: np.ndarray, h_marks: np.ndarray, robot_map: np.ndarray,
                   pose_group: np.ndarray | None = None) -> SandwichParts:  # fmt: skip
    """:class:`SandwichParts` from ``cross`` (M, 6, n) per image ``J_C^T J_theta``, ``h_marks`` (n, n) and
    :func:`sandwich`'s ``robot_map`` and ``pose_group``."""
    lever = robot_map.transpose(0, 2, 1) @ cross  # (M, 6, n)
    # Images of one robot pose share its error: their levers are summed (labels need not be consecutive;
    # bincount finds a repeat without np.unique's sort, a label without images leaves a zero row).
    if pose_group is not None and len(pose_group) and int(np.bincount(pose_group).max()) > 1:
        grouped = np.zeros((int(pose_group.max()) + 1,) + lever.shape[1:])
        np.add.at(grouped, pose_group, lever)
        lever = grouped
    n = lever.shape[2]
    rot = lever[:, :3].reshape(-1, n)
    trans = lever[:, 3:].reshape(-1, n)
    return SandwichParts(h_marks, rot.T @ rot, trans.T @ trans)


def sandwich_of_normals(cross: np.ndarray, h_marks: np.ndarray, robot_map: np.ndarray, rot_var: float,
                        trans_var: float, pixel_var: float, other_info: np.ndarray | None = None,
                        pose_group: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`sandwich` from the products it needs: ``cross`` (M, 6, n) per image ``J_C^T J_theta``, ``h_marks``
    (n, n) the marks' ``sum J_theta^T J_theta``; the other arguments as :func:`sandwich`'s."""
    if not rot_var and not trans_var:  # (no per-image error: the levers do not enter)
        other = 0.0 if other_info is None else other_info
        return h_marks + other, pixel_var * h_marks + other
    parts = sandwich_parts(cross, h_marks, robot_map, pose_group)
    return parts.sandwich(rot_var, trans_var, pixel_var, other_info)


def budget_covariance(*args, **kwargs) -> np.ndarray:
    """The covariance of the estimate under the budget, ``H^-1 meat H^-1`` (module docstring), over the free
    variables (n, n); the arguments as :func:`sandwich`'s."""
    return covariance_of_sandwich(*sandwich(*args, **kwargs))


def covariance_of_sandwich(h: np.ndarray, meat: np.ndarray, inverse: np.ndarray | None = None) -> np.ndarray:
    """``H^-1 meat H^-1``, symmetrised (``inverse``: ``H^-1`` when the caller has it)."""
    inverse = _linalg.inv(h) if inverse is None else inverse
    cov = inverse @ meat @ inverse
    return 0.5 * (cov + cov.T)
