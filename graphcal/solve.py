"""Build the graph, run the optimiser iteration by iteration, record the error history, apply the stop rule.

The engine behind both :func:`graphcal.calibrate` and the HALCON facade. It works on the generic chain
``cam_H_cal_i = X @ A_i @ Z`` (see :mod:`graphcal.problem`) in the caller's length unit.

Two error histories are recorded, entry 0 at the start values and one entry per iteration:

* ``history_pixels``: the RMS reprojection error, ``sqrt(mean_ij |project(C_i p_ij) - m_ij|^2)`` in pixels;
* ``history_sight``: HALCON's ``NumErrors``, the RMS distance of the transformed plate points ``C_i p_ij`` from
  the lines of sight of their marks, in the caller's length unit (docs/conventions.md, "NumErrors").

What is minimised is the pixel error (the maximum-likelihood cost for Gaussian mark noise).

The iterations are :class:`graphcal.optimizer.BatchOptimizer`'s: on the batch's normal equations for the plain problem
(X and Z only), on gtsam's linearisation of the factor graph for the general one (robot-pose variables, intrinsics,
extensions). ``engine='gtsam'`` runs gtsam's own optimiser instead; both apply the same LM rules and settings
(:class:`graphcal.optimizer.LMParams`).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field

import gtsam
import numpy as np

from graphcal.camera import CameraModel
from graphcal.errors import DegenerateMotionError, InputError, NotConvergedError, ProjectionError
from graphcal.extensions import GraphBuilder
from graphcal.factors import ChainBatch, image_factors
from graphcal.intrinsics import INTRINSICS_KEY, IntrinsicsChainBatch, intrinsics_image_factors
from graphcal.observability import MotionAnalysis, check_observable, hold_unobservable
from graphcal.optimizer import BatchOptimizer, DenseLinearization, GraphLinearization, LMParams
from graphcal.pose_factors import PoseObservations
from graphcal.robot_factors import RobotChainBatch, robot_image_factors, robot_keys, robot_prior_factors
from graphcal.unknowns import PoseUnknown

__all__ = ["StopRule", "ChainSolution", "solve_chain", "X_KEY", "Z_KEY"]

X_KEY = gtsam.symbol("x", 0)
Z_KEY = gtsam.symbol("z", 0)

OPTIMIZERS = ("lm", "gauss-newton")
ENGINES = ("auto", "batch", "gtsam")

# At a minimum the Newton decrement is ~0; above this fraction of the cost the optimiser has not converged.
_MINIMUM_DECREMENT = 1e-6


@dataclass(frozen=True)
class StopRule:
    """When the iterations stop.

    Parameters
    ----------
    mode : {'converge', 'count_iterations', 'min_error'}
        'converge': until the pixel cost stops decreasing (relative decrease below ``relative_tolerance``), at
        most ``max_iterations``; 'count_iterations': HALCON's 'CountIterations', exactly ``max_iterations``
        history entries after the start (once converged, later entries repeat the converged value);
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
class ChainSolution:
    """What the engine found. Poses are (4, 4) in the caller's length unit; params in the unknowns' pose types."""

    x_matrix: np.ndarray
    z_matrix: np.ndarray
    x_value: object  # the graph variables' final values (gtsam.Pose3, a vector, or None for a constant)
    z_value: object
    x_params: np.ndarray
    z_params: np.ndarray
    history_pixels: tuple[float, ...]
    history_sight: tuple[float, ...]
    iterations: int
    stop_reason: str
    converged: bool
    newton_decrement: float
    batch: ChainBatch | None = field(repr=False)  # the marks' batch (None without marks)
    information: np.ndarray = field(repr=False)  # (kx+kz, kx+kz) J^T J of the whitened residuals at the solution
    cost: float = 0.0  # sum of squared whitened (and weighted) residuals at the solution
    num_residuals: int = 0  # scalar residuals (2 per point)
    warnings: tuple = ()  # plain-words sentences: parameters held because they are unobservable, ...
    motion: MotionAnalysis | None = None
    length_scale: float = 1.0  # median camera-to-plate distance at the start values (length unit)
    pose_observations: PoseObservations | None = field(default=None, repr=False)
    unknowns: tuple = field(default=(), repr=False)  # (x, z) as solved (with automatic holds)
    values: object = field(default=None, repr=False)  # the final gtsam.Values (robot-pose, extension variables)
    # The factor graph, or (plain problem, batch optimiser) a function that builds it on first use of ``graph``.
    graph_or_builder: object = field(default=None, repr=False)
    labels: dict = field(default_factory=dict, repr=False)  # extension variable key -> label

    @property
    def graph(self):
        """The gtsam.NonlinearFactorGraph of the solve (one factor per image, pose observations, extra factors)."""
        if callable(self.graph_or_builder):
            object.__setattr__(self, "graph_or_builder", self.graph_or_builder())
        return self.graph_or_builder

    @property
    def rms_pixels(self) -> float:
        """Final RMS reprojection error, pixels (NaN without marks)."""
        return self.history_pixels[-1]

    @property
    def rms_sight(self) -> float:
        """Final RMS line-of-sight distance (NumErrors), the caller's length unit (NaN without marks)."""
        return self.history_sight[-1]


def solve_chain(
    camera: CameraModel | None,
    middles: np.ndarray,
    points_cal: Sequence[np.ndarray],
    pixels: Sequence[np.ndarray],
    x: PoseUnknown,
    z: PoseUnknown,
    *,
    optimizer: str = "lm",
    stop: StopRule = StopRule(),
    pixel_sigma: float = 1.0,
    point_weights: np.ndarray | None = None,
    handle_degeneracy: bool = True,
    poses: dict | None = None,
    robot: dict | None = None,
    extensions: Sequence = (),
    setup: str = "",
    names: tuple = ("X", "Z"),
    image_middles: np.ndarray | None = None,
    images: Sequence[int] = (),
    intrinsics=None,
    robot_images: Sequence[int] = (),
    engine: str = "auto",
) -> ChainSolution:
    """Minimise the reprojection error of the chain ``C_i = X A_i Z`` over the free parameters of X and Z.

    Parameters
    ----------
    camera : CameraModel or None
        None only when there are no marks (pose observations only).
    middles : (M, 4, 4) float
        The known constants ``A_i`` of the images with marks (caller's length unit).
    points_cal, pixels : sequences of (N_i, 3) and (N_i, 2) float
        Plate points (plate frame) and their marks (pixels, x = column, y = row) per image; may be empty.
    x, z : PoseUnknown
        Camera pose X and plate pose Z with start values and held parameters.
    optimizer : {'lm', 'gauss-newton'}
    stop : StopRule
    pixel_sigma : float
        Mark noise in pixels (only scales the cost; the solution does not depend on it).
    point_weights : (M, Nmax) float, optional
        Per-point weights (robust IRLS); default 1.
    handle_degeneracy : bool
        Hold what single-axis motion or a telecentric camera leaves unobservable (with a warning in the
        solution), and raise DegenerateMotionError for any other unobservable direction
        (:mod:`graphcal.observability`). Only switch it off to study the degenerate problem itself.
    poses : dict, optional
        Pose observations (images that give the plate pose instead of marks): ``middles`` (K, 4, 4),
        ``measured`` (K, 4, 4) cam_H_cal, ``rotation_sigma`` (rad), ``translation_sigma`` (length unit); see
        :mod:`graphcal.pose_factors`.
    robot : dict, optional
        Noisy robot poses (:mod:`graphcal.robot_factors`): ``base_H_tool`` (M, 4, 4) of the images with marks,
        ``rotation_sigma`` (rad), ``translation_sigma`` (length unit); needs ``setup``. The middles are then
        variables with these priors, and ``middles`` is only their start.
    extensions : sequence of Extension
        Extra measurements with their own variables and factors (:mod:`graphcal.extensions`).
    setup : str
        'moving' or 'stationary' (needed by ``robot`` and handed to extensions).
    names : (str, str)
        Names of X and Z, for extensions and messages.
    image_middles : (M, 4, 4) float, optional
        The chain constants of all images in the problem's order, for extensions (default: the marks' middles
        followed by the pose observations').
    images : sequence of int
        The problem's image indices of ``image_middles``, for extensions.
    intrinsics : graphcal.intrinsics.IntrinsicsModel, optional
        Refine these camera parameters with the poses (:mod:`graphcal.intrinsics`); not with ``robot``.
    robot_images : sequence of int
        With ``robot``: the problem's image index of each image with marks (for extensions, which can then use
        the robot-pose variables).
    engine : {'auto', 'batch', 'gtsam'}
        Who runs the iterations. 'auto': graphcal's :class:`~graphcal.optimizer.BatchOptimizer`, on the normal
        equations of the whole batch for the plain problem (X and Z only), on gtsam's linearisation of the factor
        graph for the general one (robot-pose variables, intrinsics, extensions). 'gtsam' runs gtsam's own
        optimiser over the factor graph in either case (the same rules; for comparisons); 'batch' requires the
        plain problem.

    Raises
    ------
    ProjectionError
        Points behind the camera (or outside the distortion field) at the start values.
    DegenerateMotionError
        The data leave a direction of the unknowns undetermined that cannot be held automatically.
    NotConvergedError
        'min_error' not reached; carries ``history`` (line-of-sight) and ``result`` (the ChainSolution so far).
    """
    if optimizer not in OPTIMIZERS:
        raise InputError("optimizer", f"must be one of {OPTIMIZERS}, got {optimizer!r}")
    if engine not in ENGINES:
        raise InputError("engine", f"must be one of {ENGINES}, got {engine!r}")
    has_marks = len(points_cal) > 0
    if not has_marks and not poses:
        raise InputError("observations", "there are neither marks nor pose observations")
    if has_marks and camera is None:
        raise InputError("camera", "marks need a camera model")
    all_middles = np.concatenate([np.reshape(middles, (-1, 4, 4))] + ([poses["middles"]] if poses else []))
    warnings: list[str] = []
    motion = None
    if handle_degeneracy:
        x, z, warnings, motion = hold_unobservable(all_middles, camera if has_marks else None, x, z)
    if intrinsics is not None and (robot is not None or not has_marks):
        raise InputError("refine_intrinsics", "needs marks, and cannot be combined with noisy robot poses")
    if intrinsics is not None:
        batch = IntrinsicsChainBatch(intrinsics, middles, points_cal, pixels, x, z, pixel_sigma)
    elif robot is not None and has_marks:
        if setup not in ("moving", "stationary"):
            raise InputError("setup", "noisy robot poses need the setup ('moving' or 'stationary')")
        keys = robot_keys(len(points_cal))
        batch = RobotChainBatch(camera, robot["base_H_tool"], setup, points_cal, pixels, x, z, pixel_sigma, keys)
    else:
        batch = ChainBatch(camera, middles, points_cal, pixels, x, z, pixel_sigma) if has_marks else None
    terms = _Terms(
        batch,
        PoseObservations(poses["middles"], poses["measured"], poses["rotation_sigma"], poses["translation_sigma"], x, z)
        if poses
        else None,
    )
    if point_weights is not None and terms.batch is not None:
        terms.batch.set_point_weights(point_weights)
    values = gtsam.Values()
    x.values_insert(values, X_KEY, x.initial_value())
    z.values_insert(values, Z_KEY, z.initial_value())
    graph = gtsam.NonlinearFactorGraph()
    if isinstance(batch, RobotChainBatch):
        for key, t in zip(batch.robot_keys, robot["base_H_tool"]):
            values.insert(key, gtsam.Pose3(t))
        priors = robot_prior_factors(
            robot["base_H_tool"], batch.robot_keys, robot["rotation_sigma"], robot["translation_sigma"]
        )
        for f in priors:
            graph.add(f)
            terms.extra.add(f)  # their cost joins the total
    if isinstance(batch, IntrinsicsChainBatch):
        values.insert(INTRINSICS_KEY, np.zeros(intrinsics.dim))
        prior = intrinsics.prior_factor()
        if prior is not None:
            graph.add(prior)
            terms.extra.add(prior)
    terms.reads_all_values = isinstance(batch, (RobotChainBatch, IntrinsicsChainBatch))
    general = terms.reads_all_values or bool(extensions)
    if engine == "batch" and general:
        raise InputError("engine", "'batch' runs only the plain problem (no robot poses, intrinsics or extensions)")
    use_graph = general or engine == "gtsam"  # the optimiser works on the factor graph

    def add_measurement_factors(g):
        for f in terms.factors(X_KEY, Z_KEY):
            g.add(f)
        return g

    if use_graph:
        add_measurement_factors(graph)  # (the dense batch optimiser does not need them: built on first use)
    builder = None
    if extensions:
        mids = all_middles if image_middles is None else np.asarray(image_middles, dtype=float)
        idx = tuple(images) if images else tuple(range(len(mids)))
        robot_of = {}
        if isinstance(batch, RobotChainBatch):
            # Robot-pose variables by the problem's image index.
            robot_of = dict(zip(robot_images or range(len(points_cal)), batch.robot_keys))
        builder = GraphBuilder(X_KEY, Z_KEY, setup, tuple(names), mids, idx, {"x": x.kind, "z": z.kind}, robot_of)
        for ext in extensions:
            builder._owner = getattr(ext, "name", type(ext).__name__)
            ext.build(builder)
        for key, value in builder.variables.items():
            values.insert(key, value)
        for f in builder.factors:
            graph.add(f)
            terms.extra.add(f)
    if terms.batch is not None:
        _check_start(terms.batch, x.initial_value(), z.initial_value())
    chain = x.matrix(x.initial_value()) @ all_middles @ z.matrix(z.initial_value())
    # (statistics.median of a list: np.median's wrappers cost more than the whole list at 20 images)
    length_scale = float(statistics.median(np.sqrt(np.einsum("mi,mi->m", chain[:, :3, 3], chain[:, :3, 3])).tolist()))
    if handle_degeneracy:
        info0, _ = terms.information_and_decrement(values, x, z, graph if general else None)
        warnings += check_observable(info0, x, z, length_scale)

    def measure(vals) -> tuple[float, float, float]:
        return terms.measure(vals, x, z)

    cost, pix, sight = measure(values)
    hist_pix, hist_sight = [pix], [sight]
    iterations = 0
    converged = False
    reason = ""
    # (Without gtsam's graph: the plain problem has factors on every non-constant unknown.)
    has_variables = values.size() > 0 and (graph.size() > 0 or not use_graph)
    if not has_variables:
        converged, reason = True, "nothing to estimate: every parameter is held"
    elif stop.mode == "min_error" and sight < stop.min_error:
        converged, reason = True, "min_error reached at the start values"
    elif stop.mode == "count_iterations" and stop.max_iterations == 0:
        reason = "max_iterations = 0"
    else:
        if engine == "gtsam":
            opt = _make_optimizer(optimizer, graph, values)
        elif general:
            # gtsam's linearisation and elimination, the iteration driven from here: the factors' callbacks read
            # this Values instead of a copy each (gtsam's optimiser copies it per callback: O(M^2) with robot poses).
            opt = BatchOptimizer(_GraphProblem(graph, values), values, optimizer)
        else:
            # The same LM (or Gauss-Newton) rules on the batch's normal equations: no per-factor callbacks.
            opt = BatchOptimizer(_PlainProblem(terms, x, z), values, optimizer)
        while True:
            prev_cost = cost
            opt.iterate()
            iterations += 1
            values = opt.values()
            cost, pix, sight = measure(values)
            hist_pix.append(pix)
            hist_sight.append(sight)
            settled = prev_cost - cost <= stop.relative_tolerance * prev_cost
            if not settled and not general:
                # The decrease a full Gauss-Newton step would still bring, from the Jacobians the optimiser's next
                # linearisation reuses (the batch caches them). When even that is negligible (1e-3 of the
                # tolerance), stop: the next iteration could only confirm convergence, and LM would try ~10
                # damping values before giving up.
                _, predicted = terms.information_and_decrement(values, x, z)
                settled = predicted <= 1e-3 * stop.relative_tolerance * cost
            if stop.mode == "min_error" and sight < stop.min_error:
                converged, reason = True, f"min_error reached after {iterations} iterations"
                break
            if settled:
                converged = True
                reason = (
                    f"converged after {iterations} iterations (relative cost decrease <= {stop.relative_tolerance:g})"
                )
                if stop.mode == "count_iterations":
                    pad = stop.max_iterations - iterations
                    hist_pix.extend([pix] * pad)
                    hist_sight.extend([sight] * pad)
                break
            if iterations >= stop.max_iterations:
                reason = f"max_iterations = {stop.max_iterations} reached"
                break

    xv, zv = x.values_at(values, X_KEY), z.values_at(values, Z_KEY)
    information, decrement = terms.information_and_decrement(values, x, z, graph if general else None)
    cost, _, _ = measure(values)
    # (The floor: a decrease of (1e-6 sigma)^2 per residual is nothing, whatever the cost; zero-noise data end there.)
    floor = 1e-12 * max(terms.num_residuals, 1)
    if converged and reason.startswith("converged") and decrement > max(_MINIMUM_DECREMENT * cost, floor):
        # The optimiser stopped making progress, but a Gauss-Newton step still predicts a real decrease: it gave
        # up (a weakly observable direction, a bad start), it did not converge.
        converged = False
        reason = (
            f"stopped after {iterations} iterations without reaching a minimum (a Gauss-Newton step still "
            f"predicts a cost decrease of {decrement:.3g} of {cost:.3g})"
        )
        warnings.append(f"The optimiser {reason}: check the start values and the warnings about observability.")
    solution = ChainSolution(
        x_matrix=x.matrix(xv),
        z_matrix=z.matrix(zv),
        x_value=xv,
        z_value=zv,
        x_params=x.params(xv),
        z_params=z.params(zv),
        history_pixels=tuple(hist_pix),
        history_sight=tuple(hist_sight),
        iterations=iterations,
        stop_reason=reason,
        converged=converged,
        newton_decrement=decrement,
        batch=terms.batch,
        information=information,
        cost=cost,
        num_residuals=terms.num_residuals,
        warnings=tuple(warnings),
        motion=motion,
        length_scale=length_scale,
        pose_observations=terms.poses,
        unknowns=(x, z),
        values=values,
        graph_or_builder=graph if use_graph else (lambda: add_measurement_factors(graph)),
        labels=dict(builder.labels) if builder is not None else {},
    )
    if stop.mode == "min_error" and not (hist_sight[-1] < stop.min_error):
        raise NotConvergedError(
            f"MinError: the line-of-sight error {hist_sight[-1]:.6g} did not fall below min_error = "
            f"{stop.min_error:g} ({reason})",
            history=hist_sight,
            result=solution,
        )
    return solution


class _Terms:
    """The measurements of one solve: marks (a ChainBatch), pose observations, extra factors (robot-pose priors,
    extensions)."""

    def __init__(self, batch: ChainBatch | None, poses: PoseObservations | None):
        self.batch, self.poses = batch, poses
        self.extra = gtsam.NonlinearFactorGraph()  # factors whose cost joins the total as gtsam computes it
        self.reads_all_values = False  # the batch reads robot poses or intrinsics from the whole Values

    @property
    def num_residuals(self) -> int:
        n = 0 if self.batch is None else int(2 * self.batch.mask.sum())
        n += 0 if self.poses is None else 6 * len(self.poses)
        return n + sum(self.extra.at(i).dim() for i in range(self.extra.size()))

    def factors(self, x_key: int, z_key: int) -> list:
        """The marks' per-image factors (of the batch's kind) and the pose observations' factors."""
        b = self.batch
        if b is None:
            out = []
        elif isinstance(b, RobotChainBatch):
            out = robot_image_factors(b, x_key, z_key)
        elif isinstance(b, IntrinsicsChainBatch):
            out = intrinsics_image_factors(b, x_key, z_key)
        else:
            out = image_factors(b, x_key, z_key)
        return out + ([] if self.poses is None else self.poses.factors(x_key, z_key))

    def measure(self, values, x, z) -> tuple[float, float, float]:
        """(whitened cost, pixel RMS, line-of-sight RMS); NaN for the metrics of marks when there are none."""
        xv, zv = x.values_at(values, X_KEY), z.values_at(values, Z_KEY)
        cost, pixel_rms, sight_rms = 0.0, math.nan, math.nan
        if self.batch is not None:
            b = self.batch
            if self.reads_all_values:
                b.ensure_values(values, X_KEY, Z_KEY, jacobians=False)
            else:
                b.ensure(xv, zv, jacobians=False)
            marks_cost = float(b.sq_norms.sum())
            cost += marks_cost
            pixel_rms = math.sqrt(marks_cost * b.sigma**2 / b.num_points)
            sight_sq = b.sight_sq if b.full else b.sight_sq[b.mask]
            sight_rms = math.sqrt(float(sight_sq.mean()))
        cost += self._poses_cost(xv, zv)
        if self.extra.size():
            cost += 2.0 * self.extra.error(values)
        return cost, pixel_rms, sight_rms

    def information_and_decrement(self, values, x, z, graph=None) -> tuple[np.ndarray, float]:
        """J^T J of the whitened residuals over the free variables of X and Z (X first), and the Newton decrement.

        With other variables in the graph (robot poses, extensions) the information is the Schur complement
        onto X and Z (from gtsam's Marginals). The decrement, the cost decrease a full Gauss-Newton step would
        predict, is about 0 at a minimum.
        """
        if graph is not None:
            return _general_information(graph, values, x, z)
        info, grad = self.normal_equations(values, x, z)
        if not len(grad):
            return info, 0.0
        try:
            decrement = float(grad @ np.linalg.solve(info, grad))
        except np.linalg.LinAlgError:
            decrement = float(grad @ np.linalg.pinv(info, rcond=1e-14, hermitian=True) @ grad)
        return info, decrement

    def normal_equations(self, values, x, z) -> tuple[np.ndarray, np.ndarray]:
        """``H = J^T J`` (n, n) and ``g = J^T r`` (n,) of the whitened residuals of the marks and the pose
        observations, over the free variables of X and Z (X first; n = x.dim + z.dim, 0 for a constant).

        ``J`` is with respect to the variables' own coordinates (gtsam's retraction). The plain problem only: no
        extra factors, no robot-pose or intrinsics variables. The marks' Jacobians are the batch's compressed
        (M, 7, n) systems, which have the normal equations of the full per-point rows.
        """
        xv, zv = x.values_at(values, X_KEY), z.values_at(values, Z_KEY)
        n = (x.dim if x.kind != "constant" else 0) + (z.dim if z.kind != "constant" else 0)
        info, grad = np.zeros((n, n)), np.zeros(n)
        if n == 0:
            return info, grad
        if self.batch is not None:
            self.batch.ensure(xv, zv, jacobians=True)
            h, g = self.batch.normal_equations()
            info += h
            grad += g
        if self.poses is not None and len(self.poses):
            j, r = self.poses.whitened_jacobians(xv, zv)
            j = j.reshape(-1, n)
            info += j.T @ j
            grad += j.T @ r.reshape(-1)
        return info, grad

    def cost(self, values, x, z) -> float:
        """Sum of squared whitened residuals of the marks and pose observations (the plain problem's cost)."""
        xv, zv = x.values_at(values, X_KEY), z.values_at(values, Z_KEY)
        cost = 0.0
        if self.batch is not None:
            self.batch.ensure(xv, zv, jacobians=False)
            cost += float(self.batch.sq_norms.sum())
        return cost + self._poses_cost(xv, zv)

    def _poses_cost(self, xv, zv) -> float:
        if self.poses is None:
            return 0.0
        return float(np.sum((self.poses.residuals(xv, zv) / self.poses.sigmas) ** 2))


class _PlainProblem:
    """The plain problem's terms at fixed unknowns, as :class:`graphcal.optimizer.BatchOptimizer` wants them."""

    def __init__(self, terms: _Terms, x: PoseUnknown, z: PoseUnknown):
        self.terms, self.x, self.z = terms, x, z
        self.blocks = tuple((k, u.dim) for k, u in ((X_KEY, x), (Z_KEY, z)) if u.kind != "constant")

    def cost(self, values) -> float:
        """Sum of squared whitened residuals at ``values``."""
        return self.terms.cost(values, self.x, self.z)

    def normal_equations(self, values) -> tuple[np.ndarray, np.ndarray]:
        """(H, g) over the free variables of X and Z at ``values`` (X first)."""
        return self.terms.normal_equations(values, self.x, self.z)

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


def _general_information(graph, values, x, z) -> tuple[np.ndarray, float]:
    keys = [k for k, u in ((X_KEY, x), (Z_KEY, z)) if u.kind != "constant"]
    if not keys:
        return np.zeros((0, 0)), 0.0
    try:
        cov = gtsam.Marginals(graph, values).jointMarginalCovariance(keys).fullMatrix()
        lin = graph.linearize(values)
        delta = lin.optimize()
    except RuntimeError as exc:
        raise DegenerateMotionError(
            f"the linear system is singular: some parameters are not observable from these data ({exc})"
        ) from None
    zero = gtsam.VectorValues.Zero(delta)
    decrement = 2.0 * (lin.error(zero) - lin.error(delta))
    return np.linalg.inv(cov), float(decrement)


def _make_optimizer(name: str, graph, values):
    """gtsam's optimiser over the factor graph, with the settings the batch optimiser shares (LMParams)."""
    if name == "lm":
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


def _check_start(batch: ChainBatch, xv, zv) -> None:
    batch.ensure(xv, zv, jacobians=False)
    bad = ~batch.valid & batch.mask
    if bad.any():
        img = int(np.argwhere(bad)[0][0])
        raise ProjectionError(
            "start values",
            f"{int(bad.sum())} plate points cannot be projected at the start poses (behind the camera or outside "
            f"the distortion model's field), first in image {img}: check the start poses and the robot poses' "
            "direction (moving camera: base_H_tool, not tool_H_base)",
        )
