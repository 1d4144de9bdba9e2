"""The projection factors: one gtsam factor per image, all images evaluated in one shared vectorised pass.

For image ``i`` with plate points ``p_ij`` and marks ``m_ij`` the residuals are

    r_ij = (project(C_i p_ij) - m_ij) / sigma,   C_i = X @ A_i @ Z   (cam_H_cal of image i)

with ``X`` the camera's unknown pose, ``A_i`` the known robot-pose constant and ``Z`` the plate's unknown pose
(see :mod:`graphcal.problem`). With right perturbations ``X Exp(xi_X)``, ``Z Exp(xi_Z)``:

    dr/dxi_Z = J_L Ad(C_i),   dr/dxi_X = J_L Ad(X),   J_L row = [p_cam x g, g],  g = d pixel / d p_cam / sigma

where ``J_L`` is the Jacobian with respect to a camera-frame (left) perturbation of ``C_i``
(``Exp(xi) C_i``: ``d p_cam = w x p_cam + v``), so that one cross-product pass serves both unknowns.

Speed (reference/gtsam-notes.md, section 5): the residuals and Jacobians of *all* images are computed together
by :class:`ChainBatch`, keyed on the variables' values (bitwise), and each image's factor reads its slice. A
single image constrains only its 6-dof pose ``C_i``, so its 2N x 7 system ``[J_C r]`` is replaced by the 7 x 7
upper-triangular factor ``[[R, d], [0, e]]`` of ``[J_C r]^T [J_C r]``: the same normal equations, gradient,
linear-model error and nonlinear error (``e`` carries the residual the 6 directions cannot explain), so LM,
Gauss-Newton and Marginals behave exactly as with the full rows. Per-point residuals stay available from the
batch for reports (:meth:`ChainBatch.point_residuals`).
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

import gtsam
import numpy as np

from graphcal import _linalg
from graphcal.cameras import CameraModel
from graphcal.engine.unknowns import Unknown
from graphcal.transforms import adjoints, exp_se3

__all__ = ["ChainBatch", "image_factors", "compress", "INVALID_RESIDUAL"]

# Residual (in sigmas) given to a point that cannot be projected (behind the camera, outside the distortion
# field) during the optimisation: large enough that LM rejects a step that leads there.
INVALID_RESIDUAL = 1.0e6

_COMPRESSED_DIM = 7
# Images evaluated together in one block of numpy operations (about 64 x 100 points stay in the cache).
_BLOCK = 64
# What one evaluation of the plain batch sets (each a new array per evaluation, never written afterwards in place):
# kept whole when an LM trial replaces a complete evaluation (ChainBatch.ensure).
_EVALUATION_STATE = (
    "_key", "_has_jacobians", "_stash", "_pending", "_sight_pending", "last_rows", "_rows_at", "_p_cam", "_sight_sq",
    "valid", "_residuals", "sq_norms", "a_left", "b", "rows", "_error_only", "ad_c", "ad_x", "jx", "jz", "jac_x",
    "jac_z", "_normal",
)  # fmt: skip
_kept_state = operator.itemgetter(*_EVALUATION_STATE)  # (their values, in that order; "_key" first)


class ChainBatch:
    """All images' residuals and compressed Jacobians, evaluated together and cached on the variables' values.

    Parameters
    ----------
    camera : CameraModel
        Projects camera-frame points to pixels (x = column, y = row).
    middles : (M, 4, 4) float
        The known chain constants ``A_i``.
    points_cal : sequence of (N_i, 3) float
        Plate points per image, plate frame.
    pixels : sequence of (N_i, 2) float
        Measured marks per image, pixels (x, y).
    x, z : Unknown
        The camera's and the plate's unknown (or constant) pose.
    pixel_sigma : float
        Standard deviation of a mark coordinate, pixels; residuals are divided by it.
    """

    def __init__(
        self,
        camera: CameraModel,
        middles: np.ndarray,
        points_cal: Sequence[np.ndarray],
        pixels: Sequence[np.ndarray],
        x: Unknown,
        z: Unknown,
        pixel_sigma: float = 1.0,
    ):
        self.camera = camera
        self.x, self.z = x, z
        self._both_pose3 = x.kind == "pose3" and z.kind == "pose3"
        self.sigma = float(pixel_sigma)
        m = len(points_cal)
        counts = np.array([len(p) for p in points_cal])
        n = int(counts.max())
        self.counts = counts
        self.mask = np.arange(n)[None, :] < counts[:, None]  # (M, N) real points (the rest is padding)
        self.num_points = int(counts.sum())
        self.full = bool((counts == n).all())  # no padding
        if self.full:
            self.points = np.array(points_cal, dtype=float).reshape(m, n, 3)
            self.marks = np.array(pixels, dtype=float).reshape(m, n, 2)
        else:
            self.points = np.zeros((m, n, 3))
            self.marks = np.zeros((m, n, 2))
            for i, (p, uv) in enumerate(zip(points_cal, pixels)):
                self.points[i, : len(p)] = p
                self.marks[i, : len(p)] = uv
                # Padding repeats the image's first point so that it projects like a real one; its weight is 0.
                self.points[i, len(p) :] = p[0]
                self.marks[i, len(p) :] = uv[0]
        self.rot_a = np.ascontiguousarray(middles[:, :3, :3])
        self.trans_a = np.ascontiguousarray(middles[:, :3, 3])
        # The evaluation works on coordinate planes, (3, M, N) and (2, M, N): each coordinate of all points is
        # contiguous, so every elementwise operation runs over one flat array (gtsam-notes section 5, "column
        # layout"). Plate points are homogeneous so that C_i p is one batched product.
        self._points_h = np.ones((m, 4, n))
        self._points_h[:, :3] = self.points.transpose(0, 2, 1)
        self._marks_planes = np.ascontiguousarray(self.marks.transpose(2, 0, 1))
        self.set_lines_of_sight(camera)
        self._middles_of: np.ndarray | None = None  # rot_a the cached 4 x 4 middles were built from
        self.set_point_weights(self.mask.astype(float))  # per-point weights (robust IRLS); 0 on padding
        self.keep_rows = False  # subclasses that add columns to the rows (intrinsics) set it
        self.eager_jacobians = True
        self.rows: np.ndarray | None = None
        # A plain batch of one block keeps its last rows (its own array, no copy) and the plate poses they were
        # evaluated at: the camera tests' Gram matrix at the solution reads them (IntrinsicsChainBatch.sharing).
        self.last_rows: tuple[np.ndarray, np.ndarray] | None = None
        self._key: tuple | None = None
        self._has_jacobians = False
        self._with_sight = True  # own_fits' steps skip the line-of-sight distances
        # A cost-only evaluation of the plain batch (an LM trial) leaves the line-of-sight distances and the
        # Jacobians' rows to do, from these per-block inputs: done when asked for (an accepted step), never for a
        # rejected trial. None: nothing pending.
        self._stash: list | None = None
        self._pending: tuple | None = None  # (c, x_value, z_value) of the stashed evaluation, its rows not done
        self._sight_pending = False
        self._stashing = False  # (set by _evaluate_error around its evaluation)
        self._compressing = True  # a Gram matrix of the kept rows only (intrinsics) skips the compression
        # The plain batch's last complete evaluation (Jacobians, rows and distances) when an LM trial replaced it:
        # the attributes of _EVALUATION_STATE at that point, restored when the loop asks there again (LM rejected
        # the trials: the measurement of a step that did not move, the information at the final values). None: none
        # (dropped when an accepted trial's rows are done or it is restored: a finished solve keeps none; a
        # kept evaluation is that of its key with the batch's weights and lines of sight, which drop it).
        self._kept: tuple | None = None

    def set_lines_of_sight(self, camera: CameraModel) -> None:
        """The marks' lines of sight through ``camera`` (for the line-of-sight distances; a refined camera has its
        own)."""
        m, n = self.mask.shape
        origins, directions = camera.line_of_sight(self.marks.reshape(-1, 2))
        # (None for a perspective camera, every line through 0: the distances need no origins' planes)
        self._sight_origins: np.ndarray | None = (
            np.ascontiguousarray(origins.reshape(m, n, 3).transpose(2, 0, 1)) if origins.any() else None
        )
        self._sight_directions = np.ascontiguousarray(directions.reshape(m, n, 3).transpose(2, 0, 1))
        self._kept = None  # (its distances are the former lines')

    @property
    def num_images(self) -> int:
        """Number of images (M) in the batch."""
        return len(self.counts)

    # ----------------------------------------------------------------------------------------------- caching
    def set_point_weights(self, weights: np.ndarray) -> None:
        """Per-point weights (M, N) for IRLS; multiplies each point's squared residual. Invalidates the cache."""
        self.point_weights = np.where(self.mask, weights, 0.0)
        self._sqrt_weights = np.sqrt(self.point_weights)
        self._key = None
        self.last_rows = None  # (rows of the former weights)
        self._kept = None

    def _same(self, key, old=None) -> bool:
        """Whether ``key`` is the point of the current evaluation (or of ``old``, another evaluation's key)."""
        old = self._key if old is None else old
        if old is None:
            return False
        if self._both_pose3:  # (the common case written out: the solve asks at every step of its loop)
            return old[0].equals(key[0], 0.0) and old[1].equals(key[1], 0.0)
        for unknown, before, new in zip((self.x, self.z), old, key):
            if unknown.kind == "pose3":
                if not before.equals(new, 0.0):
                    return False
            elif unknown.kind == "reduced" and not np.array_equal(before, new):
                return False
        return True

    def ensure(self, x_value, z_value, jacobians: bool) -> None:
        """Evaluate all images at (x_value, z_value) unless the cache already holds that point."""
        key = (x_value, z_value)
        if self._same(key):
            if self._has_jacobians or not jacobians:
                return
            if self._pending is not None:
                self._finish_rows()  # (the trial's step was accepted: its rows from the stashed evaluation)
                self._has_jacobians = True
                self._kept = None  # (the loop moved on: the former point is not asked for again)
                return
        elif self._kept is not None and self._same(key, self._kept[0]):
            # LM's trials were rejected and the loop asks at its linearisation point again: that point's complete
            # evaluation, kept when the first trial replaced it (the same arrays a new evaluation would compute).
            self.__dict__.update(zip(_EVALUATION_STATE, self._kept))
            self._kept = None
            return
        # gtsam hands callbacks a Values copy that it may free: keep our own copies of the key.
        if self._both_pose3:
            own: tuple = (gtsam.Pose3(x_value), gtsam.Pose3(z_value))
        else:
            own = tuple(
                gtsam.Pose3(v) if u.kind == "pose3" else (None if v is None else np.array(v, dtype=float))
                for u, v in zip((self.x, self.z), key)
            )
        # LM asks for the error at a trial point and, when it accepts the step, linearises at that same point next.
        # The plain batch projects with the pixel Jacobians and keeps what its rows need: an accepted step then
        # adds the rows (no second projection), a rejected trial costs the projection alone. (Subclasses, with
        # evaluations of their own, compute the Jacobians with the error: a whole evaluation is saved per accepted
        # step for a fraction of one.)
        if not jacobians and self.eager_jacobians and type(self) is ChainBatch:
            if self._key is not None and self._has_jacobians and self._pending is None and not self._sight_pending:
                # (a complete evaluation, a linearisation point, replaced by a trial: kept, every array its own)
                self._kept = _kept_state(self.__dict__)
            self._evaluate_error(own[0], own[1])
            self._key = own
            self._has_jacobians = False
            return
        jacobians = jacobians or self.eager_jacobians
        self._evaluate(own[0], own[1], jacobians)
        self._key = own
        self._has_jacobians = jacobians

    def ensure_values(self, values: gtsam.Values, x_key: int, z_key: int, jacobians: bool) -> None:
        """Evaluate all images at the unknowns' values in ``values`` unless the cache already holds that point.

        (Batches whose chain reads more variables, robot poses or intrinsics, read those here too.)
        """
        self.ensure(self.x.values_at(values, x_key), self.z.values_at(values, z_key), jacobians)

    def factors(self, x_key: int, z_key: int) -> list[gtsam.CustomFactor]:
        """One factor per image reading its rows from this batch (:func:`image_factors`)."""
        return image_factors(self, x_key, z_key)

    # ----------------------------------------------------------------------------------------------- maths
    def chain(self, x_value, z_value) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (M, 3, 3) and translations (M, 3) of ``cam_H_cal_i = X A_i Z`` at the given values."""
        c = self.chain_matrices(x_value, z_value)
        return c[:, :3, :3], c[:, :3, 3]

    def chain_matrices(self, x_value, z_value) -> np.ndarray:
        """(M, 4, 4) ``cam_H_cal_i = X A_i Z`` at the given values."""
        if self._middles_of is not self.rot_a:  # (a subclass may replace rot_a / trans_a: robot-pose variables)
            middles = np.zeros((len(self.rot_a), 4, 4))
            middles[:, :3, :3] = self.rot_a
            middles[:, :3, 3] = self.trans_a
            middles[:, 3, 3] = 1.0
            self._middles, self._middles_of = middles, self.rot_a
        return self.x.matrix(x_value) @ self._middles @ self.z.matrix(z_value)

    def _evaluate(self, x_value, z_value, jacobians: bool) -> None:
        c = self.chain_matrices(x_value, z_value)
        self._evaluate_poses(c, jacobians)
        if jacobians:
            self._variable_jacobians(c, x_value, z_value)

    def _evaluate_error(self, x_value, z_value) -> None:
        """The residuals at (x_value, z_value), the line-of-sight distances and the Jacobians' rows stashed
        (:meth:`_finish_sight`, :meth:`_finish_rows`; the same arithmetic as :meth:`_evaluate`'s)."""
        c = self.chain_matrices(x_value, z_value)
        self._stashing = True
        try:
            self._evaluate_poses(c, False)
        finally:
            self._stashing = False
        self._pending = (c, x_value, z_value)
        self._sight_pending = self._with_sight

    def _finish_sight(self) -> None:
        """The stashed evaluation's line-of-sight distances."""
        self._sight_pending = False
        for sl, p_cam, *_ in self._stash or ():
            self._sight_block(sl, p_cam)
        if self._pending is None:
            self._stash = None  # (both done: the kept arrays are freed)

    def _finish_rows(self) -> None:
        """The stashed evaluation's compressed Jacobians (rows, compression, the variables' columns)."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        m, n = self.mask.shape
        self.a_left = np.empty((m, _COMPRESSED_DIM, 6))
        self.b = np.empty((m, _COMPRESSED_DIM))
        self.rows = np.empty((m, 7, 2 * n)) if self.keep_rows else None
        for sl, p_cam, jpix, valid, sqrt_w, res_w in self._stash or ():
            self._rows_block(sl, p_cam, jpix, valid, sqrt_w, res_w)
        if not self._sight_pending:
            self._stash = None  # (both done: the kept arrays are freed)
        self._variable_jacobians(*pending)

    def _variable_jacobians(self, c: np.ndarray, x_value, z_value) -> None:
        """The Jacobians' X and Z columns from the compressed plate-pose ones (``a_left``) at the chain ``c``."""
        # Left (camera-frame) to right perturbations: C Exp(xi_Z) = Exp(Ad(C) xi_Z) C and
        # X Exp(xi_X) A Z = Exp(Ad(X) xi_X) C.
        self.ad_c = adjoints(c)
        # (gtsam's [rot, trans] order, as adjoint(); a free pose's value is the Pose3 whose matrix it would rebuild)
        x_pose = x_value if self.x.kind == "pose3" else gtsam.Pose3(self.x.matrix(x_value))
        self.ad_x = x_pose.AdjointMap()
        self.jx = _tangent_jacobian(self.x, x_value)
        self.jz = _tangent_jacobian(self.z, z_value)
        # (For a free Pose3 the variable is the tangent itself: no product with the identity.)
        ad_x = self.ad_x if self.x.kind == "pose3" or self.jx is None else self.ad_x @ self.jx
        ad_c = self.ad_c if self.z.kind == "pose3" or self.jz is None else self.ad_c @ self.jz
        self.jac_x = None if self.jx is None else np.ascontiguousarray(self.a_left @ ad_x)
        self.jac_z = None if self.jz is None else np.ascontiguousarray(self.a_left @ ad_c)
        self._normal: tuple[np.ndarray, np.ndarray] | None = None

    def variable_maps(self, x_value, z_value) -> np.ndarray:
        """(M, 6, n) per image, d (camera-frame perturbation of ``C_i``) / d (free variables, X first, then Z) at
        the given values: the map the Jacobians' X and Z columns apply to the plate-pose columns (``jac_x = a_left
        @ maps[..., :n_x]``, as :meth:`_evaluate` computes them)."""
        c = self.chain_matrices(x_value, z_value)
        m = len(c)
        cols = []
        if self.x.kind != "constant":
            ad_x = gtsam.Pose3(self.x.matrix(x_value)).AdjointMap()
            jx = ad_x if self.x.kind == "pose3" else ad_x @ self.x.tangent_jacobian(x_value)
            cols.append(np.broadcast_to(jx, (m,) + jx.shape))
        if self.z.kind != "constant":
            ad_c = adjoints(c)
            cols.append(ad_c if self.z.kind == "pose3" else ad_c @ self.z.tangent_jacobian(z_value))
        return np.concatenate(cols, axis=2) if cols else np.zeros((m, 6, 0))

    def evaluate_at_poses(self, cam_H_cal: np.ndarray) -> None:
        """Evaluate every image, with Jacobians, at the plate poses ``cam_H_cal`` (M, 4, 4) instead of the chain's
        (each image's own fit, say); the cache is invalidated."""
        self._key = None
        self._evaluate_poses(np.asarray(cam_H_cal, dtype=float), True)

    def own_fits(self, x_value, z_value, iterations: int = 20, start: np.ndarray | None = None):
        """Each image's own plate pose fit: its marks alone, Gauss-Newton from the chain's ``C_i`` (or, where
        ``start`` (M, 4, 4) has finite values, from its pose: the image's own fit of another solve, the gross-mark
        screen's, which is at or next to the minimum).

        Returns
        -------
        cam_H_cal : (M, 4, 4) float
            The fitted plate poses.
        sq_norms : (M,) float
            Their squared whitened, weighted residuals (the images' floor).

        When the last step is below 1e-12 (rad and length unit), the floor is its linearisation's instead of an
        evaluation more: the sum before the step less what the step explains, ``|r|^2 - |d|^2`` (d the compressed
        system's first six rows: the sum at the new pose but for the step squared times the residuals' curvature,
        far below rounding). The batch's cache is
        invalidated (its arrays are those of its last evaluation, the line-of-sight distances NaN: not computed):
        the next evaluation recomputes the chain.
        """
        if start is None:
            c = self.chain_matrices(x_value, z_value).copy()
        else:
            given = np.logical_and.reduce(np.isfinite(start), axis=(1, 2))
            if len(given) == self.num_images and np.logical_and.reduce(given):  # (every image's start: no chain)
                c = np.array(start, dtype=float)
            else:
                c = self.chain_matrices(x_value, z_value).copy()
                c[given] = start[given]
        self._key = None
        self._with_sight = False  # the steps need no line-of-sight distances
        try:
            for _ in range(iterations):
                self._evaluate_poses(c, True)
                step = -triangular_pinv_solve(self.a_left[:, :6, :], self.b[:, :6])
                c = exp_se3(step) @ c
                if np.maximum.reduce(np.abs(step), axis=None) < 1e-12:  # (np.max's reduction, no wrapper)
                    d = self.b[:, :6]
                    # (at least 0: a fit that explains its marks to rounding must not round below, a review)
                    floor = np.maximum(self.sq_norms - np.einsum("mk,mk->m", d, d), 0.0)
                    break
            else:  # (not converged: the floor where the steps ended)
                self._evaluate_poses(c, False)
                floor = self.sq_norms.copy()
        finally:
            self._with_sight = True
        self.sight_sq = np.full(self.mask.shape, np.nan)  # (the steps computed none: marked not computed)
        self._key = None
        return c, floor

    def _evaluate_poses(self, c: np.ndarray, jacobians: bool) -> None:
        """Residuals (and compressed Jacobians) of every image at the plate poses ``c`` (M, 4, 4); while
        stashing, the residuals only, and what the line-of-sight distances and the rows need kept
        (:meth:`_evaluate_error`)."""
        m, n = self.mask.shape
        stash = self._stashing
        self._stash = [] if stash else None
        self._pending, self._sight_pending = None, False
        self.last_rows, self._rows_at = None, c.copy()
        self._p_cam = np.empty((3, m, n))
        self._sight_sq = np.empty((m, n))
        self.valid = np.empty((m, n), dtype=bool)
        self._residuals = np.empty((2, m, n))  # in sigmas, unweighted
        self.sq_norms = np.empty(m)
        if jacobians:
            self.a_left = np.empty((m, _COMPRESSED_DIM, 6))
            self.b = np.empty((m, _COMPRESSED_DIM))
            self.rows = np.empty((m, 7, 2 * n)) if self.keep_rows else None
        # Blocks of images keep the temporaries in the cache (large numpy temporaries are freshly mapped pages:
        # 3-5x slower, gtsam-notes section 5).
        for start in range(0, m, _BLOCK):
            self._evaluate_block(slice(start, min(m, start + _BLOCK)), c, jacobians, stash)
        self._error_only: np.ndarray | None = None  # (built when a factor's error callback asks: error_only)

    def compressed_systems(self) -> tuple[np.ndarray, np.ndarray]:
        """Per image, the compressed Jacobians at the last point evaluated with Jacobians (whitened, weighted).

        Returns
        -------
        pose : (M, R, 6) float
            With respect to a camera-frame (left) perturbation of the image's plate pose ``C_i``.
        params : (M, R, n) float
            With respect to the free variables (X first, then Z; then the batch's own, e.g. intrinsics).

        Their Gram matrices are those of the full rows: ``pose_i^T params_i = J_C^T J_theta`` of image i, so the
        effect of a per-image pose error on the estimate can be written with them (:mod:`graphcal.budget`).
        """
        if self._pending is not None:
            self._finish_rows()
        return self.a_left, np.concatenate([a for a in (self.jac_x, self.jac_z) if a is not None], axis=2)

    def normal_equations(self) -> tuple[np.ndarray, np.ndarray]:
        """``H = J^T J`` (n, n) and ``g = J^T r`` (n,) of all images at the last point evaluated with Jacobians.

        Over the free variables of X and Z (X first; n = their dimensions), whitened; cached until the next
        evaluation (the optimiser and the stop rule both ask at each point).
        """
        if self._pending is not None:
            self._finish_rows()
        if self._normal is None:
            # One (7M, n) matrix: a single BLAS product instead of a per-image einsum.
            blocks = [a for a in (self.jac_x, self.jac_z) if a is not None]
            n = sum(a.shape[2] for a in blocks)
            j = (np.concatenate(blocks, axis=2) if len(blocks) > 1 else blocks[0]).reshape(-1, n)
            self._normal = (j.T @ j, j.T @ self.b.reshape(-1))
        return self._normal

    def _evaluate_block(self, sl: slice, c: np.ndarray, jacobians: bool, stash: bool = False) -> None:
        """Residuals (and compressed Jacobians) of the images ``sl``, written into the batch's arrays."""
        m = sl.stop - sl.start
        n = self.mask.shape[1]
        p_cam = self._p_cam[:, sl]  # (3, m, N), written by the product (a block of images is contiguous)
        np.matmul(c[sl, :3, :], self._points_h[sl], out=p_cam.transpose(1, 0, 2))
        pix, jpix, valid = self.camera.project_planes(
            p_cam[0].reshape(-1), p_cam[1].reshape(-1), p_cam[2].reshape(-1), jacobians or stash
        )
        res = self._residuals[:, sl]
        np.subtract(pix.reshape(2, m, n), self._marks_planes[:, sl], out=res)
        if self.sigma != 1.0:
            res /= self.sigma
        if valid is None:
            self.valid[sl] = True
        else:
            valid = valid.reshape(m, n)
            self.valid[sl] = valid
            res[:, ~valid] = INVALID_RESIDUAL
        sqrt_w = self._sqrt_weights[sl]
        res_w = res * sqrt_w
        self.sq_norms[sl] = np.einsum("kmn,kmn->m", res_w, res_w)
        if self._stash is not None:
            self._stash.append((sl, p_cam, jpix, valid, sqrt_w, res_w))
            return
        if self._with_sight:
            self._sight_block(sl, p_cam)
        if not jacobians:
            return
        self._rows_block(sl, p_cam, jpix, valid, sqrt_w, res_w)

    def _sight_block(self, sl: slice, p_cam: np.ndarray) -> None:
        # Squared distance from the mark's line of sight (HALCON's error): |d - (d . u) u|^2, d = p_cam - origin
        # (not |d|^2 - (d . u)^2, which cancels to ~1e-9 m at a 0.3 m depth).
        origins = self._sight_origins
        d = p_cam if origins is None else p_cam - origins[:, sl]
        u = self._sight_directions[:, sl]
        perp = d - np.einsum("kmn,kmn->mn", d, u) * u
        self._sight_sq[sl] = np.einsum("kmn,kmn->mn", perp, perp)

    def _rows_block(self, sl: slice, p_cam, jpix, valid, sqrt_w, res_w) -> None:
        """The compressed Jacobians of the images ``sl`` from their camera-frame points and pixel Jacobians."""
        m = sl.stop - sl.start
        n = self.mask.shape[1]
        # Rows of [J r] per image in the camera frame (left perturbation of C_i: d p_cam = w x p_cam + v), laid out
        # (M, 7, 2N) (all u rows, then all v rows) so that the Gram matrix is one contiguous batched product. Row of
        # coordinate k of point j: [p_cam x g, g, r] with g the pixel Jacobian row scaled by sqrt(w) / sigma.
        scale = sqrt_w if valid is None else np.where(valid, sqrt_w, 0.0)
        if self.sigma != 1.0:
            scale = scale / self.sigma
        # The products run on contiguous (2, m, N) planes of one (7, 2, m, N) array, written in place; one strided
        # copy then lays them out per image.
        planes = np.empty((7, 2, m, n))
        np.multiply(
            jpix.reshape(2, 3, m, n), scale, out=planes[3:6].transpose(1, 0, 2, 3)
        )  # g[k, i] = planes[3 + i, k]
        gx, gy, gz = planes[3], planes[4], planes[5]  # g[:, i] = d pixel / d p_cam_i (scaled)
        px, py, pz = p_cam
        np.multiply(py, gz, out=planes[0])
        planes[0] -= pz * gy
        np.multiply(pz, gx, out=planes[1])
        planes[1] -= px * gz
        np.multiply(px, gy, out=planes[2])
        planes[2] -= py * gx
        planes[6] = res_w
        rows = np.ascontiguousarray(planes.transpose(2, 0, 1, 3)).reshape(m, 7, 2 * n)
        if self._compressing:
            # (numpy's batched matmul runs BLAS only on contiguous operands: the transposed copy is cheaper than the
            # strided loop over a view)
            self.a_left[sl], self.b[sl] = compress(rows @ np.ascontiguousarray(rows.transpose(0, 2, 1)))
        if self.rows is not None:
            self.rows[sl] = rows
        elif sl.start == 0 and sl.stop == m == self.mask.shape[0]:  # (one block: its rows kept, not copied)
            self.last_rows = (self._rows_at, rows)

    @property
    def a_c(self) -> np.ndarray:
        """(M, 7, 6) compressed Jacobians with respect to the right-perturbation tangent of each ``C_i``."""
        if self._pending is not None:
            self._finish_rows()
        return self.a_left @ self.ad_c

    @property
    def error_only(self) -> np.ndarray:
        """(M, 7) per image the error vector of its factor without Jacobians: zeros and the residual norm last
        (the same length as the compressed system's ``b``)."""
        if self._error_only is None:
            error = np.zeros((len(self.sq_norms), _COMPRESSED_DIM))
            error[:, -1] = np.sqrt(self.sq_norms)
            self._error_only = error
        return self._error_only

    @error_only.setter
    def error_only(self, value: np.ndarray) -> None:
        self._error_only = value

    @property
    def sight_sq(self) -> np.ndarray:
        """(M, N) squared distances of the transformed plate points from their marks' lines of sight at the last
        evaluated point (length unit squared)."""
        if self._sight_pending:
            self._finish_sight()
        return self._sight_sq

    @sight_sq.setter
    def sight_sq(self, value: np.ndarray) -> None:
        self._sight_sq, self._sight_pending = value, False

    # ----------------------------------------------------------------------------------------------- views
    def line_of_sight_distances(self) -> np.ndarray:
        """(M, N) distance of each transformed plate point from the line of sight of its mark (length unit)."""
        return np.sqrt(self.sight_sq)

    def point_residuals(self, i: int) -> np.ndarray:
        """(N_i, 2) pixel residuals (projected minus measured) of image ``i`` at the last evaluated point."""
        return self._residuals[:, i, : self.counts[i]].T * self.sigma

    @property
    def residuals(self) -> np.ndarray:
        """(M, N, 2) residuals in sigmas (unweighted; padding included) at the last evaluated point (a view)."""
        return self._residuals.transpose(1, 2, 0)

    @property
    def p_cam(self) -> np.ndarray:
        """(M, N, 3) plate points in the camera frame (padding included) at the last evaluated point (a view)."""
        return self._p_cam.transpose(1, 2, 0)


_EYE6 = np.eye(6)
_EYE6.flags.writeable = False


def _tangent_jacobian(unknown: Unknown, value) -> np.ndarray | None:
    """``unknown.tangent_jacobian(value)``; a free Pose3's identity shared (read-only); None for a constant."""
    if unknown.kind == "pose3":
        return _EYE6
    return None if unknown.kind == "constant" else unknown.tangent_jacobian(value)


def triangular_pinv_solve(r: np.ndarray, b: np.ndarray, rcond: float = 1e-12) -> np.ndarray:
    """(M, n) ``pinv(r_i, rcond) @ b_i`` of (M, n, n) square factors (the compressed systems' upper triangles)
    and (M, n), without an SVD where none is needed: when ``||r||_F ||r^-1||_F`` (at least the 2-norm condition
    number) is below ``1 / rcond`` for every image, no singular value falls under the pseudo-inverse's cut-off
    and it is the inverse; otherwise the pseudo-inverse itself."""
    try:  # (numpy.linalg.inv's gufunc without its wrapper: the same bits)
        inverse = _linalg.inv(r)
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is not None:
        # (Frobenius norms as np.linalg.norm computes them, without its wrapper)
        condition = np.sqrt(np.add.reduce(r * r, axis=(1, 2))) * np.sqrt(np.add.reduce(inverse * inverse, axis=(1, 2)))
        if np.logical_and.reduce(condition < 1.0 / rcond):  # (False for NaN: the pseudo-inverse then)
            return (inverse @ b[:, :, None])[:, :, 0]
    return (np.linalg.pinv(r, rcond=rcond) @ b[:, :, None])[:, :, 0]


def compress(gram: np.ndarray, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Per image, (A (n+1, n), b (n+1,)) with A^T A = J^T J, A^T b = J^T r, b^T b = r^T r, from the Gram of [J r]."""
    try:
        # The Cholesky factor R of the whole Gram matrix (R^T R = [J r]^T [J r]) is the answer: A = R[:, :n],
        # b = R[:, n]. It fails only when the residual is (numerically) explained exactly, or J is singular.
        upper = _linalg.cholesky(gram).transpose(0, 2, 1)
        return upper[:, :, :n], np.ascontiguousarray(upper[:, :, n])
    except np.linalg.LinAlgError:
        pass
    m = len(gram)
    jtj = gram[:, :n, :n]
    jtr = gram[:, :n, n]
    rtr = gram[:, n, n]
    a = np.zeros((m, n + 1, n))
    b = np.zeros((m, n + 1))
    try:
        low = np.linalg.cholesky(jtj)
        ok = np.ones(m, dtype=bool)
    except np.linalg.LinAlgError:
        low = np.zeros_like(jtj)
        ok = np.zeros(m, dtype=bool)
        for i in range(m):
            try:
                low[i] = np.linalg.cholesky(jtj[i])
                ok[i] = True
            except np.linalg.LinAlgError:
                pass
    if ok.any():
        d = np.linalg.solve(low[ok], jtr[ok][:, :, None])[:, :, 0]
        a[ok, :n, :] = low[ok].transpose(0, 2, 1)
        b[ok, :n] = d
    bad = np.flatnonzero(~ok)
    if len(bad):
        # Rank-deficient images (too few valid points, or more columns than one image determines: the camera's
        # parameters): a symmetric square root keeps the identities exact. (Batched: each image's own LAPACK
        # call, as one at a time.)
        lam, vec = np.linalg.eigh(jtj[bad])
        lam = np.clip(lam, 0.0, None)
        a[bad, :n, :] = np.sqrt(lam)[:, :, None] * vec.transpose(0, 2, 1)
        inverse = np.linalg.pinv(a[bad, :n, :].transpose(0, 2, 1))
        for row, image in enumerate(bad.tolist()):
            b[image, :n] = inverse[row] @ jtr[image]
    b[:, n] = np.sqrt(np.clip(rtr - np.einsum("mk,mk->m", b[:, :n], b[:, :n]), 0.0, None))
    return a, b


def image_factors(batch: ChainBatch, x_key: int, z_key: int) -> list[gtsam.CustomFactor]:
    """One ``gtsam.CustomFactor`` per image, reading its rows from ``batch``.

    The factors' keys are those of the non-constant unknowns, X first. Each factor's error is the 7-vector of the
    compressed system (whitened: unit noise model), so ``0.5 * |e|^2`` is half the image's squared residual
    norm in sigmas.
    """
    x, z = batch.x, batch.z
    keys = [k for k, u in ((x_key, x), (z_key, z)) if u.kind != "constant"]
    if not keys:
        return []
    noise = gtsam.noiseModel.Unit.Create(_COMPRESSED_DIM)
    factors = []
    for i in range(batch.num_images):
        factors.append(gtsam.CustomFactor(noise, keys, _error_function(batch, i, x_key, z_key)))
    return factors


def _error_function(batch: ChainBatch, i: int, x_key: int, z_key: int):
    x, z = batch.x, batch.z
    if x.kind == "pose3" and z.kind == "pose3":
        return _pose3_error_function(batch, i, x_key, z_key)

    def error(this, values, jacobians):
        xv = x.values_at(values, x_key)
        zv = z.values_at(values, z_key)
        batch.ensure(xv, zv, jacobians is not None)
        if jacobians is None:
            return batch.error_only[i]
        # Assign whole arrays of the exact shape: in-place writes or wrong row counts segfault gtsam.
        k = 0
        if x.kind != "constant":
            jacobians[k] = batch.jac_x[i]
            k += 1
        if z.kind != "constant":
            jacobians[k] = batch.jac_z[i]
        return batch.b[i]

    return error


def _pose3_error_function(batch: ChainBatch, i: int, x_key: int, z_key: int):
    """The common case, both unknowns free Pose3: the cache test written out (it runs once per factor call)."""

    def error(this, values, jacobians):
        xv = values.atPose3(x_key)
        zv = values.atPose3(z_key)
        key = batch._key
        hit = key is not None and key[0].equals(xv, 0.0) and key[1].equals(zv, 0.0)
        if not hit or (jacobians is not None and not batch._has_jacobians):
            batch.ensure(xv, zv, jacobians is not None)
        if jacobians is None:
            return batch.error_only[i]
        jacobians[0] = batch.jac_x[i]
        jacobians[1] = batch.jac_z[i]
        return batch.b[i]

    return error
