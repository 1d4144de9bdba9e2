"""Restricted maximum likelihood (REML) of the per-image error's two variances (:mod:`graphcal.budget`).

The model: each image's pose discrepancy ``d_i`` (6,) is ``T_i beta + e_i`` with the chain's parameters ``beta``
(fixed effects) and ``e_i ~ N(0, V_i)``, ``V_i = R_i + theta_0 Q_0,i + theta_1 Q_1,i`` (``R_i`` the pixel noise's
covariance, ``Q_c,i`` a unit rotation / translation variance of the robot-pose error mapped into the image's pose).
With ``W_i = V_i^-1``, ``G = (sum_i T_i^T W_i T_i)^-1`` and ``P = W - W T G T^T W`` (over the stacked images), the
restricted log likelihood is ``l = -1/2 (log|V| + log|G^-1| + d^T P d)``, its gradient ``s_c = -1/2 (tr(P Q_c) -
(P d)^T Q_c (P d))`` and its Hessian ``H_cd = 1/2 tr(P Q_c P Q_d) - (P d)^T Q_c P Q_d (P d)``. Every trace is a
sum over the images' 6 x 6 blocks less a correction through ``G`` (n x n, n the chain's parameters), so one step
costs a few batched 6 x 6 products.

:func:`reml_variances` maximises ``l`` over ``theta >= 0`` by Newton's method (the Fisher information where the
Hessian is not negative definite) with a backtracking line search on ``l`` and the bound held by an active set
(a projected step: a component at the bound whose step points below it is held there and the step solved again
for the other), converged where a step no longer moves theta and the optimality conditions hold: about five steps
where the fixed point below takes a hundred. :func:`reml_fixed_point` is the former
Harville-type iteration ``theta_c <- theta_c (Pd)^T Q_c (Pd) / tr(P Q_c)``, kept as the fallback (and as the
reference in the tests).
"""

from __future__ import annotations

import numpy as np

__all__ = ["reml_variances", "reml_fixed_point", "summed_sandwich", "weighted_fit", "FLOOR"]

#: The smallest variance either component takes (a component at the bound is absent, to rounding).
FLOOR = 1e-24
# The Newton iteration stops when a step changes neither variance by more than this, relative: near the optimum
# the error after a Newton step is of the order of the step's square, so the result is the optimum to about
# 1e-12 relative (measured on the real sets' budgets: 5e-13 at most, against the fixed point run to 1e-13).
_STEP_TOLERANCE = 1e-8
_MAX_STEPS = 40
# A step too small to move counts as convergence only where a Newton step would gain less than this in the
# restricted log likelihood (unit-free; about 1e-3 of a variance's standard error): it catches a step that the bound
# or a stalled line search stopped short of the optimum, not the last digits (the step tolerance sets those).
_GAIN_TOLERANCE = 1e-6


def summed_sandwich(t: np.ndarray, middle: np.ndarray) -> np.ndarray:
    """``sum_m t_m^T middle_m t_m`` of (M, 6, n) and (M, 6, 6): one matrix product over the stacked images (an
    einsum of three operands loops in Python's stead)."""
    n = t.shape[2]
    return t.reshape(-1, n).T @ (middle @ t).reshape(-1, n)


def weighted_fit(t: np.ndarray, d: np.ndarray, weights: np.ndarray):
    """The weighted fit of the discrepancies ``d`` (M, 6) on the chain's parameters (``t``: (M, 6, n)) with the
    per-image weights (M, 6, 6): (its inverse normal matrix, the residuals (M, 6))."""
    normal = summed_sandwich(t, weights)
    inverse = np.linalg.pinv(normal, rcond=1e-12, hermitian=True)
    delta = inverse @ (t.reshape(-1, t.shape[2]).T @ (weights @ d[:, :, None]).reshape(-1))
    return inverse, d - (t @ delta)


def reml_fixed_point(t, d, noise, q, start=(1e-6, 1e-6), tolerance=1e-6, steps=100) -> np.ndarray:
    """The fixed-point REML iteration (module docstring) from ``start`` until no variance changes by more than
    ``tolerance`` relative, at most ``steps`` steps: (rotation variance, translation variance).

    Parameters
    ----------
    t : (M, 6, n) float
        The discrepancies' map from the chain's parameters.
    d : (M, 6) float
        The discrepancies.
    noise : (M, 6, 6) float
        Their pixel-noise covariances.
    q : sequence of two (M, 6, 6) float
        Their covariances from a unit rotation / translation variance of the robot-pose error.
    """
    theta = np.array(start, dtype=float)
    for _ in range(steps):
        w = np.linalg.inv(noise + theta[0] * q[0] + theta[1] * q[1])
        inverse, u = weighted_fit(t, d, w)
        wu = (w @ u[:, :, None])[:, :, 0]
        new = theta.copy()
        for c in range(2):
            wq = w @ q[c]
            trace = float(np.trace(wq, axis1=1, axis2=2).sum())
            trace -= float(np.trace(inverse @ summed_sandwich(t, wq @ w)))
            if trace > 0:
                new[c] = theta[c] * float(np.einsum("mi,mi->", (q[c] @ wu[:, :, None])[:, :, 0], wu)) / trace
        new = np.maximum(new, FLOOR)
        if np.all(np.abs(new - theta) <= tolerance * theta):
            return new
        theta = new
    return theta


class _Likelihood:
    """The restricted log likelihood at one ``theta`` (:attr:`value`); :meth:`derivatives` adds its gradient, the
    Fisher information and the Hessian (module docstring)."""

    def __init__(self, t, d, noise, q, theta):
        self.theta, self._t, self._q = theta, t, q
        v = noise + theta[0] * q[0] + theta[1] * q[1]
        w = np.linalg.inv(v)  # V_i is SPD: pixel noise plus a non-negative part
        normal = summed_sandwich(t, w)
        g = np.linalg.inv(normal)
        if not np.linalg.norm(normal) * np.linalg.norm(g) < 1e12:
            # The chain's parameters not determined by the discrepancies (to weighted_fit's pinv cut-off): the
            # fixed point, whose fit is a pseudo-inverse's, decides (None from _evaluate).
            raise np.linalg.LinAlgError("the chain's parameters are not determined")
        flat = t.reshape(-1, t.shape[2])
        wd = (w @ d[:, :, None])[:, :, 0]
        beta = g @ (flat.T @ wd.reshape(-1))
        pd = wd - (w @ (t @ beta)[:, :, None])[:, :, 0]  # P d = W u
        sign, log_det = np.linalg.slogdet(v)
        normal_sign, normal_log_det = np.linalg.slogdet(normal)
        if np.any(sign <= 0) or normal_sign <= 0:
            raise np.linalg.LinAlgError("not positive definite")
        self.value = -0.5 * (float(log_det.sum()) + float(normal_log_det) + float(np.einsum("mi,mi->", d, pd)))
        self._w, self._g, self._pd = w, g, pd

    def derivatives(self) -> None:
        """Set :attr:`gradient` (2,), :attr:`fisher` and :attr:`hessian` (2, 2)."""
        t, q, w, g, pd = self._t, self._q, self._w, self._g, self._pd
        n = t.shape[2]
        flat = t.reshape(-1, n)
        wq = [w @ qc for qc in q]  # W_i Q_c,i
        wt = w @ t  # W_i T_i
        a = [flat.T @ (wqc @ wt).reshape(-1, n) for wqc in wq]  # sum_i T_i^T W_i Q_c W_i T_i
        ga = [g @ ac for ac in a]
        trace_pq = np.array([float(np.trace(wqc, axis1=1, axis2=2).sum()) - float(np.trace(gac)) for wqc, gac in
                             zip(wq, ga)])  # fmt: skip
        y = [(qc @ pd[:, :, None])[:, :, 0] for qc in q]  # Q_c P d
        self.gradient = -0.5 * (trace_pq - np.array([float(np.einsum("mi,mi->", pd, yc)) for yc in y]))
        wy = [(w @ yc[:, :, None])[:, :, 0] for yc in y]
        ty = [flat.T @ wyc.reshape(-1) for wyc in wy]  # T^T W Q_c P d
        fisher, average = np.empty((2, 2)), np.empty((2, 2))
        for c in range(2):
            for e in range(c, 2):
                wqwq = wq[c] @ wq[e]
                b = flat.T @ (wqwq @ wt).reshape(-1, n)  # sum_i T_i^T W Q_c W Q_e W T_i
                tr = float(np.trace(wqwq, axis1=1, axis2=2).sum()) - 2.0 * float(np.sum(g * b.T))
                fisher[c, e] = fisher[e, c] = 0.5 * (tr + float(np.sum(ga[c] * ga[e].T)))
                quad = float(np.einsum("mi,mi->", y[c], wy[e])) - float(ty[c] @ g @ ty[e])
                average[c, e] = average[e, c] = 0.5 * quad  # 1/2 (Pd)^T Q_c P Q_e (Pd)
        if not (np.all(np.isfinite(self.gradient)) and np.all(np.isfinite(fisher)) and np.all(np.isfinite(average))):
            raise np.linalg.LinAlgError("not finite")
        self.fisher, self.hessian = fisher, fisher - 2.0 * average


def _evaluate(t, d, noise, q, theta) -> _Likelihood | None:
    try:
        got = _Likelihood(t, d, noise, q, theta)
    except np.linalg.LinAlgError:
        return None
    return got if np.isfinite(got.value) else None


def _direction(gradient: np.ndarray, matrices, free: np.ndarray) -> np.ndarray:
    """The Newton step over the free components: the first of ``matrices`` (minus the Hessian, then the Fisher
    information) that is positive definite there, scaled by its diagonal so that variances of any unit solve
    alike."""
    step = np.zeros(2)
    idx = np.flatnonzero(free)
    for matrix in matrices if len(idx) else ():
        m = matrix[np.ix_(idx, idx)]
        scale = np.sqrt(np.abs(np.diagonal(m)))
        if np.any(scale <= 0):
            continue
        scaled = m / np.outer(scale, scale)
        try:
            np.linalg.cholesky(scaled)
        except np.linalg.LinAlgError:
            continue
        step[idx] = np.linalg.solve(scaled, gradient[idx] / scale) / scale
        return step
    return step


def _path(at: _Likelihood, free: np.ndarray):
    """theta along the step from ``at`` as a function of its length (1: the full step), with the components it
    holds at the bound (``free`` narrowed: a component at the bound whose step points below it is held, and the
    step solved again for the others: the projected Newton step).

    Inside the bounds the step is Newton's in log theta, where a variance's likelihood is near quadratic (in theta
    it is not: a step in theta overshoots, then creeps); where a component is at the bound or the step in theta
    reaches it, Newton's in theta, shortened so that the first component reaching the bound stops there."""
    theta, g = at.theta, at.gradient
    at_bound = theta <= FLOOR * (1 + 1e-12)
    free = free.copy()
    step = _direction(g, (-at.hessian, at.fisher), free)
    while np.any(free & at_bound & (step < 0)):  # the coupled step pushes a bound component below: hold it
        free &= ~(at_bound & (step < 0))
        step = _direction(g, (-at.hessian, at.fisher), free)
    if np.any(free & (at_bound | (theta + step <= FLOOR))):
        down = step < 0
        longest = min(1.0, float(np.min((theta[down] - FLOOR) / -step[down]))) if np.any(down) else 1.0
        return (lambda length: np.maximum(theta + longest * length * step, FLOOR)), free
    # In phi = log theta: gradient D g, Hessian D H D + diag(D g), Fisher information D F D (D = diag(theta)).
    outer = np.outer(theta, theta)
    log_step = _direction(theta * g, (-(at.hessian * outer + np.diag(theta * g)), at.fisher * outer), free)
    log_step *= min(1.0, 3.0 / max(float(np.max(np.abs(log_step))), 1e-300))  # at most a factor e^3 per step
    return (lambda length: np.maximum(theta * np.exp(length * log_step), FLOOR)), free


def _optimal(at: _Likelihood) -> bool:
    """The optimality conditions over ``theta >= FLOOR`` at ``at`` (derivatives set): a component at the bound
    has a gradient pointing below it or one too small to matter, and the Newton decrement over the others (the
    likelihood a Newton step would gain, in the Fisher metric: unit-free) is below :data:`_GAIN_TOLERANCE`."""
    at_bound = at.theta <= FLOOR * (1 + 1e-12)
    free = ~(at_bound & (at.gradient <= 0))
    idx = np.flatnonzero(free)
    if not len(idx):
        return True
    fisher = at.fisher[np.ix_(idx, idx)]
    try:
        gain = 0.5 * float(at.gradient[idx] @ np.linalg.solve(fisher, at.gradient[idx]))
    except np.linalg.LinAlgError:
        return False
    return gain <= _GAIN_TOLERANCE


def _newton(t, d, noise, q, theta) -> np.ndarray | None:
    """Maximise the restricted likelihood over ``theta >= FLOOR`` from ``theta`` (None: no convergence, or
    stalled short of the optimality conditions)."""
    at = _evaluate(t, d, noise, q, theta)
    if at is None:
        return None
    for _ in range(_MAX_STEPS):
        try:
            at.derivatives()
        except np.linalg.LinAlgError:
            return None
        # A component at the bound whose gradient points below it stays there (the active set).
        free = ~((at.theta <= FLOOR * (1 + 1e-12)) & (at.gradient <= 0))
        path, free = _path(at, free)
        length, trial = 1.0, None
        for _halving in range(40):  # backtracking until the likelihood does not fall
            trial = _evaluate(t, d, noise, q, path(length))
            if trial is not None and trial.value >= at.value - 1e-12 * abs(at.value):
                break
            length, trial = 0.5 * length, None
        if trial is None:
            return None
        change = np.abs(trial.theta - at.theta) / np.maximum(trial.theta, at.theta)
        at = trial
        if float(np.max(change)) <= _STEP_TOLERANCE:
            try:
                at.derivatives()
            except np.linalg.LinAlgError:
                return None
            # A step too small to move is convergence only where the conditions hold: a stalled line search or
            # a held component is not (the fixed point decides then).
            return at.theta if _optimal(at) else None
    return None


def reml_variances(t: np.ndarray, d: np.ndarray, noise: np.ndarray, q) -> np.ndarray:
    """The REML estimates of the robot-pose error's rotation and translation variances (rad^2, length unit^2):
    Newton's method (module docstring), the fixed point where it fails. Arguments as :func:`reml_fixed_point`'s."""
    # Three fixed-point steps from a start far below any real robot's bring theta to the optimum's scale.
    start = reml_fixed_point(t, d, noise, q, steps=3)
    got = _newton(t, d, noise, q, start)
    if got is None:
        # The fixed point's steps only raise the likelihood; where Newton stalled it needs many of them.
        return reml_fixed_point(t, d, noise, q, start=start, tolerance=1e-9, steps=2000)
    return got
