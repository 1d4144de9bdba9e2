"""More cameras in one calibration: each extra camera has its own unknown pose and sees the same plate.

:class:`AdditionalCamera` is an extension (:mod:`graphcal.extensions`). Its chain is

    cam2_H_cal_i = X2 @ A_i @ Z     (``moves_with_first=True``: mounted like the first camera)
    cam2_H_cal_i = X2 @ Z           (``moves_with_first=False``: fixed relative to the plate pose's parent frame)

For a moving first camera (Z = base_H_cal), ``moves_with_first=True`` is a second camera on the tool
(X2 = cam2_H_tool) and ``False`` a stationary camera in the cell (X2 = cam2_H_base). For a stationary first camera
(Z = tool_H_cal), ``True`` is a second fixed camera (X2 = cam2_H_base) and ``False`` a camera on the tool
(X2 = cam2_H_tool). Its marks enter through the same vectorised, compressed per-image factors as the first
camera's. The result has X2 and the camera-to-camera transform ``cam1_H_cam2`` with their covariances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graphcal.cameras import CameraModel
from graphcal.engine.chain_batch import ChainBatch
from graphcal.engine.terms.extensions import GraphBuilder, Solved
from graphcal.engine.terms.robot_marks import RobotChainBatch
from graphcal.engine.unknowns import PoseUnknown
from graphcal.errors import InputError
from graphcal.pose import PoseType, as_transform, invert, to_pose3
from graphcal.problem import Observation

__all__ = ["AdditionalCamera"]


@dataclass
class AdditionalCamera:
    """A second (third, ...) camera observing the calibration plate.

    Parameters
    ----------
    name : str
        Name of its unknown pose and of its results (e.g. ``'cam2_H_tool'``).
    camera : CameraModel
    observations : sequence of Observation or None
        One per image of the problem (None where this camera saw nothing), same order as the robot poses.
    start : (4, 4) float
        Start value of its pose X2 (metres).
    moves_with_first : bool
        True if it is mounted like the problem's camera (its chain has the robot pose), False if it is fixed
        relative to the plate pose's parent frame.
    pixel_sigma : float
        Its mark noise, pixels.
    """

    name: str
    camera: CameraModel
    observations: list
    start: np.ndarray
    moves_with_first: bool = True
    pixel_sigma: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.camera, CameraModel):
            raise InputError(f"{self.name}.camera", "must be a graphcal.cameras.CameraModel")
        for i, o in enumerate(self.observations):
            if o is not None and not isinstance(o, Observation):
                raise InputError(f"{self.name}.observations[{i}]", "must be an Observation or None")
        self.start = as_transform(self.start, f"{self.name}.start")
        if not self.pixel_sigma > 0:
            raise InputError(f"{self.name}.pixel_sigma", f"must be > 0, got {self.pixel_sigma!r}")

    def build(self, graph: GraphBuilder) -> None:
        """Add this camera's pose variable and one projection factor per image it saw (extension API)."""
        if max(graph.images) >= len(self.observations):
            raise InputError(
                f"{self.name}.observations",
                f"has {len(self.observations)} entries; it needs one per problem image (up to image "
                f"{max(graph.images)}: at least {max(graph.images) + 1}), None where this camera saw nothing",
            )
        self.z_key = graph.require_free("z")
        self.first_key = graph.require_free("x")
        self.key = graph.add_variable(self.name, to_pose3(self.start))
        # Rows of the images in use that this camera saw, and their indices in the problem.
        rows = [k for k, i in enumerate(graph.images) if self.observations[i] is not None]
        seen = [graph.images[k] for k in rows]
        if not seen:
            raise InputError(f"{self.name}.observations", "this camera saw nothing")
        x2 = PoseUnknown(self.name, self.start, PoseType())
        # The plate pose enters as a Pose3 variable; its start only matters for the batch's cache type.
        z = PoseUnknown("Z", np.eye(4), PoseType())
        points = [self.observations[i].points_cal for i in seen]
        pixels = [self.observations[i].pixels for i in seen]
        robot_keys = [graph.robot_keys.get(i) for i in seen]
        if self.moves_with_first and graph.robot_keys and all(k is not None for k in robot_keys):
            # Noisy robot poses: this camera's chain uses the same robot-pose variables as the first camera's.
            self.batch = RobotChainBatch(
                self.camera, graph.chain.subset(rows), points, pixels, x2, z, self.pixel_sigma, robot_keys
            )
        else:
            if graph.robot_keys and self.moves_with_first:
                raise InputError(
                    f"{self.name}.observations", "images without a robot-pose variable (pose observations)"
                )
            middles = graph.middles[rows] if self.moves_with_first else np.repeat(np.eye(4)[None], len(seen), axis=0)
            self.batch = ChainBatch(self.camera, middles, points, pixels, x2, z, self.pixel_sigma)
        factors = self.batch.factors(self.key, self.z_key)
        for f in factors:
            graph.add_factor(f)
        self._images = seen

    def results(self, solved: Solved) -> dict:
        """X2 and cam1_H_cam2 (4, 4) with their (6, 6) tangent covariances ([rot, trans], gtsam convention).

        ``cam1_H_cam2`` and its covariance are None when the cameras are not mounted alike
        (``moves_with_first=False``): their relative pose then changes with the robot pose.
        """
        x1, x2 = solved.pose(self.first_key), solved.pose(self.key)
        cov = solved.covariance([self.first_key, self.key])
        relative = rel_cov = None
        if self.moves_with_first:
            # Both cameras are mounted alike (X1, X2 have the same child frame): cam1_H_cam2 = X1 inv(X2) is
            # constant, and xi_rel = Ad(X2) (xi_1 - xi_2). Otherwise it depends on the robot pose: None.
            relative = x1 @ invert(x2)
            ad = to_pose3(x2).AdjointMap()
            diff = cov[:6, :6] - cov[:6, 6:] - cov[6:, :6] + cov[6:, 6:]
            rel_cov = ad @ diff @ ad.T
        self.batch.ensure_values(solved.values, self.key, self.z_key, False)
        residuals = [self.batch.point_residuals(k) for k in range(self.batch.num_images)]
        rms = float(np.sqrt(np.mean(np.concatenate([np.sum(r**2, axis=1) for r in residuals]))))
        return {
            "pose": x2,
            "pose_covariance": cov[6:, 6:],
            "cam1_H_cam2": relative,
            "cam1_H_cam2_covariance": rel_cov,
            "images": tuple(self._images),
            "rms_pixels": rms,
        }
