"""The Levenberg-Marquardt / Gauss-Newton iteration: gtsam's rules, driven from Python.

Two linearisations feed the same iteration:

* :class:`DenseLinearization`, the plain chain problem: at most 12 free parameters (X and Z), and
  :class:`graphcal.engine.chain_batch.ChainBatch` linearises all images in one vectorised pass. Assembling the
  12 x 12 normal equations from the batch and solving them with numpy skips gtsam's per-factor callbacks (two per
  image and iteration) and its elimination bookkeeping, which dominate the solve at 20-200 images
  (docs/benchmarks.md, "Speed").
* :class:`GraphLinearization`, the general problem (robot-pose variables, intrinsics, extensions): gtsam's
  linearisation of the factor graph, damped and eliminated by gtsam. Driven from Python, the factors' callbacks get
  the caller's Values; inside gtsam's own optimiser every callback receives a copy of the whole Values, which costs
  O(M^2) with one robot-pose variable per image (gtsam-notes section 5).

:class:`BatchOptimizer` has the interface of gtsam's optimisers (``iterate()``, ``values()``, ``error()``,
``lambda_()``, ``iterations()``) and follows gtsam's ``LevenbergMarquardtOptimizer`` (gtsam 4.3,
``LevenbergMarquardtOptimizer::tryLambda`` / ``iterate`` and ``LevenbergMarquardtState``) as
:func:`graphcal.engine.solve` configures it (:class:`LMParams`):

* Marquardt damping: the system solved is ``(H + lambda D) delta = -g`` with ``D = diag(H)`` clamped to
  ``[min_diagonal, max_diagonal]``; ``D`` is computed once per iteration, at the linearisation point;
* a trial step is valid only if the linearised cost decrease is >= 0; it is accepted if, in addition, the linear
  decrease exceeds ``eps * (linear cost at 0)`` and the model fidelity (actual / linearised decrease) exceeds
  ``min_model_fidelity``; accepted: ``lambda /= lambda_factor`` (not below ``lambda_lower_bound``), the iteration
  ends; otherwise ``lambda *= lambda_factor`` and the next trial follows, unless lambda has reached
  ``lambda_upper_bound``: then the iteration ends without moving (gtsam "giving up");
* a damped system that cannot be solved (not positive definite: gtsam's ``IndeterminantLinearSystemException``)
  counts as a rejected trial;
* ``|actual decrease| < relative_error_tol * error`` stops the lambda search (0 in graphcal: never);
* the lambda of the last iteration carries over to the next (fixed lambda factor).

Gauss-Newton (gtsam's ``GaussNewtonOptimizer``) takes the full step ``H delta = -g`` and always accepts it.

What differs is rounding only: with the dense linearisation the step comes from numpy's solve of the damped system
(gtsam eliminates the factor graph), and the linearised decrease from the normal equations,
``-g.delta - 0.5 delta.H.delta`` (gtsam subtracts two linear errors of the cost's size). Steps agree to rounding.
At a minimum, where a step changes the cost by less than the cost's own rounding, whether a trial is accepted is
down to rounding in either engine; :func:`graphcal.engine.solve`'s stop rule usually ends the loop before that
point. When it does not, one
engine may take a last step of rounding size that the other rejects (synthetic 12-image scenes: in 3 of 54 cases,
up to 5e-10 in the poses' matrix entries, 1e-14 of the cost).

Steps are applied with gtsam's own retraction (``gtsam.Values.retract`` of a ``gtsam.VectorValues``), so the
manifold update is exactly the one gtsam's optimisers make. Costs: :meth:`BatchOptimizer.error` is gtsam's error
(``0.5 * sum of squared whitened residuals``), the problem's ``cost`` the plain sum of squares.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import gtsam
import numpy as np

from graphcal import _linalg

__all__ = [
    "LMParams",
    "LeastSquaresProblem",
    "Linearization",
    "DenseLinearization",
    "GraphLinearization",
    "BatchOptimizer",
    "METHODS",
]

METHODS = ("lm", "gauss-newton")

_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class LMParams:
    """Levenberg-Marquardt settings, named and meant as gtsam's ``LevenbergMarquardtParams``.

    The defaults are graphcal's: gtsam's defaults with Marquardt (diagonal) damping, ``lambdaUpperBound`` 1e10 and
    no relative-error stop (:func:`graphcal.engine.solve` runs its own stop rule). The same values configure
    gtsam's optimiser for the general problem, so that both engines follow one set of rules.
    """

    lambda_initial: float = 1e-5
    lambda_factor: float = 10.0
    lambda_upper_bound: float = 1e10
    lambda_lower_bound: float = 0.0
    min_model_fidelity: float = 1e-3
    min_diagonal: float = 1e-6
    max_diagonal: float = 1e32
    relative_error_tol: float = 0.0

    def to_gtsam(self) -> gtsam.LevenbergMarquardtParams:
        """The same settings as gtsam parameters (diagonal damping, fixed lambda factor, no iteration cap)."""
        p = gtsam.LevenbergMarquardtParams()
        p.setlambdaInitial(self.lambda_initial)
        p.setlambdaFactor(self.lambda_factor)
        p.setlambdaUpperBound(self.lambda_upper_bound)
        p.setlambdaLowerBound(self.lambda_lower_bound)
        p.setDiagonalDamping(True)
        p.setUseFixedLambdaFactor(True)
        p.setRelativeErrorTol(self.relative_error_tol)
        p.setAbsoluteErrorTol(0.0)
        p.setMaxIterations(1_000_000)
        # (minModelFidelity, minDiagonal and maxDiagonal have no setter in gtsam's Python wrapper; gtsam's defaults
        # are the values above, checked by tests/test_optimizer.py.)
        return p


class Linearization(Protocol):
    """The linear model of the whitened residuals ``r + J delta`` at one point, as the optimiser needs it."""

    def diagonal(self) -> np.ndarray:
        """The diagonal of ``H = J^T J`` (Marquardt's damping scale), in the order ``step`` expects damping."""
        ...

    def step(self, damping: np.ndarray | None) -> tuple[gtsam.VectorValues, float] | None:
        """The minimiser ``delta`` of ``|r + J delta|^2 + delta^T diag(damping) delta`` (no damping: Gauss-Newton),
        and the undamped linear model's error decrease ``0.5 |r|^2 - 0.5 |r + J delta|^2``; None when the system
        cannot be solved (not positive definite: gtsam's ``IndeterminantLinearSystemException``)."""
        ...


class LeastSquaresProblem(Protocol):
    """What :class:`BatchOptimizer` needs: a sum of squares over gtsam variables and its linearisation."""

    def cost(self, values: gtsam.Values) -> float:
        """Sum of squared whitened residuals at ``values`` (twice gtsam's error)."""
        ...

    def linearize(self, values: gtsam.Values) -> Linearization:
        """The linear model at ``values``, in the variables' local coordinates (gtsam's retraction)."""
        ...


class DenseLinearization:
    """Dense normal equations ``H = J^T J`` (n, n), ``g = J^T r`` (n,) over a few variables, solved with numpy.

    ``blocks`` lists the variables as ``(key, dim)`` in the order of the rows of ``H`` and ``g``.
    """

    def __init__(self, h: np.ndarray, g: np.ndarray, blocks: Sequence[tuple[int, int]]):
        self.h, self.g, self.blocks = h, g, tuple(blocks)

    def diagonal(self) -> np.ndarray:
        return self.h.diagonal()  # (a view: the damping made from it is a new array)

    def step(self, damping: np.ndarray | None) -> tuple[gtsam.VectorValues, float] | None:
        system = self.h
        if damping is not None:  # (h + diag(damping): the diagonal's sums, the other entries copied)
            system = self.h.copy()
            system.flat[:: len(system) + 1] += damping
        delta = _solve(system, self.g)
        if delta is None:
            return None
        # The linear model's error decrease, 0.5 |r|^2 - 0.5 |r + J delta|^2, from the normal equations.
        change = -float(self.g @ delta) - 0.5 * float(delta @ self.h @ delta)
        vv = gtsam.VectorValues()
        start = 0
        for key, dim in self.blocks:
            vv.insert(key, delta[start : start + dim])
            start += dim
        return vv, change


class GraphLinearization:
    """gtsam's linearisation of a factor graph (any number of variables), solved by gtsam's elimination.

    The damped system is gtsam's own construction (``LevenbergMarquardtOptimizer::buildDampedSystem`` with diagonal
    damping): one ``JacobianFactor`` ``diag(sqrt(damping))`` with a zero right-hand side per variable.

    Parameters
    ----------
    linear : gtsam.GaussianFactorGraph
        ``graph.linearize(values)``.
    dims : dict
        Every variable's key and tangent dimension (``values.zeroVectors()``), in a fixed order.
    """

    def __init__(self, linear: gtsam.GaussianFactorGraph, dims: dict[int, int]):
        self.linear, self.dims = linear, dict(dims)
        self._zero = gtsam.VectorValues()
        for key, dim in self.dims.items():
            self._zero.insert(key, np.zeros(dim))
        self._error0 = linear.error(self._zero)
        diag = {key: np.zeros(dim) for key, dim in self.dims.items()}
        for i in range(linear.size()):
            factor = linear.at(i)
            if factor is None:  # (a removed factor leaves an empty slot)
                continue
            d = np.diag(factor.information())
            offset = 0
            for key in factor.keys():
                diag[key] += d[offset : offset + self.dims[key]]
                offset += self.dims[key]
        self._diagonal = np.concatenate([diag[key] for key in self.dims]) if diag else np.zeros(0)

    def diagonal(self) -> np.ndarray:
        return self._diagonal

    def step(self, damping: np.ndarray | None) -> tuple[gtsam.VectorValues, float] | None:
        system = self.linear
        if damping is not None:
            system = self.linear.clone()
            start = 0
            for key, dim in self.dims.items():
                sqrt_d = np.sqrt(damping[start : start + dim])
                unit = gtsam.noiseModel.Unit.Create(dim)
                system.add(gtsam.JacobianFactor(key, np.diag(sqrt_d), np.zeros(dim), unit))
                start += dim
        try:
            delta = system.optimize()
        except RuntimeError:  # gtsam's IndeterminantLinearSystemException
            return None
        return delta, self._error0 - self.linear.error(delta)


class BatchOptimizer:
    """Levenberg-Marquardt or Gauss-Newton on a :class:`LeastSquaresProblem`, one gtsam-like iteration at a time.

    Parameters
    ----------
    problem : LeastSquaresProblem
    values : gtsam.Values
        Start values; not modified (each accepted step makes a new Values).
    method : {'lm', 'gauss-newton'}
    params : LMParams
        Only for 'lm'.
    """

    def __init__(
        self, problem: LeastSquaresProblem, values: gtsam.Values, method: str = "lm", params: LMParams = LMParams()
    ):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.problem, self.method, self.params = problem, method, params
        self._values = values
        self._error = 0.5 * problem.cost(values)
        self._lambda = params.lambda_initial
        self._iterations = 0
        self._inner = 0
        self.accepted = False  # whether the last iteration moved the values

    def values(self) -> gtsam.Values:
        """The current values (the start values until a step is accepted)."""
        return self._values

    def error(self) -> float:
        """gtsam's error at the current values: half the sum of squared whitened residuals."""
        return self._error

    def lambda_(self) -> float:
        """LM's current damping factor (carried over between iterations, as gtsam's ``lambda_()``)."""
        return self._lambda

    def iterations(self) -> int:
        """Accepted steps so far (an LM iteration that gives up does not count, as in gtsam)."""
        return self._iterations

    def inner_iterations(self) -> int:
        """Damped systems tried so far (gtsam's ``getInnerIterations``)."""
        return self._inner

    def iterate(self, single_trial: bool = False) -> None:
        """One iteration: a Gauss-Newton step, or LM's lambda search until a step is accepted or LM gives up.

        ``single_trial``: LM's search ends after its first trial, accepted or not (a rejected one raises lambda as
        any rejection does and the values stay). The solve loop asks for it when the Gauss-Newton decrement shows
        that no step can lower the cost by its tolerance (:func:`graphcal.engine.solve`): there the actual change
        is the cost's rounding and further trials would decide nothing but which rounding-size step to take.
        """
        linear = self.problem.linearize(self._values)
        if self.method == "gauss-newton":
            out = linear.step(None)
            if out is None:
                raise RuntimeError("Gauss-Newton: the linear system is indeterminant (not positive definite)")
            self._values = self._values.retract(out[0])
            self._error = 0.5 * self.problem.cost(self._values)
            self._iterations += 1
            self.accepted = True
            return
        p = self.params
        damping = np.minimum(np.maximum(linear.diagonal(), p.min_diagonal), p.max_diagonal)  # (np.clip's values)
        old_linear = self._error  # the linear model's error at delta = 0 (Gaussian noise: the nonlinear error)
        self.accepted = False
        while True:
            accepted, stop = False, False
            out = linear.step(self._lambda * damping)
            if out is not None:
                delta, linear_change = out
                if linear_change >= 0:
                    new_values = self._values.retract(delta)
                    new_error = 0.5 * self.problem.cost(new_values)
                    change = self._error - new_error
                    if linear_change > _EPS * old_linear:
                        accepted = change / linear_change > p.min_model_fidelity
                    stop = abs(change) < p.relative_error_tol * self._error
            self._inner += 1
            if accepted:
                self._values, self._error = new_values, new_error
                self._lambda = max(p.lambda_lower_bound, self._lambda / p.lambda_factor)
                self._iterations += 1
                self.accepted = True
                return
            if stop:
                return
            self._lambda *= p.lambda_factor
            if self._lambda >= p.lambda_upper_bound or single_trial:
                return  # gtsam: "giving up because cannot decrease error with maximum lambda"


def _solve(h: np.ndarray, g: np.ndarray) -> np.ndarray | None:
    """``delta`` with ``h delta = -g`` by Cholesky; None when ``h`` is not (numerically) positive definite."""
    try:
        _linalg.cholesky(h)  # the positive-definiteness test (gtsam eliminates by Cholesky)
        # One LAPACK call for a 12 x 12 system: cheaper than two triangular solves.
        return _linalg.solve(h, -g)
    except np.linalg.LinAlgError:
        return None
