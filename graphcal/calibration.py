"""The Pythonic API: ``calibrate(problem) -> Result``.

Metres and radians throughout; poses are (4, 4) arrays named by their frames. Robot poses enter as
``base_H_tool`` for both setups (see :mod:`graphcal.problem`). The calibration builds the measurement terms of
the engine (:mod:`graphcal.engine`) from the problem and the options, solves, re-estimates noise levels and robust
weights between solves until they settle, and records what it found in a :class:`graphcal.result.Result`.

>>> from graphcal.synthetic import make_scene
>>> scene = make_scene("moving", seed=1)
>>> result = calibrate(scene.problem)
>>> result.cam_H_tool.shape
(4, 4)
"""

from __future__ import annotations

import math
import warnings as _warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import gtsam
import numpy as np

from graphcal.budget import NOISE_FREE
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
    StopRule,
    refinable_parameters,
    solve,
)
from graphcal.errors import GraphcalError, GraphcalWarning, InputError
from graphcal.initialize import closed_form_start, complete_start, plate_poses
from graphcal.model_choice import (
    Assessment,
    ModelRequest,
    assess,
    budget_variable_covariance,
    intrinsics_tests,
    make_budget,
    marks_fit,
    per_image_diagnostic,
    request_model,
    screened_diagnostic,
)
from graphcal.pose import PoseType, as_transform
from graphcal.prediction import base_point_error, expected_mark_error
from graphcal.problem import HandEyeProblem
from graphcal.quality import (
    Covariance,
    covariance_of_variables,
    joint_covariance,
    pixel_noise_covariance,
    pose_chain_errors,
)
from graphcal.result import IterationStats, RefinedIntrinsics, Result, RobotNoise
from graphcal.robust import flag_images, flag_points, outlier_diagnostics, robust_scale, robust_weights

__all__ = ["calibrate", "Result", "start_values"]


def start_values(problem: HandEyeProblem, start: Mapping | None = None) -> dict:
    """Start values of both unknowns, by name (metres).

    ``start`` may name both unknowns (used as they are), one of them (the other by the seed's recipe from image
    0, :func:`graphcal.initialize.complete_start`), or be None (closed form: PnP per image, then AX = ZB).
    """
    x_name, z_name = problem.unknown_names
    start = dict(start or {})
    unknown = set(start) - {x_name, z_name}
    if unknown:
        raise InputError(
            "start", f"names {sorted(unknown)}; a {problem.setup}-camera problem has {x_name!r} and {z_name!r}"
        )
    if x_name in start and z_name in start:
        return {
            x_name: as_transform(start[x_name], f"start[{x_name!r}]"),
            z_name: as_transform(start[z_name], f"start[{z_name!r}]"),
        }
    if x_name in start:
        x, z = complete_start(problem, camera_pose=start[x_name])
    elif z_name in start:
        x, z = complete_start(problem, plate_pose=start[z_name])
    else:
        x, z = closed_form_start(problem.chain_middles, plate_poses(problem))
    return {x_name: x, z_name: z}


def calibrate(
    problem: HandEyeProblem,
    *,
    start: Mapping | None = None,
    hold: Mapping[str, Sequence[str]] | None = None,
    hold_pose_types: Mapping[str, int] | None = None,
    optimizer: str = "lm",
    max_iterations: int = 100,
    relative_tolerance: float = 1e-12,
    pixel_sigma: float | None = None,
    robust: str | None = None,
    robust_threshold: float | None = None,
    drop_outlier_images: bool = False,
    pose_sigmas: tuple[float, float] | None = None,
    robot_noise: tuple[float, float] | None = None,
    estimate_robot_noise: bool = False,
    extensions: Sequence = (),
    refine_intrinsics: Sequence[str] | bool = False,
    intrinsics_sigmas: Mapping[str, float] | None = None,
    model: str = "auto",
) -> Result:
    """Calibrate a hand-eye problem.

    Parameters
    ----------
    problem : HandEyeProblem
    start : dict, optional
        Start values by name ((4, 4) or gtsam.Pose3, metres): both, one (the other from image 0), or none
        (closed form). A telecentric camera needs both.
    hold : dict of str to sequence of str, optional
        Parameters held at their start values, per pose name: any of ``'tx', 'ty', 'tz', 'rx', 'ry', 'rz'``, the
        parameters of the pose in ``hold_pose_types`` (default HALCON type 0: translation in the parent frame,
        rotation R = Rx(rx) Ry(ry) Rz(rz)). Example: ``hold={'base_H_cal': ['tz']}`` keeps the plate's height.
        What the robot motion cannot determine (single-axis motion, a telecentric camera's depth) is held
        automatically, with a warning (graphcal.engine.observability).
    hold_pose_types : dict of str to int, optional
        HALCON pose type code per pose name for ``hold`` and for the parameter covariance (default 0).
    optimizer : {'lm', 'gauss-newton'}
    max_iterations : int
    relative_tolerance : float
        Stop when an iteration lowers the pixel cost by at most this fraction.
    pixel_sigma : float, optional
        Mark noise you declare, pixels: the covariance's pixel part is scaled by it. Without it the pixel noise is
        estimated: the images' own pose fits' floor (the error budget), or the a-posteriori variance factor of the
        chain when the budget is pixel noise alone; ``result.covariance.scale`` says which.
    robust : {None, 'huber', 'cauchy'}
        Per-point robust loss (iteratively reweighted least squares, :mod:`graphcal.robust`).
    robust_threshold : float, optional
        The loss's tuning constant in sigmas (default 1.345 for Huber, 2.3849 for Cauchy).
    drop_outlier_images : bool
        Leave out images more than half of whose marks are outliers, and calibrate again; reported in
        ``result.dropped_images`` and ``result.diagnostics``.
    pose_sigmas : (float, float), optional
        Rotation (rad) and translation (m) standard deviation of the PoseObservation images. Without them both are
        estimated from the residuals (alternating with the solve until they settle).
    robot_noise : (float, float), optional
        The robot's pose accuracy, rotation (rad) and translation (m) standard deviation per component: the
        robot poses of the images with marks become variables with these priors (errors in variables,
        :mod:`graphcal.engine.terms.robot_marks`). Default: exact robot poses.
    estimate_robot_noise : bool
        Estimate the robot's actual noise from the corrections (variance component estimation, starting from
        ``robot_noise`` or 1 mrad / 1 mm), alternating with the solve until it settles; reported in
        ``result.robot_noise``.
    extensions : sequence of Extension
        Extra measurements with their own variables and factors (:mod:`graphcal.extensions`); their results
        are in ``result.extensions``.
    refine_intrinsics : sequence of str or bool
        Camera parameters to refine with the poses (True: all of :func:`graphcal.refinable_parameters`:
        focal length, distortion, principal point); the refined camera is ``result.camera``.
    intrinsics_sigmas : dict, optional
        Standard deviations of the camera's parameters from a previous camera calibration (their units): those
        parameters are refined with these as their prior (all of ``refine_intrinsics`` when it is given).
    model : str
        The error model (:data:`graphcal.model_choice.MODELS`): ``'auto'`` lets the data choose between exact
        robot poses with pixel noise, a per-image error and refined intrinsics by statistical tests
        (docs/quality.md, "The error budget"); or force ``'pixel-noise'``, ``'per-image'``, ``'intrinsics'``,
        ``'intrinsics+per-image'``, ``'robot-noise'``. ``result.model`` names the model used, ``result.error_budget``
        what explains the residuals, ``result.covariance`` includes every component of it.

    Returns
    -------
    Result

    Raises
    ------
    DegenerateMotionError
        The robot motion leaves a direction unobservable that cannot be held automatically.
    """
    if not isinstance(problem, HandEyeProblem):
        raise InputError("problem", f"must be a HandEyeProblem, got {type(problem).__name__}")
    if pixel_sigma is not None and not (math.isfinite(pixel_sigma) and pixel_sigma > 0):
        raise InputError("pixel_sigma", f"must be a finite number > 0, got {pixel_sigma!r}")
    if robust is not None:
        robust_weights(np.ones(1), robust, robust_threshold)  # validates the loss and its constant
    if estimate_robot_noise and robot_noise is None:
        robot_noise = _INITIAL_ROBOT_NOISE
    if robot_noise is not None:
        if len(robot_noise) != 2 or not all(math.isfinite(v) and v > 0 for v in robot_noise):
            raise InputError("robot_noise", f"must be (rotation rad, translation m), both > 0, got {robot_noise!r}")
    request = request_model(model, problem.camera, refine_intrinsics, intrinsics_sigmas, robot_noise is not None)
    if request.model == "robot-noise" and robot_noise is None:
        estimate_robot_noise, robot_noise = True, _INITIAL_ROBOT_NOISE
    intrinsics = None
    if request.refine is not None:
        if robot_noise is not None or not problem.mark_images:
            raise InputError("refine_intrinsics", "needs marks, and cannot be combined with noisy robot poses")
        intrinsics = IntrinsicsModel(problem.camera, request.refine, intrinsics_sigmas)
    options = _Options(
        optimizer,
        max_iterations,
        relative_tolerance,
        pixel_sigma,
        robust,
        robust_threshold,
        pose_sigmas,
        robot_noise,
        estimate_robot_noise,
        tuple(extensions),
        intrinsics,
    )
    EngineChoice(optimizer)  # validates the optimiser's name before any work
    starts = start_values(problem, start)
    unknowns, held_names = _unknowns(problem, starts, hold, hold_pose_types)
    result, solution = _calibrate_model(problem, list(range(problem.num_images)), unknowns, held_names, options,
                                        request)  # fmt: skip
    if drop_outlier_images and result.outlier_images:
        result = _drop_outlier_images(problem, result, solution, held_names, options, request)
    for message in result.warnings:
        _warnings.warn(message, GraphcalWarning, stacklevel=2)
    return result


def _drop_outlier_images(problem, result: Result, solution: Solution, held_names, options, request) -> Result:
    """Calibrate again without the images that do not fit, from where the first calibration ended."""
    dropped = tuple(flag.image for flag in result.outlier_images)
    keep = [i for i in range(problem.num_images) if i not in dropped]
    if len(keep) < 3:
        raise InputError("observations", f"dropping outlier images {list(dropped)} would leave {len(keep)} images")
    restart = _restart(solution)
    kept, _ = _calibrate_model(problem, keep, restart, held_names, options, request)
    listed = ", ".join(
        f"{{image[{k}]}} (RMS {f.rms_px:.3g} px, {100 * f.outlier_fraction:.0f} % outlier marks)"
        for k, f in enumerate(result.outlier_images)
    )
    message = Diagnostic(
        "images-dropped",
        "warning",
        "Dropped images " + listed + ": they do not fit the others (a robot pose paired with the wrong image, or a "
        "mis-detected plate?).",
        images=dropped,
        parameters={"rms": [f.rms_px for f in result.outlier_images]},
    )
    return replace(kept, dropped_images=dropped, diagnostics=kept.diagnostics + (message,), start=result.start)


def _unknowns(problem, starts, hold, hold_pose_types):
    x_name, z_name = problem.unknown_names
    hold = dict(hold or {})
    types = dict(hold_pose_types or {})
    for name in list(hold) + list(types):
        if name not in (x_name, z_name):
            raise InputError("hold", f"names {name!r}; a {problem.setup}-camera problem has {x_name!r} and {z_name!r}")
    unknowns = []
    held_names = {}
    for name in (x_name, z_name):
        words = hold.get(name, ())
        if isinstance(words, str):
            words = [words]
        bad = [w for w in words if w not in PARAMETER_NAMES]
        if bad:
            raise InputError(f"hold[{name!r}]", f"unknown parameters {bad}; use {list(PARAMETER_NAMES)}")
        idx = frozenset(PARAMETER_NAMES.index(w) for w in words)
        pose_type = PoseType.from_code(types.get(name, 0), name=f"hold_pose_types[{name!r}]")
        unknowns.append(PoseUnknown(name, starts[name], pose_type, idx))
        held_names[name] = tuple(PARAMETER_NAMES[i] for i in sorted(idx))
    return unknowns, held_names


@dataclass(frozen=True)
class _Options:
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


# Rounds of re-estimating noise levels and robust weights between solves, at most.
_MAX_ROUNDS = 30
# The robot's noise to start from when it is estimated: 1 mrad, 1 mm.
_INITIAL_ROBOT_NOISE = (1e-3, 1e-3)
# An estimated robot noise above this (deg, mm per component) is not robot noise: a warning says so.
_PLAUSIBLE_ROBOT_NOISE = (0.5, 5.0)
# Pose observations' sigmas (rad, length unit) to start from when they are estimated from the residuals.
_INITIAL_POSE_SIGMAS = (1e-3, 1e-3)


@dataclass(frozen=True)
class _SolveOutcome:
    """One solve and the terms it was built from (the calibration reads their results)."""

    solution: Solution
    marks: MarksTerm | None
    poses: PoseObservationsTerm | None
    extensions: ExtensionsTerm | None


class _Measurements:
    """The terms of a subset of the problem's images, built anew for each solve (weights and sigmas change)."""

    def __init__(self, sub: HandEyeProblem, images: list[int], opt: _Options):
        self.sub, self.images, self.opt = sub, images, opt
        marks = [sub.observations[i] for i in sub.mark_images]
        self.points = [o.points_cal for o in marks]
        self.pixels = [o.pixels for o in marks]
        self.pose_images = list(sub.pose_images)
        self.sigma = 1.0 if opt.pixel_sigma is None else float(opt.pixel_sigma)
        self.stop = StopRule("converge", opt.max_iterations, relative_tolerance=opt.relative_tolerance)

    def solve(self, x, z, weights, pose_sigmas, robot_noise) -> _SolveOutcome:
        marks = self._marks(weights, robot_noise) if self.points else None
        poses = None
        if self.pose_images:
            measured = np.array([self.sub.observations[i].cam_H_cal for i in self.pose_images])
            poses = PoseObservationsTerm(self.sub.chain_middles[self.pose_images], measured, *pose_sigmas)
        extensions = None
        if self.opt.extensions:
            robot_keys = {}
            if robot_noise is not None and marks is not None:  # the robot-pose variables, by the problem's index
                robot_keys = dict(zip((self.images[i] for i in self.sub.mark_images), marks.robot_keys))
            extensions = ExtensionsTerm(
                self.opt.extensions, self.sub.unknown_names, self.sub.chain, self.images, robot_keys
            )
        terms = [t for t in (marks, poses, extensions) if t is not None]
        solution = solve(SolveInput((x, z), terms, self.stop, EngineChoice(self.opt.optimizer)))
        return _SolveOutcome(solution, marks, poses, extensions)

    def _marks(self, weights, robot_noise) -> MarksTerm:
        sub, opt = self.sub, self.opt
        if opt.intrinsics is not None:
            middles = sub.chain_middles[list(sub.mark_images)]
            return IntrinsicsMarksTerm(opt.intrinsics, middles, self.points, self.pixels, self.sigma, weights)
        if robot_noise is not None:
            chain = sub.chain.subset(sub.mark_images)
            return RobotMarksTerm(sub.camera, chain, self.points, self.pixels, *robot_noise, self.sigma, weights)
        middles = sub.chain_middles[list(sub.mark_images)]
        return MarksTerm(sub.camera, middles, self.points, self.pixels, self.sigma, weights)


def _subproblem(problem: HandEyeProblem, images) -> HandEyeProblem:
    return problem if len(images) == problem.num_images else problem.subset(images)


def _calibrate_model(problem, images, unknowns, held_names, opt: _Options, request: ModelRequest):
    """Calibrate on a subset of the images under the requested error model: (Result, Solution)."""
    pixel_sigma, floor_weighted = opt.pixel_sigma, False
    exact = None
    if pixel_sigma is None and (request.robot_noise or _has_own_scales(problem, opt)):
        # The objective also has measurements with their own scales (robot noise, priors, pose observations,
        # extensions): the marks must be weighted by their actual noise, the images' floor, not by 1 px.
        plain = replace(opt, robot_noise=None, estimate_robot_noise=False, intrinsics=None)
        exact = _calibrate_images(problem, images, unknowns, held_names, plain)
        if exact[1].marks is not None:
            sub = _subproblem(problem, images)
            fit = marks_fit(exact[1].marks, exact[1].solution, sub.chain.subset(sub.mark_images))
            unknowns = _restart(exact[1].solution)
            if fit.systems.floor_variance > NOISE_FREE:  # (noise-free marks keep their nominal 1 px)
                pixel_sigma, floor_weighted = math.sqrt(fit.systems.floor_variance) * fit.nominal, True
                opt = replace(opt, pixel_sigma=pixel_sigma)
    if request.robot_noise:
        return _robot_noise_model(problem, images, unknowns, held_names, opt, exact, floor_weighted)
    result, solved = _calibrate_images(problem, images, unknowns, held_names, opt)
    if solved.marks is None:
        return replace(result, model="pose-noise"), solved.solution
    sub = _subproblem(problem, images)
    chain = sub.chain.subset(sub.mark_images)
    fit = marks_fit(solved.marks, solved.solution, chain)
    declared = opt.pixel_sigma is not None
    assessment = assess(fit.systems, declared, request.per_image)
    tests = [assessment.test]
    fixed_cost = None
    notes: list[Diagnostic] = []
    if request.may_refine and fit.systems.full_rank and fit.systems.floor_variance > NOISE_FREE:
        # Are the camera's parameters part of the error? If the marks pull them, refine all of them.
        camera_tests = intrinsics_tests(solved.marks, solved.solution, fit, assessment)
        tests += camera_tests
        if any(t.present for t in camera_tests):
            model = IntrinsicsModel(sub.camera, refinable_parameters(sub.camera))
            refined_opt = replace(opt, intrinsics=model)
            try:
                refined = _calibrate_images(problem, images, _restart(solved.solution), held_names, refined_opt)
            except GraphcalError as exc:  # the images cannot determine the camera: it stays as given
                notes.append(_not_refined(min(t.p_value for t in camera_tests), exc))
            else:
                fixed_cost = float(fit.systems.chain_sq.sum())
                result, solved = refined
                fit = marks_fit(solved.marks, solved.solution, chain)
                assessment = assess(fit.systems, declared, "test")
                tests.append(replace(assessment.test, method=assessment.test.method + ", with the refined camera"))
    name = request.model
    if name == "auto":
        parts = (["intrinsics"] if fit.extra else []) + (["per-image"] if assessment.has_per_image else [])
        name = "+".join(parts) or "pixel-noise"
    with_per_image = assessment.has_per_image or request.per_image == "yes"
    result = _with_budget(sub, images, result, solved, fit, assessment, tuple(tests), fixed_cost, name,
                          with_per_image)  # fmt: skip
    if notes:
        result = replace(result, diagnostics=result.diagnostics + tuple(notes))
    return (_floor_labels(result) if floor_weighted else result), solved.solution


def _not_refined(p_value: float, exc: GraphcalError) -> Diagnostic:
    return Diagnostic(
        "intrinsics-not-refined",
        "warning",
        "The marks pull the camera's parameters away from the given ones (test p = {p:.2g}), but refining "
        "them with the poses failed ({reason}): the camera stays as given, and its error is not in the covariance.",
        parameters={"p": p_value, "reason": str(exc)},
    )


def _has_own_scales(problem: HandEyeProblem, opt: _Options) -> bool:
    """Whether the objective has measurements besides the marks whose sigmas are absolute: the camera's priors
    and pose observations. (Extensions keep their sigmas relative to the marks' 1 px, as documented.)"""
    priors = opt.intrinsics is not None and bool(opt.intrinsics.sigmas)
    return bool(problem.mark_images) and (priors or bool(problem.pose_images))


def _floor_labels(result: Result) -> Result:
    """A result whose marks were weighted by the floor: its covariances' pixel sigma was estimated, not declared."""
    covs = {}
    for name in ("covariance", "pixel_covariance"):
        cov = getattr(result, name)
        if cov is not None and cov.scale == "declared":
            covs[name] = replace(cov, scale="floor")
    return replace(result, **covs)


def _restart(solution: Solution) -> list:
    return [_continue(u, v) for u, v in zip(solution.unknowns, _values(solution))]


def _values(solution: Solution) -> tuple:
    return solution.x_value, solution.z_value


def _with_budget(sub, images, result: Result, solved, fit, assessment: Assessment, tests, fixed_cost, name,
                 with_per_image: bool) -> Result:  # fmt: skip
    """The result with its error budget, the covariance under it, and what it predicts for a new image."""
    solution = solved.solution
    covariance = result.covariance
    components = ("pixels",) + (("per_image",) if with_per_image else ()) + (("intrinsics",) if fit.extra else ())
    if with_per_image:
        cov_vars = budget_variable_covariance(fit, assessment)
        covariance = covariance_of_variables(
            solution.unknowns, _values(solution), cov_vars, "error-budget", result.covariance.variance_factor,
            math.sqrt(assessment.pixel_var) * fit.nominal, extra=fit.extra, components=components,
        )  # fmt: skip
    elif fit.extra:
        covariance = replace(covariance, components=components)
    intrinsics_sigmas = {}
    refined = result.refined_intrinsics
    if refined is not None:
        sd = covariance.standard_deviations[12:]
        intrinsics_sigmas = dict(zip(refined.names, (float(v) for v in sd)))
        refined = replace(refined, standard_deviations=intrinsics_sigmas)
    mark_images = [images[i] for i in sub.mark_images]
    budget = make_budget(fit, assessment, tests, intrinsics_sigmas, fixed_cost, mark_images)
    out = replace(result, covariance=covariance, pixel_covariance=result.covariance, refined_intrinsics=refined,
                  model=name, error_budget=budget)  # fmt: skip
    budget = replace(budget, **_predictions(sub, out))
    diagnostics = out.diagnostics + tuple(screened_diagnostic(budget) + per_image_diagnostic(budget))
    return replace(out, error_budget=budget, diagnostics=diagnostics)


def _predictions(sub: HandEyeProblem, result: Result) -> dict:
    """What the result predicts for a new image like the problem's: mark RMS (px), base-point error (m)."""
    sq, count, distances = 0.0, 0, []
    for i in sub.mark_images:
        points = sub.observations[i].points_cal
        rms = expected_mark_error(result, points, sub.base_H_tool[i])
        sq += rms**2 * len(points)
        count += len(points)
        chain = result.camera_pose @ sub.chain_middles[i] @ result.plate_pose
        distances.append(float(np.linalg.norm(chain[:3, :3] @ points.mean(axis=0) + chain[:3, 3])))
    distance = float(np.median(distances))
    return {
        "new_image_rms": math.sqrt(sq / count),
        "base_point_error": base_point_error(result, distance),
        "plate_distance": distance,
    }


def _robot_noise_model(problem, images, unknowns, held_names, opt: _Options, exact, floor_weighted: bool):
    """The errors-in-variables model: robot poses as variables, each noise component with its own scale (a single
    variance factor would scale the robot's part too): the marks weighted by the floor unless declared."""
    if exact is None:  # a declared pixel sigma: the exact-robot fit only gives the floor and the pixel covariance
        plain = replace(opt, robot_noise=None, estimate_robot_noise=False)
        exact = _calibrate_images(problem, images, unknowns, held_names, plain)
        unknowns = _restart(exact[1].solution)
    if exact[1].marks is None:
        return replace(exact[0], model="pose-noise"), exact[1].solution
    sub = _subproblem(problem, images)
    fit = marks_fit(exact[1].marks, exact[1].solution, sub.chain.subset(sub.mark_images))
    result, eiv = _calibrate_images(problem, images, unknowns, held_names, opt)
    noise = result.robot_noise
    test = assess(fit.systems, True, "no").test
    pixel_var = fit.systems.floor_variance if opt.pixel_sigma is None else (opt.pixel_sigma / fit.nominal) ** 2
    assessment = Assessment(test, pixel_var, noise.rotation_sigma**2, noise.translation_sigma**2)
    budget = make_budget(fit, assessment, (test,), {}, None, [images[i] for i in sub.mark_images])
    covariance = replace(result.covariance, components=("pixels", "robot"))
    out = replace(result, covariance=covariance, pixel_covariance=exact[0].covariance, model="robot-noise",
                  error_budget=budget)  # fmt: skip
    out = replace(out, error_budget=replace(budget, **_predictions(sub, out)))
    return (_floor_labels(out) if floor_weighted else out), eiv.solution


def _calibrate_images(problem, images, unknowns, held_names, opt: _Options) -> tuple[Result, _SolveOutcome]:
    """Calibrate on a subset of the images (indices into ``problem``), robustly if asked."""
    sub = _subproblem(problem, images)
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
                abs(n - o) <= 1e-3 * o or n < 1e-3 * s for n, o, s in zip(new_noise, robot_noise, _INITIAL_ROBOT_NOISE)
            )
            robot_noise = new_noise
        if opt.robust is not None and has_marks:
            norms = [np.sqrt(np.sum(r**2, axis=1)) for r in solved.marks.point_residuals()]
            scale = opt.pixel_sigma if opt.pixel_sigma is not None else robust_scale(np.concatenate(norms))
            new = _pad([robust_weights(n / scale, opt.robust, opt.robust_threshold) for n in norms], solved.marks.mask)
            settled &= weights is not None and np.max(np.abs(new - weights)) < 1e-4
            weights = new
        if settled:
            break
        sol = solved.solution
        x, z = (_continue(u, v) for u, v in zip(sol.unknowns, (sol.x_value, sol.z_value)))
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
            images=tuple(images[i] for i in sub.mark_images),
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


def _estimate_robot_noise(solved: _SolveOutcome, noise) -> tuple[float, float]:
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


def _estimate_pose_sigmas(solved: _SolveOutcome) -> tuple[float, float]:
    """Rotation and translation sigma of the pose observations from their residuals.

    Each is the RMS of its three residual components, corrected for the parameters fitted: with K observations
    (6K residuals) and n free parameters the sums are divided by (3K) * (6K - n) / (6K), sharing the lost degrees
    of freedom in proportion (docs/halcon.md, "Pose observations").
    """
    res = solved.poses.residuals(solved.solution.values)
    k = len(res)
    n = solved.solution.information.shape[0]
    share = max(6 * k - n, 1) / (6 * k)
    rot = float(np.sqrt(np.sum(res[:, :3] ** 2) / (3 * k * share)))
    trans = float(np.sqrt(np.sum(res[:, 3:] ** 2) / (3 * k * share)))
    return max(rot, 1e-12), max(trans, 1e-12)


def _continue(unknown, value):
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


def _per_image(sub: HandEyeProblem, marks: MarksTerm | None):
    """Residuals, line-of-sight distances and weights per image of ``sub`` (empty for pose observations)."""
    m = sub.num_images
    residuals = [np.zeros((0, 2))] * m
    sight = [np.zeros(0)] * m
    weights = [np.zeros(0)] * m
    if marks is not None:
        for k, (r, d, w) in enumerate(zip(marks.point_residuals(), marks.sight_distances(), marks.weights())):
            i = sub.mark_images[k]
            residuals[i], sight[i], weights[i] = r, d, w
    return residuals, sight, weights


def _result(
    sub,
    images,
    unknowns,
    held_names,
    solved: _SolveOutcome,
    opt: _Options,
    robust: bool,
    pose_sigmas=None,
    pose_sigmas_estimated=False,
    robot=None,
    image_names=None,
) -> Result:
    """The Result of one calibration of ``sub`` (the problem's images ``images``; the problem's names)."""
    solution, marks = solved.solution, solved.marks
    x_name, z_name = sub.unknown_names
    residuals, sight, weights = _per_image(sub, marks)
    norms = [np.sqrt(np.sum(r**2, axis=1)) for r in residuals]
    diagnostics = list(solution.diagnostics)
    outlier_points = tuple(np.zeros(0, dtype=int) for _ in range(sub.num_images))
    outlier_images: tuple = ()
    robust_sigma = None
    if marks is not None:
        mark_norms = [norms[i] for i in sub.mark_images]
        scale = opt.pixel_sigma if opt.pixel_sigma is not None else robust_scale(np.concatenate(mark_norms))
        outlier_points = tuple(flag_points(norms, scale))
        outlier_images = tuple(
            replace(f, image=images[sub.mark_images[f.image]]) for f in flag_images(mark_norms, scale, robust)
        )
        diagnostics += outlier_diagnostics(norms, outlier_points, outlier_images, images, scale, robust)
        if robust and opt.pixel_sigma is None:
            robust_sigma = robust_scale(np.concatenate(mark_norms))
    pose_residuals = {}
    if solved.poses is not None:
        res = solved.poses.residuals(solution.values)
        pose_residuals = {images[i]: r for i, r in zip(sub.pose_images, res)}
    nominal = 1.0 if opt.pixel_sigma is None else float(opt.pixel_sigma)
    covariance = _pixel_covariance(solution, marks, opt, robust_sigma, nominal if marks is not None else 1.0)
    error_pose = None
    if sub.camera is None or not sub.camera.is_telecentric:
        chain = solution.x_matrix @ sub.chain_middles @ solution.z_matrix
        error_pose = pose_chain_errors(chain, plate_poses(sub))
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


def _pixel_covariance(solution: Solution, marks, opt: _Options, robust_sigma, nominal: float) -> Covariance:
    """The pixel-noise covariance of the poses, and of the refined camera parameters after them."""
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
