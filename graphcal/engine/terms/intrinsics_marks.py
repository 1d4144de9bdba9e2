"""Camera intrinsics in the graph: refine focal length, principal point and distortion with the hand-eye poses.

The refined intrinsics are one ``Vector`` variable of scaled increments ``v``: parameter ``c_k = c0_k + s_k v_k``
with a scale ``s_k`` per parameter (its prior sigma when one is given, else a typical uncertainty), so that LM's
damping sees comparable numbers. With priors from a previous camera calibration, ``v`` has a unit Gaussian prior.

Each image's factor then depends on ``C_i`` (6) and the intrinsics (k): its rows ``[J_C J_K r]`` are compressed to
the (7 + k)-row triangular factor of their Gram matrix, exactly as the 7-row compression of
:mod:`graphcal.engine.chain_batch`.
The Jacobian of the pixels with respect to the intrinsics is the camera model's analytic one
(:meth:`graphcal.cameras.CameraModel.parameter_jacobian_planes`, :mod:`graphcal.cameras.parameter_jacobians`);
a model without one gets central differences of its own projection (step 1e-6 of the scale, two projections per
parameter), so every camera model that lists its parameters works.

Whether the data support the refinement is for leave-one-image-out prediction to say
(:func:`graphcal.validation.leave_one_out` with ``refine_intrinsics=...``).
"""

from __future__ import annotations

from typing import Any

import gtsam
import numpy as np

from graphcal.cameras import (
    CameraModel,
    DivisionCamera,
    PinholeCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
)
from graphcal.engine.chain_batch import _COMPRESSED_DIM, ChainBatch, compress
from graphcal.engine.keys import INTRINSICS_KEY
from graphcal.engine.terms.base import Unknowns
from graphcal.engine.terms.marks import MarksTerm
from graphcal.errors import InputError

__all__ = [
    "refinable_parameters",
    "IntrinsicsModel",
    "IntrinsicsChainBatch",
    "IntrinsicsMarksTerm",
    "INTRINSICS_KEY",
]

# Parameters that can be refined, per model, with a typical uncertainty used as scale when no prior is given.
# (Sx, Sy are not refined: only Focus / Sx matters for a perspective camera, and they are fixed together.)
_REFINABLE: dict[type, dict[str, tuple[str, float]]] = {
    DivisionCamera: {"focus": ("rel", 1e-3), "kappa": ("abs", 50.0), "cx": ("abs", 1.0), "cy": ("abs", 1.0)},
    PolynomialCamera: {
        "focus": ("rel", 1e-3), "k1": ("abs", 50.0), "k2": ("abs", 1e5), "k3": ("abs", 1e8),
        "p1": ("abs", 0.1), "p2": ("abs", 0.1), "cx": ("abs", 1.0), "cy": ("abs", 1.0),
    },
    TelecentricDivisionCamera: {
        "magnification": ("rel", 1e-3), "kappa": ("abs", 50.0), "cx": ("abs", 1.0), "cy": ("abs", 1.0),
    },
    TelecentricPolynomialCamera: {
        "magnification": ("rel", 1e-3), "k1": ("abs", 50.0), "k2": ("abs", 1e5), "k3": ("abs", 1e8),
        "p1": ("abs", 0.1), "p2": ("abs", 0.1), "cx": ("abs", 1.0), "cy": ("abs", 1.0),
    },
    PinholeCamera: {
        "fx": ("abs", 1.0), "fy": ("abs", 1.0), "cx": ("abs", 1.0), "cy": ("abs", 1.0),
        "k1": ("abs", 0.01), "k2": ("abs", 0.01), "p1": ("abs", 1e-3), "p2": ("abs", 1e-3), "k3": ("abs", 0.01),
    },
}  # fmt: skip


def _model(camera: CameraModel) -> type:
    for cls in _REFINABLE:
        if type(camera) is cls:
            return cls
    raise InputError("camera", f"refining the intrinsics of a {type(camera).__name__} is not supported")


def refinable_parameters(camera: CameraModel) -> tuple[str, ...]:
    """The names of the parameters of ``camera`` that :func:`graphcal.calibrate` can refine."""
    return tuple(_REFINABLE[_model(camera)])


class IntrinsicsModel:
    """The map between the intrinsics variable ``v`` and a camera model.

    Parameters
    ----------
    camera : CameraModel
        The start camera.
    names : sequence of str
        Parameters to refine (see :func:`refinable_parameters`).
    sigmas : dict, optional
        Prior standard deviation per refined parameter (its units); those given are also the scales.
    """

    def __init__(self, camera: CameraModel, names, sigmas: dict | None = None):
        allowed = _REFINABLE[_model(camera)]
        names = tuple(names)
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise InputError("refine_intrinsics", f"unknown or no parameters {bad}; choose from {list(allowed)}")
        sigmas = dict(sigmas or {})
        extra = set(sigmas) - set(names)
        if extra:
            raise InputError("intrinsics_sigmas", f"names parameters that are not refined: {sorted(extra)}")
        for n, v in sigmas.items():
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"intrinsics_sigmas[{n!r}]", f"must be > 0, got {v!r}")
        self.camera0 = camera
        self.names = names
        start = camera.parameters()
        self.start = np.array([float(start[n]) for n in names])
        scales = []
        for n, c0 in zip(names, self.start):
            kind, value = allowed[n]
            scales.append(sigmas.get(n, value * abs(c0) if kind == "rel" else value))
        self.scales = np.array(scales)
        self.sigmas = sigmas

    @property
    def dim(self) -> int:
        """Number of refined parameters (k)."""
        return len(self.names)

    def camera(self, v) -> CameraModel:
        """The camera model for the scaled increments ``v`` (k,)."""
        values = self.start + self.scales * np.asarray(v, dtype=float)
        return self.camera0.with_parameters(**dict(zip(self.names, values)))

    def parameters(self, v) -> dict:
        """The refined parameters by name."""
        return dict(zip(self.names, self.start + self.scales * np.asarray(v, dtype=float)))

    def prior_factor(self):
        """A unit-Gaussian prior on the increments of the parameters that have a sigma (None if none has)."""
        if not self.sigmas:
            return None
        # Parameters without a prior get a vanishing one (sigma 1e6 scales).
        sig = np.array([1.0 if n in self.sigmas else 1e6 for n in self.names])
        return gtsam.PriorFactorVector(INTRINSICS_KEY, np.zeros(self.dim), gtsam.noiseModel.Diagonal.Sigmas(sig))


# Images per block of the Gram matrices' products (:meth:`IntrinsicsChainBatch._gram`).
_GRAM_BLOCK = 32


class IntrinsicsChainBatch(ChainBatch):
    """A ChainBatch whose camera is a variable (key :data:`INTRINSICS_KEY`)."""

    # (plate poses, rows) of the plain batch this one shares (:meth:`sharing`), read by the next gram_at_poses
    _shared_rows: tuple[np.ndarray, np.ndarray] | None = None
    # The last block's rows of the last Gram matrix, spent (:meth:`_rows_buffer`): a caller may hand it to another
    # batch of the same images for its Gram matrix.
    scratch: np.ndarray | None = None

    def __init__(self, model: IntrinsicsModel, middles, points_cal, pixels, x, z, pixel_sigma):
        super().__init__(model.camera0, middles, points_cal, pixels, x, z, pixel_sigma)
        self.keep_rows = True
        self.model = model
        self._v = np.zeros(model.dim)  # the start camera
        self._stepped: tuple | None = None  # (key, cameras) of _stepped_cameras

    @classmethod
    def sharing(cls, batch: ChainBatch, model: IntrinsicsModel) -> IntrinsicsChainBatch:
        """An intrinsics batch of the marks of the plain ``batch`` (whose camera is ``model.camera0``) at the start
        camera, sharing the arrays ``batch`` holds of its marks (points, pixels, weights, lines of sight; read
        only) instead of building them again. Its evaluations allocate arrays of their own: ``batch`` stays as it
        was."""
        out = cls.__new__(cls)
        out.__dict__.update(batch.__dict__)
        out.keep_rows = True
        out.rows = None
        out.last_rows = None
        # The plain batch's rows at its last plate poses (the solve's solution, as a rule), complete: the Gram
        # matrix at those poses reads them instead of evaluating them again (the same rows: the same arithmetic
        # on the same arrays).
        out._shared_rows = batch.last_rows if batch._pending is None else None
        out.model = model
        out._v = np.zeros(model.dim)
        out._stepped = None
        out._key = None
        out._has_jacobians = False
        return out

    def ensure_values(self, values: gtsam.Values, x_key: int, z_key: int, jacobians: bool) -> None:
        """Evaluate all images at the poses and intrinsics in ``values`` unless the cache holds them."""
        v = np.asarray(values.atVector(INTRINSICS_KEY), dtype=float)
        if not np.array_equal(v, self._v):
            self._key = None
            self._v = v.copy()
            self.camera = self.model.camera(v)
            self.set_lines_of_sight(self.camera)  # (HALCON's error is measured along the refined camera's)
        self.ensure(self.x.values_at(values, x_key), self.z.values_at(values, z_key), jacobians)

    def factors(self, x_key: int, z_key: int) -> list:
        """One factor per image on (X, Z, intrinsics) (:func:`intrinsics_image_factors`)."""
        return intrinsics_image_factors(self, x_key, z_key)

    def compressed_systems(self) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`ChainBatch.compressed_systems`, the parameters being X, Z and then the intrinsics."""
        params = [a for a in (self.jac_x, self.jac_z) if a is not None] + [self.jac_k]
        return self.a_pose, np.concatenate(params, axis=2)

    def _evaluate(self, x_value, z_value, jacobians: bool) -> None:
        super()._evaluate(x_value, z_value, jacobians)
        if not jacobians:
            return
        a_pose = self.a_pose
        self.jac_x = None if self.jx is None else np.ascontiguousarray(a_pose @ (self.ad_x @ self.jx))
        self.jac_z = None if self.jz is None else np.ascontiguousarray(a_pose @ (self.ad_c @ self.jz))

    def _stepped_cameras(self, h: float) -> list:
        """Per refined parameter j, the cameras at ``v + h e_j`` and ``v - h e_j`` (the central differences'),
        built once per ``v`` (an evaluation at other plate poses reuses them)."""
        key = (self._v.tobytes(), h)
        if self._stepped is None or self._stepped[0] != key:
            k = self.model.dim
            cameras = []
            for j in range(k):
                e = np.zeros(k)
                e[j] = h
                cameras.append((self.model.camera(self._v + e), self.model.camera(self._v - e)))
            self._stepped = (key, cameras)
        return self._stepped[1]

    def gram_at_poses(self, cam_H_cal: np.ndarray) -> np.ndarray:
        """(M, 7 + k, 7 + k) per image, the Gram matrix of its rows [plate pose (camera frame), camera parameters,
        residual] at the plate poses ``cam_H_cal`` (M, 4, 4) (each image's own fit, say), without compressing
        them; the cache is invalidated."""
        self._key = None
        cam_H_cal = np.asarray(cam_H_cal, dtype=float)
        shared, self._shared_rows = self._shared_rows, None
        if shared is not None and np.array_equal(shared[0], cam_H_cal):
            # The plain batch's rows at these poses, with its points, validity and weights (the arrays this batch
            # shares with it, read only); the compressed systems and distances, not this batch's, marked not
            # computed in arrays of its own.
            m, n = self.mask.shape
            self.rows = shared[1]
            self.a_left, self.b = np.full((m, _COMPRESSED_DIM, 6), np.nan), np.full((m, _COMPRESSED_DIM), np.nan)
            self.sight_sq = np.full((m, n), np.nan)
            return self._gram()
        # The plain rows only: no compression, no line-of-sight distances (what those would have filled in is
        # marked not computed).
        self._with_sight, self._compressing = False, False
        try:
            super()._evaluate_poses(cam_H_cal, True)
        finally:
            self._with_sight, self._compressing = True, True
        self.a_left.fill(np.nan)
        self.b.fill(np.nan)
        self.sight_sq.fill(np.nan)
        return self._gram()

    def _gram(self) -> np.ndarray:
        """The Gram matrix of [J_L J_K r] (camera-frame pose columns, intrinsics, residual) at the plate poses the
        plain batch's rows were last evaluated at. (In blocks of images: the rows of hundreds of images at once
        are megabytes of fresh temporaries, several times slower per image than a block that stays in the
        cache; each image's products are its own either way.)"""
        assert self.rows is not None  # (keep_rows: the parent's rows are kept for these columns)
        m, n = self.mask.shape
        k = self.model.dim
        gram = np.empty((m, 7 + k, 7 + k))
        differenced = None  # (a camera model without the analytic Jacobian: all images' columns at once)
        for start in range(0, m, _GRAM_BLOCK):
            sl = slice(start, min(m, start + _GRAM_BLOCK))
            size = sl.stop - sl.start
            root = self._sqrt_weights[sl]  # (the square roots of the point weights, as the rows were scaled)
            valid = self.valid[sl]
            root = root if valid.all() else np.where(valid, root, 0.0)
            if self.sigma != 1.0:
                root = root / self.sigma
            # The rows [J_L J_K r] written in place: the parent's pose rows and residual around the camera's
            # columns (no copies of the columns in between: fresh temporaries are what these products cost).
            rows = self._rows_buffer(size, 7 + k, 2 * n)
            rows[:, :6] = self.rows[sl, :6]
            rows[:, -1] = self.rows[sl, 6]
            planes = self._intrinsics_planes(sl) if differenced is None else None
            if planes is not None:  # (k, 2, size N): d c / d v scaled, then by the point's root weight
                if not np.logical_and.reduce(root == 1.0, axis=None):  # (a weight of one leaves them as they are)
                    planes *= root.reshape(-1)
                rows.reshape(size, 7 + k, 2, n)[:, 6 : 6 + k] = planes.reshape(k, 2, size, n).transpose(2, 0, 1, 3)
            else:
                differenced = self._differenced_columns() if differenced is None else differenced
                jk = differenced[sl]
                jk *= np.concatenate([root, root], axis=1)[:, None, :]  # (all u rows of an image, then all v rows)
                rows[:, 6 : 6 + k] = jk
            np.matmul(rows, rows.transpose(0, 2, 1), out=gram[sl])
        return gram

    def _rows_buffer(self, *shape: int) -> np.ndarray:
        """An array for a block's rows [J_L J_K r]: the one ``scratch`` holds where its shape is that (another
        batch's, whose Gram matrix is formed: its rows are spent), else a new one, kept as this batch's
        ``scratch``. (The camera tests form two Gram matrices one after the other: the second writes its rows where
        the first's were, in memory the cache holds, instead of fresh pages.)"""
        rows = self.scratch
        if rows is None or rows.shape != shape:
            rows = np.empty(shape)
        self.scratch = rows
        return rows

    def _intrinsics_planes(self, sl: slice = slice(None)) -> np.ndarray | None:
        """(k, 2, m N) d pixel / d v at the points of the images ``sl`` (u and v planes, the points in the batch's
        order), from the camera's analytic parameter Jacobian; None if the camera model has none."""
        p = self._p_cam[:, sl]
        planes = self.camera.parameter_jacobian_planes(
            p[0].reshape(-1), p[1].reshape(-1), p[2].reshape(-1), self.model.names
        )
        if planes is None:
            return None
        # d c / d v = the scales; a scale of one leaves its parameter's columns as they are (only the span from the
        # first to the last other scale is multiplied: the same products).
        other_scales = np.flatnonzero(self.model.scales != 1.0)
        if len(other_scales):
            span = slice(int(other_scales[0]), int(other_scales[-1]) + 1)
            planes[span] *= self.model.scales[span, None, None]
        return planes

    def _intrinsics_columns(self, sl: slice = slice(None)) -> np.ndarray | None:
        """(m, k, 2N) d pixel / d v at the points of the images ``sl`` (all u rows of an image, then all v rows),
        from the camera's analytic parameter Jacobian; None if the camera model has none."""
        planes = self._intrinsics_planes(sl)
        if planes is None:
            return None
        n = self.mask.shape[1]
        k, m = self.model.dim, planes.shape[2] // n
        return planes.reshape(k, 2, m, n).transpose(2, 0, 1, 3).reshape(m, k, 2 * n)  # (a copy: the rows' layout)

    def _differenced_columns(self) -> np.ndarray:
        """As :meth:`_intrinsics_columns`, by central differences of the camera's projection (step 1e-6 of the
        scale): every camera model that lists its parameters works, at two projections per parameter."""
        m, n = self.mask.shape
        flat = self.p_cam.reshape(-1, 3)
        jk = np.zeros((m, self.model.dim, 2 * n))
        h = 1e-6
        for j, (plus_camera, minus_camera) in enumerate(self._stepped_cameras(h)):
            plus = plus_camera.project(flat, check=False)
            minus = minus_camera.project(flat, check=False)
            # The batch's row order: all u rows of an image, then all v rows.
            jk[:, j, :] = ((plus - minus) / (2 * h)).reshape(m, n, 2).transpose(0, 2, 1).reshape(m, 2 * n)
        return jk

    def _evaluate_poses(self, c: np.ndarray, jacobians: bool) -> None:
        super()._evaluate_poses(c, jacobians)
        if not jacobians:
            return
        m, k = self.mask.shape[0], self.model.dim
        # The rows [J_L J_K r], compressed to 7 + k rows.
        gram = self._gram()
        a, b = compress(gram, 6 + k)
        # (The leading 6 rows of b are the plain batch's: a Cholesky factor's first block ignores later columns.)
        self.a_pose = a[:, :, :6]
        self.b = b
        self.jac_k = np.ascontiguousarray(a[:, :, 6:])
        self.error_only = np.zeros((m, 7 + k))
        self.error_only[:, -1] = np.sqrt(self.sq_norms)


class IntrinsicsMarksTerm(MarksTerm):
    """The marks with the camera's intrinsics refined: one vector variable of scaled increments (key
    :data:`INTRINSICS_KEY`), with a unit prior on those that have a prior sigma.

    Parameters
    ----------
    model : IntrinsicsModel
        Which parameters are refined, their scales and priors; its ``camera0`` is the start camera.
    middles, points_cal, pixels, pixel_sigma, point_weights
        As for :class:`graphcal.engine.terms.marks.MarksTerm`.
    """

    plain = False

    def __init__(self, model: IntrinsicsModel, middles, points_cal, pixels, pixel_sigma=1.0, point_weights=None):
        super().__init__(model.camera0, middles, points_cal, pixels, pixel_sigma, point_weights)
        self.model = model
        self._prior = gtsam.NonlinearFactorGraph()
        prior = model.prior_factor()
        if prior is not None:
            self._prior.add(prior)

    def _make_batch(self, unknowns: Unknowns) -> ChainBatch:
        return IntrinsicsChainBatch(
            self.model, self._middles, self.points_cal, self.pixels, unknowns.x, unknowns.z, self.pixel_sigma
        )

    def variables(self) -> dict[int, Any]:
        """The intrinsics' increments, starting at zero (the start camera)."""
        return {INTRINSICS_KEY: np.zeros(self.model.dim)}

    def factors(self) -> list:
        """The prior (if any), then the per-image projection factors on (X, Z, intrinsics)."""
        return self.cost_factors() + super().factors()

    @property
    def num_residuals(self) -> int:
        """Two per mark, and the prior's rows."""
        return super().num_residuals + sum(self._prior.at(i).dim() for i in range(self._prior.size()))

    def cost_factors(self) -> list:
        """The intrinsics' prior, if any."""
        return [self._prior.at(i) for i in range(self._prior.size())]

    def refined(self, values: gtsam.Values) -> dict:
        """The refined parameters by name (their units) at ``values``."""
        return self.model.parameters(np.asarray(values.atVector(INTRINSICS_KEY), dtype=float))


def intrinsics_image_factors(batch: IntrinsicsChainBatch, x_key: int, z_key: int) -> list:
    """One factor per image on (X, Z, intrinsics) (constants left out)."""
    noise = gtsam.noiseModel.Unit.Create(7 + batch.model.dim)
    keys = [k for k, u in ((x_key, batch.x), (z_key, batch.z)) if u.kind != "constant"] + [INTRINSICS_KEY]
    return [gtsam.CustomFactor(noise, keys, _error_function(batch, i, x_key, z_key)) for i in range(batch.num_images)]


def _error_function(batch: IntrinsicsChainBatch, i: int, x_key: int, z_key: int):
    def error(this, values, jacobians):
        batch.ensure_values(values, x_key, z_key, jacobians is not None)
        if jacobians is None:
            e = np.zeros(7 + batch.model.dim)
            e[-1] = np.sqrt(batch.sq_norms[i])
            return e
        k = 0
        if batch.x.kind != "constant":
            jacobians[k] = batch.jac_x[i]
            k += 1
        if batch.z.kind != "constant":
            jacobians[k] = batch.jac_z[i]
            k += 1
        jacobians[k] = batch.jac_k[i]
        return batch.b[i]

    return error
