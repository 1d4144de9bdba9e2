"""Tolerances for comparing two implementations of the same computation (docs/architecture.md, "Tolerances across
engines").

Two engines (graphcal's dense batch LM and gtsam's sparse one, gtsam's LM and graphcal's LM on gtsam's
linearisation) compute the same sums in other orders, and another CPU or BLAS changes the order again. The
differences they may show:

- the same quantity at the same values (a cost, a Hessian): summation rounding, ``n eps`` relative for ``n``
  terms (:func:`summation`);
- iterates taken in step from the same start: the normal equations' rounding (``n eps`` relative) amplified by
  the condition number of ``H`` in the solve, ``n eps kappa(H)`` relative (:func:`iterates`);
- converged results: each engine stops when an iteration lowers the cost by at most ``tolerance`` of itself, so
  each lies within an excess cost ``tolerance * cost`` of the minimum; quantities at two such points differ as
  :func:`_converged_spread` of tests/test_optimizer.py derives (:func:`converged_cost`).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)


def summation(n: int) -> float:
    """Relative rounding of a sum of ``n`` terms computed in another order (worst case ``n eps``)."""
    return max(n, 1) * EPS


def iterates(n: int, information: np.ndarray) -> float:
    """Relative difference of two engines' iterates in step: ``n eps kappa(H)`` (``H`` the whitened information)."""
    if information.size == 0:
        return summation(n)
    return summation(n) * float(np.linalg.cond(information))


def converged_cost(n: int, tolerance: float = 1e-12) -> float:
    """Relative difference of the costs at two converged points: both lie in ``[c*, c* (1 + tolerance)]``, and
    each cost is a sum of ``n`` terms."""
    return tolerance + 2 * summation(n)


def converged_poses(result, tolerance: float = 1e-12) -> float:
    """How far two converged calibrations of the same data may put a pose: rotation (rad) and translation bound.

    Each lies within an excess cost ``e = tolerance * cost`` of the minimum, ``delta^T H delta <= e``; so each of
    a pose's six tangent parameters lies within ``sqrt(e) sigma_k`` (``sigma_k^2`` the diagonal of ``H^-1``), and
    its rotation angle and translation within ``sqrt(e)`` times the norm of its six sigmas (rad and length unit
    mixed: an upper bound for both); twice that for two calibrations. ``result`` is a :class:`graphcal.Result`
    (its information and cost are whitened alike, so the bound does not depend on the declared pixel sigma).
    """
    information = np.asarray(result.information)
    excess = tolerance * result.iteration_stats[-1].cost
    sd = np.sqrt(np.abs(np.diag(np.linalg.pinv(information))))
    return 2 * float(np.sqrt(excess)) * float(np.linalg.norm(sd))
