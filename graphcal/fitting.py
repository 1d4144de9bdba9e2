"""One fit of a subset of a problem's images under fixed options: the engine's terms, the rounds that re-estimate
noise levels and robust weights between solves, and the :class:`graphcal.result.Result` record of the fit.

:mod:`graphcal.calibration` runs fits: one for the exact-robot model, another when the data ask for the camera's
refinement or a floor-weighted solve (:mod:`graphcal.model_choice`), a third without outlier images.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from itertools import accumulate

import gtsam
import numpy as np

from graphcal._distributions import chi2_sf
from graphcal.diagnostics import Diagnostic
from graphcal.engine import (
    INTRINSICS_KEY,
    PARAMETER_NAMES,
    EngineChoice,
    ExtensionsTerm,
    IntrinsicsMarksTerm,
    IntrinsicsModel,
    MarksTerm,
    PoseObservationsTerm,
    PoseUnknown,
    RobotMarksTerm,
    Solution,
    Solved,
    SolveInput,
    StartProjectionError,
    StopRule,
    solve,
)
from graphcal.initialize import plate_poses
from graphcal.problem import HandEyeProblem
from graphcal.quality import Covariance, joint_covariance, pixel_noise_covariance, pose_chain_errors
from graphcal.result import IterationStats, RefinedIntrinsics, Result, RobotNoise
from graphcal.robust import (
    OUTLIER_THRESHOLD,
    flag_images,
    flag_points,
    outlier_diagnostics,
    robust_scale,
    robust_weights,
)

__all__ = ["FitOptions", "FitOutcome", "fit_images", "restart_unknown", "subproblem", "INITIAL_ROBOT_NOISE"]


def subproblem(problem: HandEyeProblem, images) -> HandEyeProblem:
    """The problem of the images ``images`` (the problem itself when they are all of them)."""
    return problem if len(images) == problem.num_images else problem.subset(images)


@dataclass(frozen=True)
class FitOptions:
    """The options of one fit, as :func:`graphcal.calibrate` checked them (its parameters of the same names;
    ``intrinsics`` the refined camera parameters' model, or None to hold the camera; ``screened_marks`` the gross
    marks left out of every fit, {problem image: mark rows}: :mod:`graphcal.gross_marks`; ``own_poses`` the
    screen's own plate pose fits, {problem image: (4, 4)}, where the error budget's own fits start)."""

    optimizer: str
    max_iterations: int
    relative_tolerance: float
    pixel_sigma: float | None
    robust: str | None
    robust_threshold: float | None
    pose_sigmas: tuple | None
    robot_noise: tuple | None
    estimate_robot_noise: bool
    extensions: tuple
    intrinsics: IntrinsicsModel | None = None
    screened_marks: Mapping[int, tuple] = field(default_factory=dict)
    own_poses: Mapping[int, np.ndarray] = field(default_factory=dict)


# Rounds of re-estimating noise levels and robust weights between solves, at most.
_MAX_ROUNDS = 30
# The robot's noise to start from when it is estimated: 1 mrad, 1 mm.
INITIAL_ROBOT_NOISE = (1e-3, 1e-3)
# An estimated robot noise above this (deg, mm per component) is not robot noise: a warning says so.
_PLAUSIBLE_ROBOT_NOISE = (0.5, 5.0)
# Pose observations' sigmas (rad, length unit) to start from when they are estimated from the residuals.
_INITIAL_POSE_SIGMAS = (1e-3, 1e-3)


@dataclass(frozen=True)
class FitOutcome:
    """One solve and the terms it was built from (the calibration reads their results); ``own_starts`` (M, 4, 4)
    where the marks' images' own fits start (NaN: at the chain; :func:`graphcal.budget.image_systems`)."""

    solution: Solution
    marks: MarksTerm | None
    poses: PoseObservationsTerm | None
    extensions: ExtensionsTerm | None
    own_starts: np.ndarray | None = None


class _Measurements:
    """The terms of a subset of the problem's images, built anew for each solve (weights and sigmas change)."""

    def __init__(self, sub: HandEyeProblem, images: list[int], opt: FitOptions):
        self.sub, self.images, self.opt = sub, images, opt
        self.mark_images = mark_images = sub.mark_images
        marks = [sub.observations[i] for i in mark_images]
        self.points = [o.points_cal for o in marks]
        self.pixels = [o.pixels for o in marks]
        self.pose_images = list(sub.pose_images)
        self.sigma = 1.0 if opt.pixel_sigma is None else float(opt.pixel_sigma)
        self.stop = StopRule("converge", opt.max_iterations, relative_tolerance=opt.relative_tolerance)
        self.screen = _screen_weights(sub, images, opt.screened_marks, mark_images) if self.points else None
        self.own_starts = _own_starts(sub, images, opt.own_poses, mark_images) if self.points else None

    def solve(self, x, z, weights, pose_sigmas, robot_noise) -> FitOutcome:
        marks = self._marks(weights, robot_noise) if self.points else None
        poses = None
        if self.pose_images:
            measured = np.array([self.sub.observations[i].cam_H_cal for i in self.pose_images])
            poses = PoseObservationsTerm(self.sub.chain_middles[self.pose_images], measured, *pose_sigmas)
        extensions = None
        if self.opt.extensions:
            robot_keys = {}
            if robot_noise is not None and marks is not None:  # the robot-pose variables, by the problem's index
                robot_keys = dict(zip((self.images[i] for i in self.mark_images), marks.robot_keys))
            extensions = ExtensionsTerm(
                self.opt.extensions, self.sub.unknown_names, self.sub.chain, self.images, robot_keys
            )
        terms = [t for t in (marks, poses, extensions) if t is not None]
        try:
            solution = solve(SolveInput((x, z), terms, self.stop, EngineChoice(self.opt.optimizer)))
        except StartProjectionError as exc:  # the marks term counts its own images: name the problem's
            k = self.mark_images[exc.image]
            number = self.images[k]
            label = f"image {number}" if self.sub.image_names is None else f"{self.sub.image_names[k]} (image {number})"
            raise exc.naming(label) from None
        return FitOutcome(solution, marks, poses, extensions, self.own_starts)

    def _marks(self, weights, robot_noise) -> MarksTerm:
        sub, opt = self.sub, self.opt
        if self.screen is not None:  # gross marks stay out, whatever the robust weights say
            weights = self.screen if weights is None else weights * self.screen
        if opt.intrinsics is not None:
            middles = sub.chain_middles[list(self.mark_images)]
            return IntrinsicsMarksTerm(opt.intrinsics, middles, self.points, self.pixels, self.sigma, weights)
        if robot_noise is not None:
            chain = sub.chain.subset(self.mark_images)
            return RobotMarksTerm(sub.camera, chain, self.points, self.pixels, *robot_noise, self.sigma, weights)
        middles = sub.chain_middles[list(self.mark_images)]
        return MarksTerm(sub.camera, middles, self.points, self.pixels, self.sigma, weights)


def _screen_weights(sub: HandEyeProblem, images, screened: Mapping[int, tuple], mark_images) -> np.ndarray | None:
    """(M, Nmax) weights of the marks of ``sub``'s images with marks (``mark_images``): 0 for the screened ones,
    else 1; None when none of them is screened."""
    rows = [screened.get(images[i], ()) for i in mark_images]
    if not any(len(r) for r in rows):
        return None
    out = np.ones((len(rows), max(sub.observations[i].num_points for i in mark_images)))
    for k, r in enumerate(rows):
        out[k, list(r)] = 0.0
    return out


def _own_starts(sub: HandEyeProblem, images, poses: Mapping[int, np.ndarray], mark_images) -> np.ndarray | None:
    """(M, 4, 4) the screen's own fits of ``sub``'s images with marks (``mark_images``; NaN where it has none);
    None without any."""
    found = [poses.get(images[i]) for i in mark_images]
    if all(p is None for p in found):
        return None
    return np.array([np.full((4, 4), np.nan) if p is None else p for p in found])


def fit_images(problem, images, unknowns, held_names, opt: FitOptions) -> tuple[Result, FitOutcome]:
    """Calibrate on a subset of the images (indices into ``problem``), robustly if asked."""
    sub = subproblem(problem, images)
    measurements = _Measurements(sub, images, opt)
    has_marks = bool(measurements.points)
    estimate_pose_sigmas = bool(measurements.pose_images) and opt.pose_sigmas is None
    sigmas = _INITIAL_POSE_SIGMAS if opt.pose_sigmas is None else tuple(float(v) for v in opt.pose_sigmas)
    robot_noise = opt.robot_noise
    solved = measurements.solve(unknowns[0], unknowns[1], None, sigmas, robot_noise)
    weights = None
    settled = True
    # Alternate: re-estimate the noise levels and the marks' robust weights until all settle.
    for _ in range(_MAX_ROUNDS):
        settled = True
        if estimate_pose_sigmas:
            new_sigmas = _estimate_pose_sigmas(solved)
            settled &= np.allclose(new_sigmas, sigmas, rtol=1e-3)
            sigmas = new_sigmas
        if opt.estimate_robot_noise and has_marks:
            new_noise = _estimate_robot_noise(solved, robot_noise)
            # A component far below the data's resolution is "no detectable noise": settled.
            settled &= all(
                abs(n - o) <= 1e-3 * o or n < 1e-3 * s for n, o, s in zip(new_noise, robot_noise, INITIAL_ROBOT_NOISE)
            )
            robot_noise = new_noise
        if opt.robust is not None and has_marks:
            norms = solved.marks.residual_norms()
            scale = opt.pixel_sigma if opt.pixel_sigma is not None else robust_scale(np.concatenate(norms))
            new = _pad([robust_weights(n / scale, opt.robust, opt.robust_threshold) for n in norms], solved.marks.mask)
            settled &= weights is not None and np.max(np.abs(new - weights)) < 1e-4
            weights = new
        if settled:
            break
        sol = solved.solution
        x, z = (restart_unknown(u, v) for u, v in zip(sol.unknowns, (sol.x_value, sol.z_value)))
        solved = measurements.solve(x, z, weights, sigmas, robot_noise)
    extra = []
    if not settled:
        extra.append(
            Diagnostic(
                "noise-not-settled",
                "warning",
                "The re-estimated noise levels / robust weights had not settled after {rounds} rounds; the result "
                "is the last round's.",
                parameters={"rounds": _MAX_ROUNDS},
            )
        )
    if robot_noise is not None and has_marks and opt.estimate_robot_noise:
        extra += _implausible_robot_noise(robot_noise)
    robot = None
    if robot_noise is not None and has_marks:
        marks, values = solved.marks, solved.solution.values
        robot = RobotNoise(
            rotation_sigma=robot_noise[0],
            translation_sigma=robot_noise[1],
            estimated=opt.estimate_robot_noise,
            images=tuple(images[i] for i in measurements.mark_images),
            corrections=marks.corrections(values),
            base_H_tool=marks.estimated_robot_poses(values),
        )
    pose_sigmas = sigmas if measurements.pose_images else None
    result = _result(
        sub,
        images,
        unknowns,
        held_names,
        solved,
        opt,
        weights is not None,
        pose_sigmas,
        estimate_pose_sigmas,
        robot,
        problem.image_names,
    )
    if extra:
        result = replace(result, diagnostics=result.diagnostics + tuple(extra))
    return result, solved


def _implausible_robot_noise(robot_noise) -> list[Diagnostic]:
    rot_deg, trans_mm = math.degrees(robot_noise[0]), 1000 * robot_noise[1]
    if rot_deg <= _PLAUSIBLE_ROBOT_NOISE[0] and trans_mm <= _PLAUSIBLE_ROBOT_NOISE[1]:
        return []
    return [
        Diagnostic(
            "robot-noise-implausible",
            "warning",
            "The estimated robot pose noise ({rot_deg:.3g} deg, {trans_mm:.3g} mm per component) is larger than an "
            "industrial robot's ({limit_deg} deg, {limit_mm} mm): the robot poses are probably absorbing other "
            "model errors (wrong intrinsics: try {option[refine_intrinsics]}; unsynchronised images and poses). "
            "Compare leave_one_out with and without it.",
            parameters={
                "rot_deg": rot_deg,
                "trans_mm": trans_mm,
                "limit_deg": _PLAUSIBLE_ROBOT_NOISE[0],
                "limit_mm": _PLAUSIBLE_ROBOT_NOISE[1],
            },
        )
    ]


def _estimate_robot_noise(solved: FitOutcome, noise) -> tuple[float, float]:
    """Variance component estimate of the robot's rotation and translation noise (docs: robot_marks).

    sigma^2 = sum |eps|^2 / r, with redundancy r = 3M - sum_i trace(Sigma_i) / sigma^2 per group.
    """
    marks, solution = solved.marks, solved.solution
    corrections = marks.corrections(solution.values)
    marginals = gtsam.Marginals(solution.graph, solution.values)
    covs = np.array([marginals.marginalCovariance(k) for k in marks.robot_keys])
    m = len(marks.robot_keys)
    out = []
    for part, sigma in ((slice(0, 3), noise[0]), (slice(3, 6), noise[1])):
        redundancy = 3 * m - float(np.sum(np.trace(covs[:, part, part], axis1=1, axis2=2))) / sigma**2
        out.append(math.sqrt(float(np.sum(corrections[:, part] ** 2)) / max(redundancy, 1e-9)))
    return max(out[0], 1e-12), max(out[1], 1e-12)


def _estimate_pose_sigmas(solved: FitOutcome) -> tuple[float, float]:
    """Rotation and translation sigma of the pose observations from their residuals.

    Each is the root of its three residual components' sum of squares over their redundancy: ``3K - tr(C
    H_part)``, with C the covariance of the free variables (the inverse of the whole objective's information, in
    the current sigmas) and ``H_part`` the rotation or translation rows' information (variance component
    estimation). Alone, the pose observations lose ``n`` degrees of freedom to the n parameters; beside marks,
    which determine most of them, far fewer.
    """
    solution = solved.solution
    res = solved.poses.residuals(solution.values)
    k = len(res)
    jac, _ = solved.poses.observations.whitened_jacobians(*solution.unknowns.values_of(solution.values))
    cov = np.linalg.pinv(solution.information, hermitian=True) if jac.shape[2] else np.zeros((0, 0))
    out = []
    for part in (slice(0, 3), slice(3, 6)):
        rows = jac[:, part, :].reshape(-1, jac.shape[2])
        redundancy = 3 * k - float(np.trace(cov @ (rows.T @ rows))) if rows.size else 3 * k
        out.append(float(np.sqrt(np.sum(res[:, part] ** 2) / max(redundancy, 1.0))))
    return max(out[0], 1e-12), max(out[1], 1e-12)


def restart_unknown(unknown, value):
    """An unknown restarted at its current value (held values unchanged)."""
    if isinstance(unknown, PoseUnknown):
        if unknown.kind in ("reduced", "constant"):
            params = unknown.full_params(value) if unknown.kind == "reduced" else unknown.start_params
            return PoseUnknown(
                unknown.name, unknown.matrix(value), unknown.pose_type, unknown.held, start_params=params
            )
        return PoseUnknown(unknown.name, unknown.matrix(value), unknown.pose_type)
    # An automatically held pose (observability): restart it free; the solver holds it again, at this value.
    return PoseUnknown(unknown.name, unknown.matrix(value), unknown.pose_type)


def _pad(per_image, mask) -> np.ndarray:
    out = np.zeros(mask.shape)
    for i, w in enumerate(per_image):
        out[i, : len(w)] = w
    return out


def _per_image(sub: HandEyeProblem, marks: MarksTerm | None, mark_images):
    """Residuals, their norms, line-of-sight distances and weights per image of ``sub`` (empty for pose
    observations)."""
    m = sub.num_images
    residuals = [np.zeros((0, 2))] * m
    norms = [np.zeros(0)] * m
    sight = [np.zeros(0)] * m
    weights = [np.zeros(0)] * m
    if marks is not None:
        pixels = marks.point_residuals()
        image_norms = marks.residual_norms()
        for k, (r, d, w) in enumerate(zip(pixels, marks.sight_distances(), marks.weights())):
            i = mark_images[k]
            residuals[i], norms[i], sight[i], weights[i] = r, image_norms[k], d, w
    return residuals, norms, sight, weights


# Hits (marks beyond the outlier threshold) up to this many are assigned to their images in Python.
_FEW_HITS = 32
# An image's outlier rows when it has none: one read-only empty array shared by the images.
_NO_MARKS = np.zeros(0, dtype=np.intp)
_NO_MARKS.flags.writeable = False


def _outlier_flags(norms, mark_norms, mark_images, all_norms: np.ndarray, scale: float, robust: bool):
    """``flag_points(norms, scale)`` (as a tuple) and ``flag_images(mark_norms, scale, robust)``, their passes over
    the images only where a mark is beyond the threshold (a few of them: 1e-3 of Gaussian marks); up to
    :data:`_FEW_HITS` such marks, their rows are those of the concatenated test (the same comparison), without
    ``flag_points``. Images without an outlier share one read-only empty array.

    ``all_norms`` is the concatenation of ``mark_norms``, the norms of the images ``mark_images`` of ``norms``.
    """
    hits = np.flatnonzero(all_norms > OUTLIER_THRESHOLD * scale)  # (flag_points' test, all marks at once)
    if not len(hits):
        return (_NO_MARKS,) * len(norms), []
    sizes = [len(n) for n in mark_norms]
    if len(hits) <= _FEW_HITS:  # each hit's image and row found in Python (a few numpy calls cost more)
        starts = list(accumulate(sizes, initial=0))  # (image k's marks are starts[k]:starts[k + 1])
        rows: dict[int, list] = {}
        for h in hits.tolist():
            k = bisect_right(starts, h) - 1
            rows.setdefault(k, []).append(h - starts[k])
        counts = [len(rows.get(k, ())) for k in range(len(sizes))]
        flagged = {mark_images[k]: np.array(r, dtype=np.intp) for k, r in rows.items()}
        points = tuple(flagged.get(i, _NO_MARKS) for i in range(len(norms)))
    else:
        counts = np.bincount(np.searchsorted(np.cumsum(sizes), hits, side="right"), minlength=len(sizes)).tolist()
        hit = {mark_images[k] for k, c in enumerate(counts) if c}
        points = tuple(flag_points([n], scale)[0] if i in hit else _NO_MARKS for i, n in enumerate(norms))
    # flag_images flags an image more than half of whose marks are beyond it: none unless one has half of them.
    half = any(2 * c >= size for c, size in zip(counts, sizes) if c)
    return points, (flag_images(mark_norms, scale, robust) if half else [])


def _result(
    sub,
    images,
    unknowns,
    held_names,
    solved: FitOutcome,
    opt: FitOptions,
    robust: bool,
    pose_sigmas=None,
    pose_sigmas_estimated=False,
    robot=None,
    image_names=None,
) -> Result:
    """The Result of one calibration of ``sub`` (the problem's images ``images``; the problem's names)."""
    solution, marks = solved.solution, solved.marks
    x_name, z_name = sub.unknown_names
    mark_images = sub.mark_images
    residuals, norms, sight, weights = _per_image(sub, marks, mark_images)
    diagnostics = list(solution.diagnostics)
    outlier_images: tuple = ()
    robust_sigma = None
    if marks is None:
        outlier_points = tuple(np.zeros(0, dtype=int) for _ in range(sub.num_images))
    else:
        mark_norms = [norms[i] for i in mark_images]
        all_norms = np.concatenate(mark_norms)
        scale = opt.pixel_sigma if opt.pixel_sigma is not None else robust_scale(all_norms)
        outlier_points, flags = _outlier_flags(norms, mark_norms, mark_images, all_norms, scale, robust)
        outlier_images = tuple(replace(f, image=images[mark_images[f.image]]) for f in flags)
        declared = opt.pixel_sigma is not None
        diagnostics += outlier_diagnostics(norms, outlier_points, outlier_images, images, scale, robust, declared)
        if robust and opt.pixel_sigma is None:
            robust_sigma = scale  # (robust_scale(all_norms), above)
    pose_residuals = {}
    if solved.poses is not None:
        res = solved.poses.residuals(solution.values)
        pose_residuals = {images[i]: r for i, r in zip(sub.pose_images, res)}
    nominal = 1.0 if opt.pixel_sigma is None else float(opt.pixel_sigma)
    covariance = _pixel_covariance(solution, marks, opt, robust_sigma, nominal if marks is not None else 1.0)
    if marks is None and opt.pose_sigmas is not None:
        diagnostics += _declared_pose_sigmas_misfit(solution, opt.pose_sigmas)
    error_pose = None
    if sub.camera is None or not sub.camera.is_telecentric:
        chain = solution.x_matrix @ sub.chain_middles @ solution.z_matrix
        # The per-image PnP poses through the camera the result uses (the refined one, with refined intrinsics).
        seen_by = sub if opt.intrinsics is None else replace(sub, camera=marks.camera)
        error_pose = pose_chain_errors(chain, plate_poses(seen_by))
    extensions = {}
    if solved.extensions is not None:
        labels = solved.extensions.labels
        extensions = solved.extensions.results(Solved(solution.values, solution.graph, labels))
    return Result(
        setup=sub.setup,
        unknown_names=(x_name, z_name),
        poses={x_name: solution.x_matrix, z_name: solution.z_matrix},
        start={x_name: unknowns[0].start, z_name: unknowns[1].start},
        pose_parameters={x_name: solution.x_params, z_name: solution.z_params},
        history_pixels=solution.history_pixels,
        history_metres=solution.history_sight,
        iteration_stats=_iteration_stats(solution),
        iterations=solution.iterations,
        stop_reason=solution.stop_reason,
        converged=solution.converged,
        held=_held_names(held_names, solution),
        residuals=tuple(residuals),
        sight_distances=tuple(sight),
        covariance=covariance,
        error_pose=error_pose,
        diagnostics=tuple(diagnostics),
        point_weights=tuple(weights),
        outlier_points=outlier_points,
        outlier_images=outlier_images,
        dropped_images=(),
        images=tuple(images),
        image_names=image_names,
        pose_residuals=pose_residuals,
        pose_sigmas=pose_sigmas,
        pose_sigmas_estimated=pose_sigmas_estimated,
        robot_noise=robot,
        extensions=extensions,
        camera=sub.camera if opt.intrinsics is None else marks.camera,
        refined_intrinsics=None if opt.intrinsics is None else _refined_intrinsics(marks, solution, covariance),
        information=solution.information,
        newton_decrement=solution.newton_decrement,
        motion=solution.motion,
    )


def _iteration_stats(solution: Solution) -> tuple[IterationStats, ...]:
    return tuple(
        IterationStats(k, cost, pix, sight, damping, accepted)
        for k, (cost, pix, sight, damping, accepted) in enumerate(
            zip(
                solution.history_cost,
                solution.history_pixels,
                solution.history_sight,
                solution.history_damping,
                solution.history_accepted,
            )
        )
    )


# A declared sigma the residuals reject at this chi-square tail probability (the residuals' own size, not chance).
_MISFIT_P = 1e-3


def _declared_pose_sigmas_misfit(solution: Solution, pose_sigmas) -> list[Diagnostic]:
    """'pose-sigmas-misfit' (a warning) when pose pairs' residuals, divided by the declared ``pose_sigmas``
    (rad, m), are too large for them: their sum of squares beyond the chi-square distribution's upper
    ``_MISFIT_P`` tail at the fit's degrees of freedom. The covariance keeps the declared sigmas, so its error bars
    are then too small by about the root of the variance factor; nothing is said when the data are smaller."""
    dof = solution.num_residuals - solution.information.shape[0]
    if dof <= 0:
        return []
    p = chi2_sf(float(solution.cost), dof)
    if not p < _MISFIT_P:
        return []
    factor = float(solution.cost) / dof
    rot, trans = pose_sigmas
    return [
        Diagnostic(
            "pose-sigmas-misfit",
            "warning",
            "The pose residuals are {ratio:.2g} times the declared pose sigmas ({rotation_deg:.3g} deg / "
            "{translation_mm:.3g} mm; variance factor {variance_factor:.3g} over {dof} degrees of freedom, p = "
            "{p:.2g}): the sigmas reported are the declared ones and too small for these data. Leave "
            "{option[pose_sigmas]} out to have the pose sigmas estimated from the residuals.",
            parameters={
                "ratio": math.sqrt(factor),
                "variance_factor": factor,
                "dof": dof,
                "p": p,
                "rotation_deg": math.degrees(rot),
                "translation_mm": 1000.0 * trans,
            },  # fmt: skip
        )
    ]


def _held_names(user_held: dict, solution: Solution) -> dict:
    """The parameters held, per pose: the caller's and the automatic ones (unobservable directions)."""
    out = {}
    for unknown in solution.unknowns:
        names = set(user_held.get(unknown.name, ()))
        if isinstance(unknown, PoseUnknown):
            names |= {PARAMETER_NAMES[i] for i in unknown.held}
        else:  # AxisHeldPoseUnknown: the translation along one direction
            names.add("t_along_axis")
        out[unknown.name] = tuple(sorted(names, key=lambda n: (PARAMETER_NAMES + ("t_along_axis",)).index(n)))
    return out


def _pixel_covariance(solution: Solution, marks, opt: FitOptions, robust_sigma, nominal: float) -> Covariance:
    """The pixel-noise covariance of the poses, and of the refined camera parameters after them. Pose pairs alone
    with declared ``pose_sigmas``: the residuals were divided by them, which the covariance keeps (declared, as a
    declared pixel sigma is: their misfit is the cross-check's to say, not a rescaling's to hide)."""
    if marks is None and opt.pose_sigmas is not None:
        return joint_covariance(solution, 1.0, None, 1.0)
    if opt.intrinsics is None or marks is None:
        return joint_covariance(solution, opt.pixel_sigma, robust_sigma, nominal)
    model = marks.model
    keys = solution.unknowns.keys() + [INTRINSICS_KEY]
    joint = gtsam.Marginals(solution.graph, solution.values).jointMarginalCovariance(keys).fullMatrix()
    extra = tuple(zip(model.names, (float(s) for s in model.scales)))
    return pixel_noise_covariance(solution, joint, opt.pixel_sigma, robust_sigma, nominal, extra)


def _refined_intrinsics(marks, solution: Solution, covariance: Covariance) -> RefinedIntrinsics | None:
    """The refined camera parameters (``marks`` is an IntrinsicsMarksTerm), their standard deviations."""
    model = marks.model
    sd = covariance.standard_deviations[12:]
    return RefinedIntrinsics(
        names=model.names,
        start=dict(zip(model.names, model.start)),
        refined=marks.refined(solution.values),
        standard_deviations=dict(zip(model.names, (float(v) for v in sd))),
        prior_sigmas=dict(model.sigmas),
    )
