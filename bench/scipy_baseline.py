"""The speed baseline of bench/speed.py: the same hand-eye problem solved by scipy's MINPACK LM with analytic Jacobians.

This is a benchmark baseline, not a second solver of the library. It minimises exactly what graphcal minimises,

    sum_ij |r_ij|^2,   r_ij = (project(C_i p_ij) - m_ij) / sigma,   C_i = X @ A_i @ Z

with the same camera model's ``project`` / ``project_with_jacobian`` and the same treatment of points that cannot
be projected (residual ``graphcal.engine.chain_batch.INVALID_RESIDUAL``, zero Jacobian rows), but its maths is
written out here independently of :mod:`graphcal.engine.chain_batch`:

* Parameters: 12 numbers ``theta = [w_X, v_X, w_Z, v_Z]`` with ``X = X0 @ [Exp(w_X), v_X]`` and
  ``Z = Z0 @ [Exp(w_Z), v_Z]`` (``[R, t]`` a rigid transform; rotation vector in radians, translation in the
  problem's length unit). ``theta = 0`` is the start value.
* Jacobian, exact at any ``theta``: ``Exp(w + dw) = Exp(w) Exp(Jr(w) dw)`` with the SO(3) right Jacobian ``Jr``, so a
  change ``(dw, dv)`` moves the pose by the right perturbation ``[Jr(w) dw, Exp(w)^T dv]``. The derivative of a
  residual row with respect to a right perturbation ``[omega, rho]`` of X is ``[q x h, h]`` with
  ``q = A_i Z p`` (the point in X's source frame) and ``h = dpix/dp_cam R_X / sigma``; with respect to one of Z it
  is ``[p x g, g]`` with ``g = dpix/dp_cam R_C / sigma``.

The Jacobian is checked against central finite differences by :func:`jacobian_check` (bench/speed.py prints it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from graphcal.engine.chain_batch import INVALID_RESIDUAL

__all__ = ["so3_exp", "so3_right_jacobian", "ChainLeastSquares", "BaselineResult", "jacobian_check"]


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def so3_exp(w) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (Rodrigues), series near 0."""
    w = np.asarray(w, dtype=float)
    t2 = float(w @ w)
    k = _skew(w)
    if t2 < 1e-12:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = np.sqrt(t2)
        a, b = np.sin(t) / t, (1.0 - np.cos(t)) / t2
    return np.eye(3) + a * k + b * (k @ k)


def so3_right_jacobian(w) -> np.ndarray:
    """Right Jacobian ``Jr(w)`` of SO(3): ``Exp(w + dw) = Exp(w) Exp(Jr(w) dw)`` to first order."""
    w = np.asarray(w, dtype=float)
    t2 = float(w @ w)
    k = _skew(w)
    if t2 < 1e-12:
        a, b = 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        t = np.sqrt(t2)
        a, b = (1.0 - np.cos(t)) / t2, (t - np.sin(t)) / (t2 * t)
    return np.eye(3) - a * k + b * (k @ k)


def _cross_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out[..., :] = a x b over the last axis (written out: np.cross is slow on small trailing axes)."""
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True)
class BaselineResult:
    x_matrix: np.ndarray
    z_matrix: np.ndarray
    theta: np.ndarray
    cost: float  # sum of squared residuals (in sigmas), i.e. 2 * scipy's cost
    nfev: int
    njev: int
    status: int
    message: str


class ChainLeastSquares:
    """The chain problem as residual and Jacobian functions of 12 parameters, for ``scipy.optimize.least_squares``.

    Parameters
    ----------
    camera : graphcal.cameras.CameraModel
    middles : (M, 4, 4) float
        Chain constants ``A_i``.
    points_cal, pixels : sequences of (N_i, 3) and (N_i, 2) float
        Plate points and their marks per image (images may have different point counts).
    x0, z0 : (4, 4) float
        Start values of X and Z (``theta = 0``).
    pixel_sigma : float
    """

    def __init__(
        self,
        camera,
        middles: np.ndarray,
        points_cal: Sequence[np.ndarray],
        pixels: Sequence[np.ndarray],
        x0: np.ndarray,
        z0: np.ndarray,
        pixel_sigma: float = 1.0,
    ):
        self.camera = camera
        self.sigma = float(pixel_sigma)
        m = len(points_cal)
        counts = np.array([len(p) for p in points_cal])
        n = int(counts.max())
        self.mask = np.arange(n)[None, :] < counts[:, None]
        self.points = np.zeros((m, n, 3))
        self.marks = np.zeros((m, n, 2))
        for i, (p, uv) in enumerate(zip(points_cal, pixels)):
            self.points[i, : len(p)] = p
            self.marks[i, : len(p)] = uv
            self.points[i, len(p) :] = p[0]
            self.marks[i, len(p) :] = uv[0]
        self.ragged = not self.mask.all()
        self.rot_a = np.ascontiguousarray(np.asarray(middles, dtype=float)[:, :3, :3])
        self.trans_a = np.ascontiguousarray(np.asarray(middles, dtype=float)[:, :3, 3])
        self.x0 = np.asarray(x0, dtype=float)
        self.z0 = np.asarray(z0, dtype=float)
        self.points_rows = np.repeat(self.points, 2, axis=1)  # (M, 2N, 3): one row per residual coordinate
        self._jac = np.empty((m, 2 * n, 12))

    # ------------------------------------------------------------------------------------------- parameters
    @staticmethod
    def _pose(h0: np.ndarray, w: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ew = so3_exp(w)
        return h0[:3, :3] @ ew, h0[:3, 3] + h0[:3, :3] @ v, ew

    def poses(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(X, Z) as (4, 4) for the parameter vector ``theta``."""
        theta = np.asarray(theta, dtype=float)
        out = []
        for h0, w, v in ((self.x0, theta[0:3], theta[3:6]), (self.z0, theta[6:9], theta[9:12])):
            r, t, _ = self._pose(h0, w, v)
            h = np.eye(4)
            h[:3, :3], h[:3, 3] = r, t
            out.append(h)
        return out[0], out[1]

    def _points(self, theta):
        rx, tx, ex = self._pose(self.x0, theta[0:3], theta[3:6])
        rz, tz, ez = self._pose(self.z0, theta[6:9], theta[9:12])
        rot_az = self.rot_a @ rz  # (M, 3, 3)
        trans_az = self.rot_a @ tz + self.trans_a  # (M, 3)
        q = np.matmul(self.points, rot_az.transpose(0, 2, 1)) + trans_az[:, None, :]  # A_i Z p, (M, N, 3)
        p_cam = q @ rx.T + tx
        return rx, ex, ez, rot_az, q, p_cam

    # ------------------------------------------------------------------------------------------- functions
    def residuals(self, theta) -> np.ndarray:
        """(2 * sum N_i,) whitened residuals, image by image, point by point, (x, y)."""
        theta = np.asarray(theta, dtype=float)
        _, _, _, _, _, p_cam = self._points(theta)
        flat = p_cam.reshape(-1, 3)
        pix = self.camera.project(flat, check=False)
        valid = self.camera.valid_mask(flat).reshape(self.mask.shape)
        res = (pix.reshape(self.mask.shape + (2,)) - self.marks) / self.sigma
        res[~valid] = INVALID_RESIDUAL
        return res[self.mask].ravel() if self.ragged else res.ravel()

    def jacobian(self, theta) -> np.ndarray:
        """(2 * sum N_i, 12) exact derivative of :meth:`residuals` with respect to ``theta``."""
        theta = np.asarray(theta, dtype=float)
        m, n = self.mask.shape
        rx, ex, ez, rot_az, q, p_cam = self._points(theta)
        flat = p_cam.reshape(-1, 3)
        _, jpix = self.camera.project_with_jacobian(flat, check=False)
        valid = self.camera.valid_mask(flat)
        jpix = jpix / self.sigma
        jpix[~valid] = 0.0
        jpix = jpix.reshape(m, 2 * n, 3)  # rows of d(pixel)/d(p_cam), one per residual coordinate
        jac = self._jac
        # X: right perturbation [omega, rho] of X moves p_cam by R_X (omega x q + rho).
        h = jpix @ rx  # (M, 2N, 3)
        q_rows = np.repeat(q, 2, axis=1)
        _cross_rows(q_rows, h, jac[:, :, 0:3])
        jac[:, :, 3:6] = h
        # Z: right perturbation of Z moves p_cam by R_C (omega x p + rho), R_C = R_X A_i R_Z.
        g = np.matmul(jpix, rx @ rot_az)  # (M, 2N, 3)
        _cross_rows(self.points_rows, g, jac[:, :, 6:9])
        jac[:, :, 9:12] = g
        # Chain rule to theta: d(tangent)/d(w, v) = blockdiag(Jr(w), Exp(w)^T).
        jrx = so3_right_jacobian(theta[0:3])
        jrz = so3_right_jacobian(theta[6:9])
        flatjac = jac.reshape(-1, 12)
        out = np.empty_like(flatjac)
        out[:, 0:3] = flatjac[:, 0:3] @ jrx
        out[:, 3:6] = flatjac[:, 3:6] @ ex.T
        out[:, 6:9] = flatjac[:, 6:9] @ jrz
        out[:, 9:12] = flatjac[:, 9:12] @ ez.T
        if self.ragged:
            return out.reshape(m, 2 * n, 12)[np.repeat(self.mask, 2, axis=1)]
        return out

    # ------------------------------------------------------------------------------------------- solve
    def solve(
        self,
        *,
        ftol: float = 1e-10,
        xtol: float = 1e-10,
        gtol: float = 1e-10,
        x_scale="jac",
        max_nfev: int | None = None,
    ) -> BaselineResult:
        """``least_squares(method='lm')`` from ``theta = 0`` (the start values) with the analytic Jacobian."""
        sol = least_squares(
            self.residuals,
            np.zeros(12),
            jac=self.jacobian,
            method="lm",
            ftol=ftol,
            xtol=xtol,
            gtol=gtol,
            x_scale=x_scale,
            max_nfev=max_nfev,
        )
        x, z = self.poses(sol.x)
        return BaselineResult(
            x_matrix=x,
            z_matrix=z,
            theta=sol.x.copy(),
            cost=float(2.0 * sol.cost),
            nfev=int(sol.nfev),
            njev=int(sol.njev) if sol.njev is not None else -1,
            status=int(sol.status),
            message=str(sol.message),
        )


def jacobian_check(problem: ChainLeastSquares, theta, step: float = 1e-6) -> float:
    """Largest per-column relative error ``max|J_k - Jfd_k| / max|J_k|`` against central differences at ``theta``."""
    theta = np.asarray(theta, dtype=float)
    jac = problem.jacobian(theta)
    fd = np.empty_like(jac)
    for k in range(len(theta)):
        e = np.zeros_like(theta)
        e[k] = step
        fd[:, k] = (problem.residuals(theta + e) - problem.residuals(theta - e)) / (2 * step)
    return float(np.max(np.max(np.abs(jac - fd), axis=0) / np.max(np.abs(jac), axis=0)))
