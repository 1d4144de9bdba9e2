"""Pose-observation factors: images (or 3D sensors, external detectors) that give the plate pose, not marks.

For image ``i`` with a measured plate pose ``P_i`` (cam_H_cal) the residual is

    e_i = Log(inv(P_i) C_i),   C_i = X A_i Z        (gtsam Pose3 tangent: [rot (rad), trans])

whitened by a rotation sigma and a translation sigma. With right perturbations,
``de/dxi_Z = Jr^-1(e)`` and ``de/dxi_X = Jr^-1(e) Ad(inv(A_i Z))`` (``Jr^-1`` from ``gtsam.Pose3.Logmap``).
One factor per image; a pose factor costs a few microseconds, so no shared batch is needed.
"""

from __future__ import annotations

from typing import Any

import gtsam
import numpy as np

from graphcal.engine.terms.base import Unknowns, bound
from graphcal.errors import InputError
from graphcal.pose import invert

__all__ = ["PoseObservations", "PoseObservationsTerm"]


class PoseObservations:
    """The pose observations of a problem and their factors.

    Parameters
    ----------
    middles : (K, 4, 4) float
        Chain constants ``A_i`` of the images that carry a pose observation.
    measured : (K, 4, 4) float
        Their measured plate poses ``cam_H_cal``, the problem's length unit.
    rotation_sigma : float
        Standard deviation of each rotation component, radians.
    translation_sigma : float
        Standard deviation of each translation component, length unit.
    x, z : unknowns
        The camera's and the plate's pose (see :mod:`graphcal.engine.unknowns`).
    """

    def __init__(self, middles, measured, rotation_sigma: float, translation_sigma: float, x, z):
        for name, value in (("rotation_sigma", rotation_sigma), ("translation_sigma", translation_sigma)):
            if not (np.isfinite(value) and value > 0):
                raise InputError(name, f"must be a finite number > 0, got {value!r}")
        self.middles = np.asarray(middles, dtype=float)
        self.measured = np.asarray(measured, dtype=float)
        self.measured_inv = [gtsam.Pose3(invert(p)) for p in self.measured]
        self.middle_poses = [gtsam.Pose3(a) for a in self.middles]
        self.sigmas = np.array([rotation_sigma] * 3 + [translation_sigma] * 3, dtype=float)
        self.x, self.z = x, z

    def __len__(self) -> int:
        return len(self.middles)

    def _pose(self, unknown, value) -> gtsam.Pose3:
        return value if unknown.kind == "pose3" else gtsam.Pose3(unknown.matrix(value))

    def residual(self, i: int, x_value, z_value, jacobians: bool = False):
        """(6,) unwhitened residual of image ``i``; with ``jacobians``, also (6, 6) d e / d xi_X and d e / d xi_Z."""
        xp, zp = self._pose(self.x, x_value), self._pose(self.z, z_value)
        middle_z = self.middle_poses[i].compose(zp)
        d = self.measured_inv[i].compose(xp.compose(middle_z))
        if not jacobians:
            return gtsam.Pose3.Logmap(d)
        h = np.zeros((6, 6), order="F")
        e = gtsam.Pose3.Logmap(d, h)
        return e, h @ middle_z.inverse().AdjointMap(), h

    def residuals(self, x_value, z_value) -> np.ndarray:
        """(K, 6) unwhitened residuals [rot (rad), trans (length unit)]."""
        return np.array([self.residual(i, x_value, z_value) for i in range(len(self))]).reshape(-1, 6)

    def whitened_jacobians(self, x_value, z_value) -> tuple[np.ndarray, np.ndarray]:
        """(K, 6, n) Jacobians over the free variables (X first) and (K, 6) residuals, both whitened."""
        blocks, res = [], []
        jx_var = self.x.tangent_jacobian(x_value) if self.x.kind != "constant" else None
        jz_var = self.z.tangent_jacobian(z_value) if self.z.kind != "constant" else None
        for i in range(len(self)):
            e, jx, jz = self.residual(i, x_value, z_value, jacobians=True)
            cols = []
            if jx_var is not None:
                cols.append(jx @ jx_var)
            if jz_var is not None:
                cols.append(jz @ jz_var)
            blocks.append(np.hstack(cols) / self.sigmas[:, None] if cols else np.zeros((6, 0)))
            res.append(e / self.sigmas)
        return np.array(blocks).reshape(len(self), 6, -1), np.array(res).reshape(-1, 6)

    def factors(self, x_key: int, z_key: int) -> list[gtsam.CustomFactor]:
        """One CustomFactor per pose observation on the non-constant unknowns' keys (X first)."""
        keys = [k for k, u in ((x_key, self.x), (z_key, self.z)) if u.kind != "constant"]
        if not keys:
            return []
        noise = gtsam.noiseModel.Diagonal.Sigmas(self.sigmas)
        return [gtsam.CustomFactor(noise, keys, self._error_function(i, x_key, z_key)) for i in range(len(self))]

    def _error_function(self, i: int, x_key: int, z_key: int):
        x, z = self.x, self.z

        def error(this, values, jacobians):
            xv = x.values_at(values, x_key)
            zv = z.values_at(values, z_key)
            if jacobians is None:
                return self.residual(i, xv, zv)
            e, jx, jz = self.residual(i, xv, zv, jacobians=True)
            # Whole arrays of the exact shape (in-place writes or wrong shapes segfault gtsam).
            k = 0
            if x.kind != "constant":
                jacobians[k] = np.ascontiguousarray(jx @ x.tangent_jacobian(xv))
                k += 1
            if z.kind != "constant":
                jacobians[k] = np.ascontiguousarray(jz @ z.tangent_jacobian(zv))
            return e

        return error


class PoseObservationsTerm:
    """The images that give the plate pose instead of marks, as a term of the solve.

    Parameters
    ----------
    middles : (K, 4, 4) float
        Chain constants ``A_i`` of these images.
    measured : (K, 4, 4) float
        Their measured plate poses ``cam_H_cal``, the problem's length unit.
    rotation_sigma, translation_sigma : float
        Standard deviations of each rotation (rad) and translation (length unit) component.
    """

    plain = True

    def __init__(self, middles, measured, rotation_sigma: float, translation_sigma: float):
        self._middles = np.reshape(np.asarray(middles, dtype=float), (-1, 4, 4))
        self.measured = np.asarray(measured, dtype=float)
        self.rotation_sigma, self.translation_sigma = rotation_sigma, translation_sigma
        self._observations: PoseObservations | None = None
        self._unknowns: Unknowns | None = None

    @property
    def observations(self) -> PoseObservations:
        """The pose observations' residuals and factors (built when the solve binds the term)."""
        return bound(self._observations, "the pose observations")

    @property
    def unknowns(self) -> Unknowns:
        """The unknowns the term is bound to."""
        return bound(self._unknowns, "the pose observations' unknowns")

    @property
    def middles(self) -> np.ndarray:
        """(K, 4, 4) chain constants of its images."""
        return self._middles

    @property
    def camera(self) -> None:
        """No camera: the poses are measured already."""
        return None

    @property
    def num_residuals(self) -> int:
        """Six per pose observation."""
        return 6 * len(self._middles)

    def bind(self, unknowns: Unknowns) -> None:
        """Attach to the unknowns as solved."""
        self._unknowns = unknowns
        self._observations = PoseObservations(
            self._middles, self.measured, self.rotation_sigma, self.translation_sigma, unknowns.x, unknowns.z
        )

    def variables(self) -> dict[int, Any]:
        """None beyond X and Z."""
        return {}

    def factors(self) -> list:
        """One factor per pose observation."""
        return self.observations.factors(self.unknowns.x_key, self.unknowns.z_key)

    def cost(self, values: gtsam.Values) -> float:
        """Sum of squared whitened pose residuals."""
        xv, zv = self.unknowns.values_of(values)
        return float(np.sum((self.observations.residuals(xv, zv) / self.observations.sigmas) ** 2))

    def cost_factors(self) -> list:
        """None: the pose observations' cost is computed here."""
        return []

    def normal_equations(self, values: gtsam.Values) -> tuple[np.ndarray, np.ndarray]:
        """``(J^T J, J^T r)`` of the whitened pose residuals over the free parameters of X and Z."""
        n = self.unknowns.dim
        if not len(self._middles):
            return np.zeros((n, n)), np.zeros(n)
        j, r = self.observations.whitened_jacobians(*self.unknowns.values_of(values))
        j = j.reshape(-1, n)
        return j.T @ j, j.T @ r.reshape(-1)

    def metrics(self, values: gtsam.Values) -> None:
        """No marks."""
        return None

    def check_start(self, values: gtsam.Values) -> None:
        """Any start will do."""

    def residuals(self, values: gtsam.Values) -> np.ndarray:
        """(K, 6) unwhitened residuals [rot (rad), trans (length unit)] at ``values``."""
        return self.observations.residuals(*self.unknowns.values_of(values))
