"""The solve loop, the engine's one entry point: ``solve(SolveInput) -> Solution``.

It works on the generic chain ``cam_H_cal_i = X @ A_i @ Z`` (see :mod:`graphcal.problem`) in the caller's length
unit, over the *terms* it is given (:mod:`graphcal.engine.terms`): it holds what the motion cannot determine, binds
the terms to the unknowns, runs the optimiser iteration by iteration, records the histories and applies the stop
rule. Entry 0 of each history is at the start values, then one entry per iteration:

* ``history_pixels``: the RMS reprojection error of the marks, pixels;
* ``history_sight``: HALCON's ``NumErrors``, the RMS distance of the transformed plate points ``C_i p_ij`` from the
  lines of sight of their marks, in the caller's length unit (docs/conventions.md, "NumErrors");
* ``history_cost``: the total cost (sum of squared whitened residuals of all terms);
* ``history_damping``, ``history_accepted``: LM's damping factor after the iteration and whether it moved.

What is minimised is the pixel error (the maximum-likelihood cost for Gaussian mark noise).

The iterations are :class:`graphcal.engine.optimizer.BatchOptimizer`'s: on the terms' normal equations when every
term is plain (X and Z only), on gtsam's linearisation of the factor graph otherwise (robot-pose variables,
intrinsics, extensions). ``engine='gtsam'`` runs gtsam's own optimiser instead; both apply the same LM rules and
settings (:class:`graphcal.engine.optimizer.LMParams`).
"""

from __future__ import annotations

import math
import re
import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from graphcal import _linalg
from graphcal.diagnostics import Diagnostic
from graphcal.engine.keys import X_KEY, Z_KEY
from graphcal.engine.observability import MotionAnalysis, check_observable, hold_unobservable
from graphcal.engine.optimizer import METHODS, BatchOptimizer, DenseLinearization, GraphLinearization, LMParams
from graphcal.engine.terms.base import MarkMetrics, Term, Unknowns
from graphcal.engine.unknowns import Unknown
from graphcal.errors import DegenerateMotionError, InputError, NotConvergedError

__all__ = [
    "StopRule",
    "EngineChoice",
    "SolveInput",
    "Solution",
    "solve",
    "prepare",
    "Prepared",
    "PlainProblem",
    "ENGINES",
]

ENGINES = ("auto", "batch", "gtsam")

# At a minimum the Newton decrement is ~0; above this fraction of the cost the optimiser has not converged.
_MINIMUM_DECREMENT = 1e-6
# A Gauss-Newton step this short (squared, in the estimate's sigmas) no longer moves the result: converged.
_NEGLIGIBLE_STEP_SQUARED = 1e-6
# The iterations whose falls of the cost judge a linear convergence at max_iterations (_Loop._judge_creeping).
_CREEP_STEPS = 6


@dataclass(frozen=True)
class StopRule:
    """When the iterations stop.

    Parameters
    ----------
    mode : {'converge', 'count_iterations', 'min_error'}
        'converge': until the pixel cost stops decreasing (relative decrease below ``relative_tolerance``), at
        most ``max_iterations``; 'count_iterations': HALCON's 'CountIterations', ``max_iterations`` iterations
        unless it converged before (the histories hold the iterations done; HALCON's NumErrors repeats the
        converged value up to ``max_iterations``, which :func:`graphcal.halcon.hand_eye_calibration` represents);
        'min_error': HALCON's 'MinError', stop as soon as the line-of-sight RMS error is below ``min_error``,
        raise :class:`NotConvergedError` when ``max_iterations`` are used up or the cost converged above it.
    max_iterations : int
        At most this many optimiser iterations (>= 0; 'converge' and 'min_error' need >= 1).
    min_error : float
        Threshold of 'min_error', in the caller's length unit.
    relative_tolerance : float
        Convergence: the iteration's decrease of the pixel cost is at most this fraction of the cost.
    """

    mode: str = "converge"
    max_iterations: int = 100
    min_error: float = 0.0
    relative_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        if self.mode not in ("converge", "count_iterations", "min_error"):
            raise InputError("stop mode", f"must be 'converge', 'count_iterations' or 'min_error', got {self.mode!r}")
        if not isinstance(self.max_iterations, (int, np.integer)) or isinstance(self.max_iterations, bool):
            raise InputError("max_iterations", f"must be an integer, got {self.max_iterations!r}")
        if self.max_iterations < (0 if self.mode == "count_iterations" else 1):
            raise InputError("max_iterations", f"must be >= 1, got {self.max_iterations}")
        if not math.isfinite(self.min_error) or self.min_error < 0:
            raise InputError("min_error", f"must be a finite number >= 0, got {self.min_error!r}")
        if not 0 <= self.relative_tolerance < 1:
            raise InputError("relative_tolerance", f"must be in [0, 1), got {self.relative_tolerance!r}")


@dataclass(frozen=True)
class EngineChoice:
    """How the iterations run.

    Parameters
    ----------
    optimizer : {'lm', 'gauss-newton'}
    engine : {'auto', 'batch', 'gtsam'}
        'auto': graphcal's :class:`~graphcal.engine.optimizer.BatchOptimizer`, on the normal equations of the terms
        when all are plain (X and Z only), on gtsam's linearisation of the factor graph otherwise. 'gtsam' runs
        gtsam's own optimiser over the factor graph in either case (the same rules; for comparisons); 'batch'
        requires plain terms.
    handle_degeneracy : bool
        Hold what single-axis motion or a telecentric camera leaves unobservable (with a diagnostic), and raise
        DegenerateMotionError for any other unobservable direction (:mod:`graphcal.engine.observability`). Only
        switch it off to study the degenerate problem itself.
    """

    optimizer: str = "lm"
    engine: str = "auto"
    handle_degeneracy: bool = True

    def __post_init__(self) -> None:
        if self.optimizer not in METHODS:
            raise InputError("optimizer", f"must be one of {METHODS}, got {self.optimizer!r}")
        if self.engine not in ENGINES:
            raise InputError("engine", f"must be one of {ENGINES}, got {self.engine!r}")


@dataclass(frozen=True)
class SolveInput:
    """Everything a solve needs.

    Parameters
    ----------
    unknowns : (PoseUnknown, PoseUnknown)
        The camera pose X and the plate pose Z with their start values and held parameters
        (:mod:`graphcal.engine.unknowns`).
    terms : sequence of Term
        The measurements (:mod:`graphcal.engine.terms`); in this order their costs add up and their factors enter
        the graph.
    stop : StopRule
    engine : EngineChoice
    """

    unknowns: tuple[Unknown, Unknown]
    terms: tuple[Term, ...]
    stop: StopRule = StopRule()
    engine: EngineChoice = EngineChoice()

    def __post_init__(self) -> None:
        object.__setattr__(self, "unknowns", tuple(self.unknowns))
        object.__setattr__(self, "terms", tuple(self.terms))
        if len(self.unknowns) != 2:
            raise InputError("unknowns", f"must be the two unknown poses (X, Z), got {len(self.unknowns)}")
        if not self.terms:
            raise InputError("observations", "there are neither marks nor pose observations")


@dataclass(frozen=True)
class Solution:
    """What the engine found. Poses are (4, 4) in the caller's length unit; params in the unknowns' pose types."""

    unknowns: Unknowns  # X and Z as solved (with automatic holds), and their keys
    x_value: Any  # the graph variables' final values (gtsam.Pose3, a vector, or None for a constant)
    z_value: Any
    values: gtsam.Values = field(repr=False)  # every variable's final value (robot poses, intrinsics, extensions)
    history_cost: tuple[float, ...]
    history_pixels: tuple[float, ...]
    history_sight: tuple[float, ...]
    history_damping: tuple[float | None, ...]
    history_accepted: tuple[bool | None, ...]
    iterations: int
    stop_reason: str
    converged: bool
    newton_decrement: float
    information: np.ndarray = field(repr=False)  # (n, n) J^T J of the whitened residuals over X, Z (X first)
    cost: float  # sum of squared whitened (and weighted) residuals at the solution
    num_residuals: int  # scalar residuals of all terms
    diagnostics: tuple[Diagnostic, ...]
    motion: MotionAnalysis | None
    length_scale: float  # median camera-to-plate distance at the start values (length unit)
    terms: tuple[Term, ...] = field(repr=False)  # the terms as solved (bound)
    # The factor graph, built on first use (the batch optimiser of plain terms does not need it).
    graph_source: Callable[[], gtsam.NonlinearFactorGraph] = field(repr=False)

    @property
    def x_matrix(self) -> np.ndarray:
        """(4, 4) the camera pose X."""
        return self.unknowns.x.matrix(self.x_value)

    @property
    def z_matrix(self) -> np.ndarray:
        """(4, 4) the plate pose Z."""
        return self.unknowns.z.matrix(self.z_value)

    @property
    def x_params(self) -> np.ndarray:
        """(6,) X's parameters in its pose type (held ones exactly as given)."""
        return self.unknowns.x.params(self.x_value)

    @property
    def z_params(self) -> np.ndarray:
        """(6,) Z's parameters in its pose type."""
        return self.unknowns.z.params(self.z_value)

    @property
    def graph(self) -> gtsam.NonlinearFactorGraph:
        """The gtsam.NonlinearFactorGraph of the solve (one factor per image, pose observations, extra factors)."""
        return self.graph_source()

    @property
    def warnings(self) -> tuple[str, ...]:
        """The diagnostics' messages."""
        return tuple(d.message for d in self.diagnostics)

    @property
    def rms_pixels(self) -> float:
        """Final RMS reprojection error, pixels (NaN without marks)."""
        return self.history_pixels[-1]

    @property
    def rms_sight(self) -> float:
        """Final RMS line-of-sight distance (NumErrors), the caller's length unit (NaN without marks)."""
        return self.history_sight[-1]


@dataclass
class Prepared:
    """A solve input made ready at the start values: automatic holds applied, terms bound, the graph on demand.

    Attributes
    ----------
    unknowns : Unknowns
        X and Z as they are solved (with automatic holds) and their keys.
    terms : tuple of Term
        The input's terms, bound to ``unknowns``.
    values : gtsam.Values
        The start values of every variable.
    plain : PlainProblem
        The terms' sum of squares and normal equations over X and Z (the batch optimiser's problem when every
        term is plain).
    general : bool
        True when a term is not plain (robot-pose variables, intrinsics, extensions): solved on the factor graph.
    diagnostics : list of Diagnostic
        What the automatic holds did.
    motion : MotionAnalysis or None
    middles : (M, 4, 4) float
        Every term's chain constants, in term order.
    """

    unknowns: Unknowns
    terms: tuple[Term, ...]
    values: gtsam.Values
    plain: PlainProblem
    general: bool
    diagnostics: list[Diagnostic]
    motion: MotionAnalysis | None
    middles: np.ndarray
    _graph: gtsam.NonlinearFactorGraph | None = None

    def graph(self) -> gtsam.NonlinearFactorGraph:
        """The factor graph of all terms' factors, in term order (built on first use)."""
        if self._graph is None:
            self._graph = gtsam.NonlinearFactorGraph()
            for term in self.terms:
                for factor in term.factors():
                    self._graph.add(factor)
        return self._graph


def prepare(problem: SolveInput) -> Prepared:
    """Apply the automatic holds, bind the terms and collect the start values (the first half of :func:`solve`)."""
    terms = problem.terms
    x, z = problem.unknowns
    middles = np.concatenate([t.middles for t in terms])
    camera = next((t.camera for t in terms if t.camera is not None), None)
    diagnostics: list[Diagnostic] = []
    motion = None
    if problem.engine.handle_degeneracy:
        x, z, held, motion = hold_unobservable(middles, camera, x, z)
        diagnostics += held
    unknowns = Unknowns(x, z)
    for term in terms:
        term.bind(unknowns)
    values = gtsam.Values()
    x.values_insert(values, X_KEY, x.initial_value())
    z.values_insert(values, Z_KEY, z.initial_value())
    for term in terms:
        for key, value in term.variables().items():
            values.insert(key, value)
    general = not all(term.plain for term in terms)
    return Prepared(unknowns, terms, values, PlainProblem(terms, unknowns), general, diagnostics, motion, middles)


def solve(problem: SolveInput) -> Solution:
    """Minimise the terms' cost over the free parameters of X and Z (and the terms' own variables).

    Raises
    ------
    ProjectionError
        Points behind the camera (or outside the distortion field) at the start values.
    DegenerateMotionError
        The data leave a direction of the unknowns undetermined that cannot be held automatically.
    NotConvergedError
        'min_error' not reached; carries ``history`` (line-of-sight) and ``result`` (the Solution so far).
    """
    choice, stop = problem.engine, problem.stop
    prep = prepare(problem)
    terms, unknowns, plain, general = prep.terms, prep.unknowns, prep.plain, prep.general
    x, z = unknowns
    diagnostics = prep.diagnostics
    if choice.engine == "batch" and general:
        raise InputError("engine", "'batch' runs only the plain problem (no robot poses, intrinsics or extensions)")
    use_graph = general or choice.engine == "gtsam"  # the optimiser works on the factor graph
    graph = prep.graph() if use_graph else None  # (the dense batch optimiser does not need it: built on first use)
    values = prep.values
    for term in terms:
        term.check_start(values)
    chain = x.matrix(x.initial_value()) @ prep.middles @ z.matrix(z.initial_value())
    # (statistics.median of a list: np.median's wrappers cost more than the whole list at 20 images)
    length_scale = float(statistics.median(np.sqrt(np.einsum("mi,mi->m", chain[:, :3, 3], chain[:, :3, 3])).tolist()))
    if choice.handle_degeneracy:
        # (The plain problem's information alone: the decrement at the start is not needed.)
        info0 = _information_and_decrement(plain, values, graph)[0] if general else plain.normal_equations(values)[0]
        diagnostics += check_observable(info0, x, z, length_scale)
    # (Without gtsam's graph: the plain problem has factors on every non-constant unknown.)
    has_variables = values.size() > 0 and (not use_graph or prep.graph().size() > 0)
    loop = _Loop(terms, stop, choice, values)
    if not has_variables:
        loop.converged, loop.reason = True, "nothing to estimate: every parameter is held"
    elif stop.mode == "min_error" and loop.sight[-1] < stop.min_error:
        loop.converged, loop.reason = True, "min_error reached at the start values"
    elif stop.mode == "count_iterations" and stop.max_iterations == 0:
        loop.reason = "max_iterations = 0"
    else:
        loop.run(_make_optimizer(choice, graph, values, plain, general), plain, general)
    values = loop.values
    if loop.last_information is not None and loop.last_information[0] is values:
        # The stop rule's test at the last iteration linearised at these values: the same normal equations.
        information, decrement = loop.last_information[1]
        # (LM gave up after it, its trials evaluated elsewhere: the terms current at these values again, with
        # their Jacobians, for what reads them after the solve; a cache hit otherwise)
        plain.normal_equations(values)
    else:
        information, decrement = _information_and_decrement(plain, values, graph if general else None)
    cost = loop.cost[-1]  # (measured at ``values``: the start's, or the last iteration's)
    converged, reason = loop.converged, loop.reason
    # (The floor: the decrement is the Gauss-Newton step's squared length in the estimate's sigmas, so one below
    # 1e-6, a step of 1e-3 sigma, is nothing whatever the cost; nor is a decrease of (1e-6 sigma)^2 per residual.
    # Zero-noise data end there: noise-free pose pairs had stopped at a cost of 3.8e-7 "stalled" by 9e-9.)
    num_residuals = sum(term.num_residuals for term in terms)
    floor = max(1e-12 * max(num_residuals, 1), _NEGLIGIBLE_STEP_SQUARED)
    if converged and reason.startswith("converged") and decrement > max(_MINIMUM_DECREMENT * cost, floor):
        # The optimiser stopped making progress, but a Gauss-Newton step still predicts a real decrease: it gave
        # up (a weakly observable direction, a bad start), it did not converge.
        converged = False
        reason = (
            f"stopped after {loop.iterations} iterations without reaching a minimum (a Gauss-Newton step still "
            f"predicts a cost decrease of {decrement:.3g} of {cost:.3g})"
        )
        diagnostics.append(
            Diagnostic(
                "optimizer-stalled",
                "error",
                "The optimiser {reason}: check the start values and the warnings about observability.",
                parameters={"reason": reason, "decrement": decrement, "cost": cost},
            )
        )
    solution = Solution(
        unknowns=unknowns,
        x_value=x.values_at(values, X_KEY),
        z_value=z.values_at(values, Z_KEY),
        values=values,
        history_cost=tuple(loop.cost),
        history_pixels=tuple(loop.pixels),
        history_sight=tuple(loop.sight),
        history_damping=tuple(loop.damping),
        history_accepted=tuple(loop.accepted),
        iterations=loop.iterations,
        stop_reason=reason,
        converged=converged,
        newton_decrement=decrement,
        information=information,
        cost=cost,
        num_residuals=num_residuals,
        diagnostics=tuple(diagnostics),
        motion=prep.motion,
        length_scale=length_scale,
        terms=terms,
        graph_source=prep.graph,
    )
    if stop.mode == "min_error" and not (loop.sight[-1] < stop.min_error):
        raise NotConvergedError(
            f"MinError: the line-of-sight error {loop.sight[-1]:.6g} did not fall below min_error = "
            f"{stop.min_error:g} (both in the points' length unit; {reason})",
            history=loop.sight,
            result=solution,
        )
    return solution


class _Loop:
    """The iterations and their histories (entry 0 at the start values)."""

    def __init__(self, terms, stop: StopRule, choice: EngineChoice, values: gtsam.Values):
        self.terms, self.stop, self.choice, self.values = terms, stop, choice, values
        # The factors whose cost gtsam evaluates (priors, extensions), all terms' in one graph: one pass, one sum.
        # (None without any: the plain terms evaluate their costs themselves.)
        factors = [factor for term in terms for factor in term.cost_factors()]
        self.cost_graph: gtsam.NonlinearFactorGraph | None = None
        if factors:
            self.cost_graph = gtsam.NonlinearFactorGraph()
            for factor in factors:
                self.cost_graph.add(factor)
        cost, pix, sight = self.measure(values)
        self.cost, self.pixels, self.sight = [cost], [pix], [sight]
        self.damping: list[float | None] = [None]
        self.accepted: list[bool | None] = [None]
        self.iterations, self.converged, self.reason = 0, False, ""
        # (values, (information, decrement)) of the stop rule's last linearisation (the plain problem's)
        self.last_information: tuple[Any, tuple[np.ndarray, float]] | None = None

    def measure(self, values, cost: float | None = None) -> tuple[float, float, float]:
        """(total cost, pixel RMS, line-of-sight RMS); NaN for the metrics of marks when there are none. ``cost``:
        the total cost at ``values`` when the caller has it (the batch optimiser's of the plain terms)."""
        if cost is None:
            cost = 0.0
            for term in self.terms:
                cost += term.cost(values)
            if self.cost_graph is not None:
                cost += 2.0 * self.cost_graph.error(values)
        metrics = [m for m in (term.metrics(values) for term in self.terms) if m is not None]
        if not metrics:
            return cost, math.nan, math.nan
        combined = metrics[0] if len(metrics) == 1 else _combine(metrics)
        return cost, combined.pixel_rms, combined.sight_rms

    def run(self, opt, plain: PlainProblem, general: bool) -> None:
        stop = self.stop
        damped = self.choice.optimizer == "lm"
        cost = self.cost[0]
        # The batch optimiser of the plain terms has the cost of its values: twice its error, their sum of squares
        # as this loop adds them (0.5 and 2 scale exactly).
        own_cost = isinstance(opt, BatchOptimizer) and not general and self.cost_graph is None
        last = False
        while True:
            prev_cost = cost
            # (gtsam's own optimisers replace the Values they hand out: compare with a copy)
            before = None if isinstance(opt, BatchOptimizer) else gtsam.Values(self.values)
            if last:
                opt.iterate(single_trial=True)
            else:
                opt.iterate()
            self.iterations += 1
            self.values = opt.values()
            moved = opt.accepted if before is None else not self.values.equals(before, 0.0)
            cost, pix, sight = self.measure(self.values, 2.0 * opt.error() if own_cost else None)
            self._record(cost, pix, sight, opt.lambda_() if damped else None, moved)
            settled = prev_cost - cost <= stop.relative_tolerance * prev_cost
            if not settled and not general:
                # The decrease a full Gauss-Newton step would still bring, from the Jacobians the optimiser's next
                # linearisation reuses (the batch caches them). When even that is negligible (1e-3 of the
                # tolerance), stop: the next iteration could only confirm convergence, and LM would try ~10
                # damping values before giving up.
                self.last_information = (self.values, _information_and_decrement(plain, self.values, None))
                predicted = self.last_information[1][1]
                settled = predicted <= 1e-3 * stop.relative_tolerance * cost
                # Half the tolerance: no step can lower the cost by more than the predicted decrease (the
                # quadratic model's minimum), so the next iteration settles whatever it does, and its trials compare
                # changes at the cost's rounding. LM's first trial decides it: accepted, the step as LM takes it;
                # rejected, the values stay (as when LM gives up), at most the decrement's step, sqrt(predicted)
                # in the estimate's whitened units, from where further trials might have moved them.
                # (docs/benchmarks.md, s11-solve: 1-17 trials of 2 x 20 x 49 projections became 1.)
                last = (
                    damped
                    and own_cost
                    and stop.mode != "min_error"
                    and predicted <= 0.5 * stop.relative_tolerance * cost
                )
            if stop.mode == "min_error" and sight < stop.min_error:
                self.converged, self.reason = True, f"min_error reached after {self.iterations} iterations"
                return
            if settled:
                self.converged = True
                self.reason = (
                    f"converged after {self.iterations} iterations "
                    f"(relative cost decrease <= {stop.relative_tolerance:g})"
                )
                # (HALCON's 'CountIterations' history repeats the converged value up to max_iterations: the
                # facade represents that tail without storing it, so memory follows the iterations done.)
                return
            if self.iterations >= stop.max_iterations:
                self.reason = f"max_iterations = {stop.max_iterations} reached"
                if stop.mode == "converge":
                    self._judge_creeping(cost)
                return

    def _judge_creeping(self, cost: float) -> None:
        """At max_iterations: converged after all when the cost still falls but geometrically, and the rest of its
        fall is below :data:`_MINIMUM_DECREMENT` of the cost (the post-check that a Gauss-Newton step predicts no
        more than that applies as to any convergence).

        Large residuals (a model error, a refined camera's correlated distortion terms) make Gauss-Newton and LM
        converge linearly: a real set refining its camera fell by 6e-9 of the cost per iteration at iteration 100,
        by a factor 0.88 per iteration, within 4e-8 of the cost of its minimum: converged for every output, but the
        strict tolerance (1e-12) would have needed 131 iterations.
        """
        falls = -np.diff(np.asarray(self.cost[-(_CREEP_STEPS + 1) :], dtype=float))
        if len(falls) < _CREEP_STEPS or not np.all(falls > 0.0):
            return
        rate = float(np.max(falls[1:] / falls[:-1]))  # the slowest of the last steps: the rest is at most
        if rate >= 1.0:
            return
        rest = float(falls[-1]) * rate / (1.0 - rate)
        if rest <= _MINIMUM_DECREMENT * cost:
            self.converged = True
            self.reason = (
                f"converged after {self.iterations} iterations (max_iterations; the cost falls by a factor "
                f"{rate:.3g} per iteration, {rest:.3g} of {cost:.6g} to go: within {_MINIMUM_DECREMENT:g} of it)"
            )

    def _record(self, cost, pix, sight, damping, accepted) -> None:
        self.cost.append(cost)
        self.pixels.append(pix)
        self.sight.append(sight)
        self.damping.append(damping)
        self.accepted.append(accepted)


def _combine(metrics: list[MarkMetrics]) -> MarkMetrics:
    n = [m.num_points for m in metrics]
    pix = math.sqrt(sum(m.pixel_rms**2 * k for m, k in zip(metrics, n)) / sum(n))
    sight = math.sqrt(sum(m.sight_rms**2 * k for m, k in zip(metrics, n)) / sum(n))
    return MarkMetrics(pix, sight, sum(n))


class PlainProblem:
    """The plain terms at fixed unknowns, as :class:`graphcal.engine.optimizer.BatchOptimizer` wants them."""

    def __init__(self, terms, unknowns: Unknowns):
        self.terms, self.unknowns = terms, unknowns
        self.blocks = tuple((k, u.dim) for k, u in ((X_KEY, unknowns.x), (Z_KEY, unknowns.z)) if u.kind != "constant")
        self.dim = unknowns.dim  # (the free parameters of X and Z, fixed once the terms are bound)

    def cost(self, values) -> float:
        """Sum of squared whitened residuals at ``values``."""
        cost = 0.0
        for term in self.terms:
            cost += term.cost(values)
        return cost

    def normal_equations(self, values) -> tuple[np.ndarray, np.ndarray]:
        """(H, g) over the free variables of X and Z at ``values`` (X first), summed over the terms."""
        n = self.dim
        if n and len(self.terms) == 1:  # (0 + h: the sum below, one product fewer)
            h, g = self.terms[0].normal_equations(values)
            return h + 0.0, g + 0.0
        info, grad = np.zeros((n, n)), np.zeros(n)
        if n == 0:
            return info, grad
        for term in self.terms:
            h, g = term.normal_equations(values)
            info += h
            grad += g
        return info, grad

    def linearize(self, values) -> DenseLinearization:
        """The normal equations at ``values`` as the optimiser's linear model."""
        return DenseLinearization(*self.normal_equations(values), self.blocks)


class _GraphProblem:
    """The general problem (robot-pose variables, intrinsics, extensions) as the factor graph, for BatchOptimizer."""

    def __init__(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values):
        self.graph = graph
        zero = values.zeroVectors()
        self.dims = {key: zero.at(key).size for key in values.keys()}

    def cost(self, values) -> float:
        """Sum of squared whitened residuals at ``values`` (from Python: the factors read the caller's Values)."""
        return 2.0 * self.graph.error(values)

    def linearize(self, values) -> GraphLinearization:
        """gtsam's linearisation of the graph at ``values``."""
        return GraphLinearization(self.graph.linearize(values), self.dims)


def _information_and_decrement(plain: PlainProblem, values, graph=None) -> tuple[np.ndarray, float]:
    """J^T J of the whitened residuals over the free variables of X and Z (X first), and the Newton decrement.

    With other variables in the graph (robot poses, extensions) the information is the Schur complement onto X
    and Z (from gtsam's Marginals). The decrement, the cost decrease a full Gauss-Newton step would predict, is
    about 0 at a minimum.
    """
    if graph is not None:
        return _general_information(graph, values, plain.unknowns)
    info, grad = plain.normal_equations(values)
    if not len(grad):
        return info, 0.0
    try:
        decrement = float(grad @ _linalg.solve(info, grad))
    except np.linalg.LinAlgError:
        decrement = float(grad @ np.linalg.pinv(info, rcond=1e-14, hermitian=True) @ grad)
    return info, decrement


def _general_information(graph, values, unknowns: Unknowns) -> tuple[np.ndarray, float]:
    keys = unknowns.keys()
    if not keys:
        return np.zeros((0, 0)), 0.0
    try:
        cov = gtsam.Marginals(graph, values).jointMarginalCovariance(keys).fullMatrix()
        lin = graph.linearize(values)
        delta = lin.optimize()
    except RuntimeError as exc:
        raise DegenerateMotionError(
            f"the linear system is singular{_near_variable(exc)}: some parameters are not observable from these data"
        ) from None
    zero = gtsam.VectorValues.Zero(delta)
    decrement = 2.0 * (lin.error(zero) - lin.error(delta))
    return np.linalg.inv(cov), float(decrement)


def _near_variable(exc: Exception) -> str:
    """Where gtsam's elimination failed, in its own words (' near gtsam variable z0'), without the rest of its
    message (a paragraph about gtsam's internals that says nothing about the user's data)."""
    found = re.search(r"\(Symbol: (\w+)\)", str(exc))
    return f" near gtsam variable {found.group(1)}" if found else ""


def _make_optimizer(choice: EngineChoice, graph, values, plain: PlainProblem, general: bool):
    """The optimiser the choice asks for, at the start values."""
    if choice.engine != "gtsam":
        if general:
            # gtsam's linearisation and elimination, the iteration driven from here: the factors' callbacks read
            # this Values instead of a copy each (gtsam's optimiser copies it per callback: O(M^2) with robot poses).
            return BatchOptimizer(_GraphProblem(graph, values), values, choice.optimizer)
        # The same LM (or Gauss-Newton) rules on the terms' normal equations: no per-factor callbacks.
        return BatchOptimizer(plain, values, choice.optimizer)
    if choice.optimizer == "lm":
        # The loop applies its own stop rule; gtsam's tolerances must not cut it short (LMParams.to_gtsam).
        # gtsam damps with lambda * I by default, capped at lambda = 1e5: against an information matrix of order
        # 1e10 (pixels per radian, squared) that cap is no damping at all, and along a weakly observable direction
        # LM then gives up at the start values without an error. Marquardt's scaling (lambda * diag(J^T J)) is
        # invariant to units, and a higher cap lets it shorten the step as far as needed.
        return gtsam.LevenbergMarquardtOptimizer(graph, values, LMParams().to_gtsam())
    params = gtsam.GaussNewtonParams()
    params.setRelativeErrorTol(0.0)
    params.setAbsoluteErrorTol(0.0)
    return gtsam.GaussNewtonOptimizer(graph, values, params)
