"""Noisy robot poses (errors in variables): one robot-pose variable per image, with a prior from its accuracy.

Each image's robot pose ``T_i = base_H_tool_i`` becomes a ``gtsam.Pose3`` variable with a ``PriorFactorPose3`` at
the reported pose, sigmas ``(rotation rad, translation m)`` in the tool frame (isotropic, so the frame does not
matter). The chain's middle is ``A_i = inv(T_i)`` for a moving camera and ``T_i`` for a stationary one. With right
perturbations ``T_i Exp(eps)``:

    moving:      C_i = X inv(T_i) Z,  dC/deps = -Ad(inv(Z) T_i)
    stationary:  C_i = X T_i Z,       dC/deps =  Ad(inv(Z))

The projection factors still share one vectorised batch, keyed on X, Z and the robot poses. Image i's row depends
on X, Z and T_i only, so factor i's callback compares just those three with the cached ones: a sweep over the M
factors reads the M robot poses once (when the batch is re-evaluated), not M times (13 s instead of 1 s at 1000
images before).

The robot's actual noise can be estimated from the corrections ``eps_i = Log(inv(T_i reported) T_i)`` by variance
component estimation: ``sigma^2 = sum |eps|^2 / r`` with the redundancy ``r = 3M - sum_i trace(Sigma_i) / sigma^2``
(``Sigma_i`` the posterior covariance of the corrections), iterated with the solve until it settles.
"""

from __future__ import annotations

import gtsam
import numpy as np

from graphcal.factors import ChainBatch, adjoint
from graphcal.pose import invert

__all__ = ["RobotChainBatch", "robot_keys", "robot_image_factors", "robot_prior_factors", "robot_corrections"]


def robot_keys(count: int) -> list[int]:
    """gtsam keys of the robot-pose variables, one per image with marks."""
    return [gtsam.symbol("r", i) for i in range(count)]


class RobotChainBatch(ChainBatch):
    """A ChainBatch whose middles are robot-pose variables.

    Parameters
    ----------
    camera, points_cal, pixels, x, z, pixel_sigma
        As for :class:`graphcal.factors.ChainBatch`.
    base_H_tool : (M, 4, 4) float
        Reported robot poses (start values of the variables).
    setup : {'moving', 'stationary'}
    keys : list of int
        The robot-pose variables' keys.
    """

    def __init__(self, camera, base_H_tool, setup, points_cal, pixels, x, z, pixel_sigma, keys):
        middles = np.array([invert(t) for t in base_H_tool]) if setup == "moving" else np.asarray(base_H_tool)
        super().__init__(camera, middles, points_cal, pixels, x, z, pixel_sigma)
        self.reported_base_H_tool = np.array(base_H_tool, dtype=float)
        self.setup = setup
        self.robot_keys = list(keys)
        self._robot = None
        self._robot_matrices = self.reported_base_H_tool  # until the variables are read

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
            if self.setup == "moving":  # A_i = inv(T_i), all at once
                self.rot_a = np.ascontiguousarray(t[:, :3, :3].transpose(0, 2, 1))
                self.trans_a = -np.einsum("mij,mj->mi", self.rot_a, t[:, :3, 3])
            else:
                self.rot_a = np.ascontiguousarray(t[:, :3, :3])
                self.trans_a = np.ascontiguousarray(t[:, :3, 3])
            self._robot = [gtsam.Pose3(p) for p in robot]
            self._robot_matrices = t
        self.ensure(self.x.values_at(values, x_key), self.z.values_at(values, z_key), jacobians)

    def _evaluate(self, x_value, z_value, jacobians: bool) -> None:
        super()._evaluate(x_value, z_value, jacobians)
        if not jacobians:
            return
        z = self.z.matrix(z_value)
        if self.setup == "moving":
            rel = invert(z) @ self._robot_matrices  # (M, 4, 4) inv(Z) T_i
            self.jac_robot = -np.matmul(self.a_c, adjoint(rel))
        else:
            self.jac_robot = np.matmul(self.a_c, adjoint(invert(z)[None]))
        self.jac_robot = np.ascontiguousarray(self.jac_robot)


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
