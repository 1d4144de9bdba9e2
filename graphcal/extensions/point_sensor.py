"""3D sensors: observations that are 3D points in the sensor frame (a depth camera seeing the plate marks).

:class:`PointSensor` is an extension (:mod:`graphcal.extensions`) with its own unknown pose ``S`` (sensor <- tool
or sensor <- base, as for :class:`graphcal.multi_camera.AdditionalCamera`). Each image contributes the
point-to-point residuals

    r_ij = (C_i p_ij - q_ij) / sigma,   C_i = S A_i Z  (or S Z when the sensor is fixed to Z's parent frame)

with ``p_ij`` plate points and ``q_ij`` their measured positions in the sensor frame; with right perturbations
``dr/dxi_Z = J_C`` and ``dr/dxi_S = J_C Ad(inv(A_i Z))``, a row block of ``J_C`` being ``R_C [-[p]x, I] / sigma``.
(A 3D sensor that reports plate *poses* instead uses :class:`graphcal.problem.PoseObservation`.)
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from graphcal.engine.terms.extensions import GraphBuilder, Solved
from graphcal.errors import InputError
from graphcal.pose import as_transform, to_pose3

__all__ = ["PointSensor"]


def _skew_rows(p: np.ndarray) -> np.ndarray:
    s = np.zeros((len(p), 3, 3))
    s[:, 0, 1], s[:, 0, 2] = -p[:, 2], p[:, 1]
    s[:, 1, 0], s[:, 1, 2] = p[:, 2], -p[:, 0]
    s[:, 2, 0], s[:, 2, 1] = -p[:, 1], p[:, 0]
    return s


@dataclass
class PointSensor:
    """A 3D sensor that measures plate points in its own frame.

    Parameters
    ----------
    name : str
        Name of its unknown pose and of its results (e.g. ``'depth_H_tool'``).
    points_cal : sequence of (N_i, 3) float or None
        Per image of the problem, the plate points it saw (plate frame, metres), or None.
    points_sensor : sequence of (N_i, 3) float or None
        Their measured positions in the sensor frame, metres.
    start : (4, 4) float
        Start value of the sensor pose S.
    sigma : float
        Standard deviation of each measured coordinate, metres.
    moves_with_first : bool
        True if it is mounted like the problem's camera (its chain has the robot pose).
    """

    name: str
    points_cal: list
    points_sensor: list
    start: np.ndarray
    sigma: float
    moves_with_first: bool = True

    def __post_init__(self) -> None:
        if len(self.points_cal) != len(self.points_sensor):
            raise InputError(f"{self.name}.points_sensor", "must have one entry per entry of points_cal")
        for i, (p, q) in enumerate(zip(self.points_cal, self.points_sensor)):
            if (p is None) != (q is None):
                raise InputError(f"{self.name}.points_sensor[{i}]", "must be None exactly where points_cal is")
            if p is not None and (np.shape(p) != np.shape(q) or np.ndim(p) != 2 or np.shape(p)[1] != 3):
                raise InputError(f"{self.name}.points_sensor[{i}]", f"must match points_cal[{i}] as (N, 3)")
            if p is not None and not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
                raise InputError(f"{self.name}.points_sensor[{i}]", "contains a non-finite value")
        self.start = as_transform(self.start, f"{self.name}.start")
        if not self.sigma > 0:
            raise InputError(f"{self.name}.sigma", f"must be > 0, got {self.sigma!r}")

    def build(self, graph: GraphBuilder) -> None:
        """Add the sensor pose variable and one point-to-point factor per image it saw (extension API)."""
        self.z_key = graph.require_free("z")
        self.key = graph.add_variable(self.name, to_pose3(self.start))
        noise = gtsam.noiseModel.Isotropic.Sigma
        self._images = []
        for row, image in enumerate(graph.images):
            if image >= len(self.points_cal) or self.points_cal[image] is None:
                continue
            middle = graph.middles[row] if self.moves_with_first else np.eye(4)
            p = np.asarray(self.points_cal[image], dtype=float)
            q = np.asarray(self.points_sensor[image], dtype=float)
            graph.add_factor(
                gtsam.CustomFactor(
                    noise(3 * len(p), self.sigma), [self.key, self.z_key], self._error_function(middle, p, q)
                )
            )
            self._images.append((image, middle, p, q))

    @staticmethod
    def _error_function(middle, p, q):
        a = gtsam.Pose3(middle)

        def error(this, values, jacobians):
            s, z = values.atPose3(this.keys()[0]), values.atPose3(this.keys()[1])
            az = a.compose(z)
            c = s.compose(az).matrix()
            pred = p @ c[:3, :3].T + c[:3, 3]
            res = (pred - q).ravel()
            if jacobians is not None:
                jc = np.concatenate(
                    [-np.matmul(c[:3, :3], _skew_rows(p)), np.broadcast_to(c[:3, :3], (len(p), 3, 3))], axis=2
                )
                jc = jc.reshape(3 * len(p), 6)
                jacobians[0] = np.ascontiguousarray(jc @ az.inverse().AdjointMap())
                jacobians[1] = np.ascontiguousarray(jc)
            return res

        return error

    def results(self, solved: Solved) -> dict:
        """The sensor pose (4, 4), its (6, 6) tangent covariance, and the RMS point residual (metres)."""
        s, z = solved.pose(self.key), solved.pose(self.z_key)
        sq = []
        for _, middle, p, q in self._images:
            c = s @ middle @ z
            sq.append(np.sum((p @ c[:3, :3].T + c[:3, 3] - q) ** 2, axis=1))
        return {
            "pose": s,
            "pose_covariance": solved.covariance([self.key]),
            "rms_metres": float(np.sqrt(np.mean(np.concatenate(sq)))),
            "images": tuple(i for i, *_ in self._images),
        }
