"""The marks of the plain chain: each image's plate points projected through ``C_i = X A_i Z`` (known ``A_i``).

The residuals, Jacobians and per-image factors are :class:`graphcal.engine.chain_batch.ChainBatch`'s; this term
adds what the solve loop needs around them (cost, normal equations, metrics, the start check). The two other mark
terms, with robot-pose variables (:mod:`graphcal.engine.terms.robot_marks`) and with refined intrinsics
(:mod:`graphcal.engine.terms.intrinsics_marks`), are this term with another batch and variables of their own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gtsam
import numpy as np

from graphcal.cameras import CameraModel
from graphcal.engine.chain_batch import ChainBatch
from graphcal.engine.terms.base import MarkMetrics, Unknowns, bound
from graphcal.errors import InputError, ProjectionError

__all__ = ["MarksTerm"]


class StartProjectionError(ProjectionError):
    """Plate points cannot be projected at the start values; ``image`` is the position of the first such image
    among the term's images (the caller names it: :meth:`naming`)."""

    def __init__(self, count: int, image: int, label: str | None = None):
        self.count, self.image = count, image
        super().__init__(
            "start values",
            f"{count} plate points cannot be projected at the start poses (behind the camera or outside the "
            f"distortion model's field), first in {label or f'image {image}'}: check the start poses and the robot "
            "poses' direction (moving camera: base_H_tool, not tool_H_base)",
        )

    def naming(self, label: str) -> StartProjectionError:
        """The same error, its image called ``label`` (a file name, the problem's image number)."""
        return StartProjectionError(self.count, self.image, label)


class MarksTerm:
    """The images observed through marks, with exact robot poses.

    Parameters
    ----------
    camera : CameraModel
        Projects camera-frame points to pixels (x = column, y = row).
    middles : (M, 4, 4) float
        The chain constants ``A_i`` of the images (caller's length unit).
    points_cal, pixels : sequences of (N_i, 3) and (N_i, 2) float
        Plate points (plate frame) and their marks (pixels) per image.
    pixel_sigma : float
        Mark noise in pixels: residuals are divided by it (it scales the cost only).
    point_weights : (M, Nmax) float, optional
        Per-point weights (robust IRLS); default 1.
    """

    plain = True

    def __init__(
        self,
        camera: CameraModel,
        middles: np.ndarray,
        points_cal: Sequence[np.ndarray],
        pixels: Sequence[np.ndarray],
        pixel_sigma: float = 1.0,
        point_weights: np.ndarray | None = None,
    ):
        if not len(points_cal):
            raise InputError("points_cal", "a marks term needs at least one image with marks")
        self._camera = camera
        self._middles = np.reshape(np.asarray(middles, dtype=float), (-1, 4, 4))
        self.points_cal, self.pixels = list(points_cal), list(pixels)
        self.pixel_sigma = float(pixel_sigma)
        self.point_weights = point_weights
        self._batch: ChainBatch | None = None
        self._unknowns: Unknowns | None = None

    @property
    def batch(self) -> ChainBatch:
        """The shared vectorised batch of the marks (built when the solve binds the term)."""
        return bound(self._batch, "the marks' batch")

    @property
    def unknowns(self) -> Unknowns:
        """The unknowns the term is bound to."""
        return bound(self._unknowns, "the marks' unknowns")

    # ------------------------------------------------------------------------------------- what it observes
    @property
    def middles(self) -> np.ndarray:
        """(M, 4, 4) chain constants of its images."""
        return self._middles

    @property
    def camera(self) -> CameraModel:
        """The camera the marks project through (the refined one, once intrinsics are solved)."""
        return self._camera if self._batch is None else self._batch.camera

    @property
    def num_residuals(self) -> int:
        """Two per mark."""
        return 2 * sum(len(p) for p in self.points_cal)

    # ------------------------------------------------------------------------------------- the protocol
    def bind(self, unknowns: Unknowns) -> None:
        """Build the shared batch for the unknowns as solved."""
        self._unknowns = unknowns
        self._batch = self._make_batch(unknowns)
        if self.point_weights is not None:
            self._batch.set_point_weights(self.point_weights)

    def _make_batch(self, unknowns: Unknowns) -> ChainBatch:
        return ChainBatch(
            self._camera, self._middles, self.points_cal, self.pixels, unknowns.x, unknowns.z, self.pixel_sigma
        )

    def variables(self) -> dict[int, Any]:
        """None: the plain chain's only variables are X and Z."""
        return {}

    def factors(self) -> list:
        """One factor per image (the compressed 7-row system of its marks)."""
        return self.batch.factors(self.unknowns.x_key, self.unknowns.z_key)

    def cost_factors(self) -> list:
        """None: the marks' cost is the batch's."""
        return []

    def evaluate(self, values: gtsam.Values, jacobians: bool = False) -> None:
        """Make the batch current at ``values`` (a cache hit when it already is)."""
        batch, unknowns = self._batch, self._unknowns  # (the solve loop asks a few dozen times: no properties)
        if batch is None or unknowns is None:
            batch, unknowns = self.batch, self.unknowns  # (their error)
        batch.ensure_values(values, unknowns.x_key, unknowns.z_key, jacobians)

    def cost(self, values: gtsam.Values) -> float:
        """Sum of squared whitened, weighted mark residuals."""
        self.evaluate(values)
        return float(np.add.reduce(self.batch.sq_norms))  # (ndarray.sum's reduction, without its wrapper)

    def normal_equations(self, values: gtsam.Values) -> tuple[np.ndarray, np.ndarray]:
        """``(J^T J, J^T r)`` of all images over the free parameters of X and Z, from the batch in one pass."""
        self.evaluate(values, jacobians=True)
        return self.batch.normal_equations()

    def metrics(self, values: gtsam.Values) -> MarkMetrics:
        """Pixel RMS (weighted, as the cost) and line-of-sight RMS of the marks at ``values``."""
        self.evaluate(values)
        b = self.batch
        pixel_rms = math.sqrt(float(np.add.reduce(b.sq_norms)) * b.sigma**2 / b.num_points)  # (ndarray.sum's)
        sight_sq = b.sight_sq if b.full else b.sight_sq[b.mask]
        # (sum / size: ndarray.mean's division, without its wrappers)
        return MarkMetrics(
            pixel_rms, math.sqrt(float(np.add.reduce(sight_sq, axis=None)) / sight_sq.size), b.num_points
        )

    def check_start(self, values: gtsam.Values) -> None:
        """Raise ProjectionError when plate points cannot be projected at the start values."""
        self.evaluate(values)
        b = self.batch
        bad = ~b.valid & b.mask
        if bad.any():
            raise StartProjectionError(int(bad.sum()), int(np.argwhere(bad)[0][0]))

    # ------------------------------------------------------------------------------------- results
    def point_residuals(self) -> list[np.ndarray]:
        """Per image, (N_i, 2) pixel residuals (projected minus measured) at the last evaluated point."""
        b = self.batch
        # (M, N, 2) in one product, laid out per image (each image's (N_i, 2) block contiguous)
        pixels = np.multiply(b.residuals, b.sigma, order="C") if b.sigma != 1.0 else b.residuals.copy(order="C")
        return [pixels[i, :n] for i, n in enumerate(b.counts.tolist())]

    def residual_norms(self) -> list[np.ndarray]:
        """Per image, (N_i,) pixel lengths of the residuals (those of :meth:`point_residuals`) at the last evaluated
        point."""
        b = self.batch
        u, v = (b._residuals * b.sigma) if b.sigma != 1.0 else b._residuals  # (M, N) each
        norms = np.sqrt(u * u + v * v)  # (the sum of the two squares, as a sum over the coordinates adds them)
        return [norms[i, :n] for i, n in enumerate(b.counts.tolist())]

    def sight_distances(self) -> list[np.ndarray]:
        """Per image, (N_i,) distances from the lines of sight (length unit) at the last evaluated point."""
        d = self.batch.line_of_sight_distances()  # (a new array: the images' views of it are theirs)
        return [d[i, :n] for i, n in enumerate(self.batch.counts.tolist())]

    def weights(self) -> list[np.ndarray]:
        """Per image, (N_i,) robust weights of the marks."""
        w = self.batch.point_weights.copy()
        return [w[i, :n] for i, n in enumerate(self.batch.counts.tolist())]

    @property
    def mask(self) -> np.ndarray:
        """(M, Nmax) True for the real points of the padded layout (for per-point weights)."""
        return self.batch.mask
