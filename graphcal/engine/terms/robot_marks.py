"""Noisy robot poses (errors in variables): one robot-pose variable per image, with a prior from its accuracy.

Each image's robot pose ``T_i = base_H_tool_i`` becomes a ``gtsam.Pose3`` variable with a ``PriorFactorPose3`` at
the reported pose, sigmas ``(rotation rad, translation m)`` in the tool frame (isotropic, so the frame does not
matter). The chain's middle ``A_i`` and its derivative with respect to ``T_i Exp(eps)`` are the chain record's
(:class:`graphcal.problem.RobotChain`: ``A_i = inv(T_i)`` for a moving camera, ``T_i`` for a stationary one).

The projection factors still share one vectorised batch, keyed on X, Z and the robot poses. Image i's row depends
on X, Z and T_i only, so factor i's callback compares just those three with the cached ones: a sweep over the M
factors reads the M robot poses once (when the batch is re-evaluated), not M times (13 s instead of 1 s at 1000
images before).

The robot's actual noise can be estimated from the corrections ``eps_i = Log(inv(T_i reported) T_i)`` by variance
component estimation: ``sigma^2 = sum |eps|^2 / r`` with the redundancy ``r = 3M - sum_i trace(Sigma_i) / sigma^2``
(``Sigma_i`` the posterior covariance of the corrections), iterated with the solve until it settles.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gtsam
import numpy as np

from graphcal.engine.chain_batch import ChainBatch
from graphcal.engine.keys import robot_key
from graphcal.engine.terms.base import Unknowns
from graphcal.engine.terms.marks import MarksTerm
from graphcal.problem import RobotChain

__all__ = ["RobotMarksTerm", "RobotChainBatch", "robot_image_factors", "robot_prior_factors", "robot_corrections"]


class RobotChainBatch(ChainBatch):
    """A ChainBatch whose middles are robot-pose variables.

    Parameters
    ----------
    camera, points_cal, pixels, x, z, pixel_sigma
        As for :class:`graphcal.engine.chain_batch.ChainBatch`.
    chain : RobotChain
        The reported robot poses of the images (the variables' start values) and the setup.
    keys : list of int
        The robot-pose variables' keys, one per image.
    """

    def __init__(self, camera, chain: RobotChain, points_cal, pixels, x, z, pixel_sigma, keys):
        super().__init__(camera, chain.middles, points_cal, pixels, x, z, pixel_sigma)
        self.robot_chain = chain
        self.robot_keys = list(keys)
        self._robot: list[gtsam.Pose3] | None = None
        self._robot_matrices = chain.base_H_tool  # until the variables are read

    def ensure_values(
        self, values: gtsam.Values, x_key: int, z_key: int, jacobians: bool, image: int | None = None
    ) -> None:
        """Evaluate all images at the poses in ``values`` unless the cache holds them.

        With ``image``, only that image's row must be current (a factor's callback): its robot pose alone is
        compared; other images' rows may then belong to other robot poses.
        """
        if self._robot is None:
            same = False
        elif image is None:
            same = all(a.equals(values.atPose3(k), 0.0) for a, k in zip(self._robot, self.robot_keys))
        else:
            same = self._robot[image].equals(values.atPose3(self.robot_keys[image]), 0.0)
        if not same:
            robot = [values.atPose3(k) for k in self.robot_keys]
            self._key = None  # the middles change: the parent's cache is stale
            t = np.array([p.matrix() for p in robot])
            self.rot_a, self.trans_a = self.robot_chain.middle_parts(t)
            self._robot = [gtsam.Pose3(p) for p in robot]
            self._robot_matrices = t
        self.ensure(self.x.values_at(values, x_key), self.z.values_at(values, z_key), jacobians)

    def factors(self, x_key: int, z_key: int) -> list[gtsam.CustomFactor]:
        """One factor per image on (X, T_i, Z) (:func:`robot_image_factors`)."""
        return robot_image_factors(self, x_key, z_key)

    def _evaluate(self, x_value, z_value, jacobians: bool) -> None:
        super()._evaluate(x_value, z_value, jacobians)
        if not jacobians:
            return
        tangent_map = self.robot_chain.robot_tangent_map(self.z.matrix(z_value), self._robot_matrices)
        self.jac_robot = np.ascontiguousarray(np.matmul(self.a_c, tangent_map))


class RobotMarksTerm(MarksTerm):
    """The marks with noisy robot poses: each image's robot pose a variable with a prior at its reported value.

    Parameters
    ----------
    camera, points_cal, pixels, pixel_sigma, point_weights
        As for :class:`graphcal.engine.terms.marks.MarksTerm`.
    chain : RobotChain
        The images' reported robot poses and the setup (their middles are the chain's).
    rotation_sigma : float
        The robot's rotation accuracy, radians per component.
    translation_sigma : float
        Its translation accuracy, length unit per component.
    """

    plain = False

    def __init__(
        self,
        camera,
        chain: RobotChain,
        points_cal: Sequence[np.ndarray],
        pixels: Sequence[np.ndarray],
        rotation_sigma: float,
        translation_sigma: float,
        pixel_sigma: float = 1.0,
        point_weights: np.ndarray | None = None,
    ):
        super().__init__(camera, chain.middles, points_cal, pixels, pixel_sigma, point_weights)
        self.chain = chain
        self.rotation_sigma, self.translation_sigma = float(rotation_sigma), float(translation_sigma)
        self.robot_keys = [robot_key(i) for i in range(len(chain))]
        self._priors = gtsam.NonlinearFactorGraph()
        for f in robot_prior_factors(chain.base_H_tool, self.robot_keys, self.rotation_sigma, self.translation_sigma):
            self._priors.add(f)

    def _make_batch(self, unknowns: Unknowns) -> ChainBatch:
        return RobotChainBatch(
            self._camera,
            self.chain,
            self.points_cal,
            self.pixels,
            unknowns.x,
            unknowns.z,
            self.pixel_sigma,
            self.robot_keys,
        )

    def variables(self) -> dict[int, Any]:
        """One Pose3 per image, starting at the reported robot pose (base_H_tool)."""
        return {k: gtsam.Pose3(t) for k, t in zip(self.robot_keys, self.chain.base_H_tool)}

    def factors(self) -> list:
        """The robot poses' priors, then the per-image projection factors on (X, T_i, Z)."""
        return self.cost_factors() + super().factors()

    @property
    def num_residuals(self) -> int:
        """Two per mark and six per robot-pose prior."""
        return super().num_residuals + 6 * len(self.robot_keys)

    def cost_factors(self) -> list:
        """The robot poses' priors (their cost: the squared whitened corrections)."""
        return [self._priors.at(i) for i in range(self._priors.size())]

    def corrections(self, values: gtsam.Values) -> np.ndarray:
        """(M, 6) ``Log(inv(T reported) T estimated)`` per image: [rot (rad), trans (length unit)], tool frame."""
        return robot_corrections(self.chain.base_H_tool, values, self.robot_keys)

    def estimated_robot_poses(self, values: gtsam.Values) -> np.ndarray:
        """(M, 4, 4) the robot poses as estimated (base_H_tool)."""
        return np.array([values.atPose3(k).matrix() for k in self.robot_keys])


def robot_image_factors(batch: RobotChainBatch, x_key: int, z_key: int) -> list[gtsam.CustomFactor]:
    """One factor per image on (X, T_i, Z) (constants left out), reading its rows from the shared batch."""
    noise = gtsam.noiseModel.Unit.Create(7)
    factors = []
    for i, rk in enumerate(batch.robot_keys):
        keys = ([x_key] if batch.x.kind != "constant" else []) + [rk] + ([z_key] if batch.z.kind != "constant" else [])
        factors.append(gtsam.CustomFactor(noise, keys, _error_function(batch, i, x_key, z_key)))
    return factors


def _error_function(batch: RobotChainBatch, i: int, x_key: int, z_key: int):
    def error(this, values, jacobians):
        batch.ensure_values(values, x_key, z_key, jacobians is not None, image=i)
        if jacobians is None:
            return batch.error_only[i]
        k = 0
        if batch.x.kind != "constant":
            jacobians[k] = batch.jac_x[i]
            k += 1
        jacobians[k] = batch.jac_robot[i]
        if batch.z.kind != "constant":
            jacobians[k + 1] = batch.jac_z[i]
        return batch.b[i]

    return error


def robot_prior_factors(base_H_tool: np.ndarray, keys, rotation_sigma: float, translation_sigma: float) -> list:
    """PriorFactorPose3 on each robot-pose variable at its reported value."""
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([rotation_sigma] * 3 + [translation_sigma] * 3))
    return [gtsam.PriorFactorPose3(k, gtsam.Pose3(t), noise) for k, t in zip(keys, base_H_tool)]


def robot_corrections(base_H_tool: np.ndarray, values: gtsam.Values, keys) -> np.ndarray:
    """(M, 6) corrections ``Log(inv(T reported) T estimated)``: [rot (rad), trans (m)] in the tool frame."""
    return np.array([gtsam.Pose3.Logmap(gtsam.Pose3(t).between(values.atPose3(k))) for t, k in zip(base_H_tool, keys)])
