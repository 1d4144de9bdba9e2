"""The Pythonic API: ``calibrate(problem) -> Result``.

Metres and radians throughout; poses are (4, 4) arrays named by their frames. Robot poses enter as
``base_H_tool`` for both setups (see :mod:`graphcal.problem`). The calibration builds the measurement terms of
the engine (:mod:`graphcal.engine`) from the problem and the options and solves (:mod:`graphcal.fitting`: one fit,
with the rounds that re-estimate noise levels and robust weights), then asks what explains the residuals
(:mod:`graphcal.model_choice`: the error budget, the camera's refinement when the data call for it) and records
the covariance under that model, and what it predicts for a new image, in a :class:`graphcal.result.Result`.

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
from typing import Any

import numpy as np

from graphcal.budget import NOISE_FREE, discrepancy_statistics, image_systems, is_outlier, outlier_excess
from graphcal.budget_result import BudgetInput, with_budget
from graphcal.camera_changes import mismatch_diagnostic
from graphcal.convergence import not_converged_diagnostic
from graphcal.diagnostics import Diagnostic
from graphcal.engine import (
    PARAMETER_NAMES,
    EngineChoice,
    IntrinsicsModel,
    MarksTerm,
    PoseUnknown,
    Solution,
    refinable_parameters,
)
from graphcal.errors import DegenerateMotionError, GraphcalError, GraphcalWarning, InputError, InputMistakeError
from graphcal.fitting import INITIAL_ROBOT_NOISE, FitOptions, fit_images, restart_unknown, subproblem
from graphcal.gross_marks import screen_problem
from graphcal.holds import arbitrary_holds, refuse_guessed_holds, with_hold_notes
from graphcal.initialize import closed_form_start, complete_start, plate_poses
from graphcal.model_choice import (
    Assessment,
    ModelRequest,
    assess,
    intrinsics_tests,
    make_budget,
    marks_fit,
    request_model,
)
from graphcal.no_start import array_diagnosis, explained
from graphcal.options import check_mark_options, check_options, check_pose_pair_options
from graphcal.plate_scale import plate_scale, plate_scale_diagnostic
from graphcal.pose import PoseType, as_transform
from graphcal.prediction import image_set_predictions
from graphcal.problem import HandEyeProblem, Observation
from graphcal.repeats import pose_labels
from graphcal.result import Result
from graphcal.robust import robust_weights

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
        cam_H_cal = plate_poses(problem)
        try:
            x, z = closed_form_start(problem.chain_middles, cam_H_cal)
        except DegenerateMotionError as exc:
            raise explained(problem, cam_H_cal, exc) from None
    return {x_name: x, z_name: z}


# The chain's reprojection RMS this many times the images' own floor: the usual input mistakes are tried.
_CLOSES_BADLY = 3.0


def _with_input_mistake(problem: HandEyeProblem, result: Result) -> Result:
    """A chain that closes far worse than the images' own fits (or pose pairs): the usual input mistake that explains
    it (graphcal.mistakes), as an error-severity diagnostic of the result."""
    budget = result.error_budget
    if budget is not None and not budget.chain_rms > _CLOSES_BADLY * budget.floor_rms:
        return result
    if problem.camera is not None and problem.camera.is_telecentric:
        return result
    diagnosis = array_diagnosis(problem, plate_poses(problem))
    if not diagnosis.named:
        return result
    return replace(result, diagnostics=result.diagnostics + (diagnosis.diagnostic(),))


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
    diagnose_mistakes: bool = True,
    warn: bool = True,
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
        estimated from the residuals (alternating with the solve until they settle). Given for pose pairs alone,
        the covariance keeps them (scale 'declared'), and a 'pose-sigmas-misfit' warning says when the residuals
        are too large for them.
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
    diagnose_mistakes : bool
        When the chain closes far worse than the images' own fits (its reprojection RMS above 3 times their floor,
        or pose pairs), try the usual input mistakes (:mod:`graphcal.mistakes`) and add the one that explains the
        data as an error-severity ``'input-mistake'`` diagnostic. (Start values that reproduce no plate pose are
        always explained.)
    warn : bool
        Issue each diagnostic of severity 'warning' or 'error' as a :class:`~graphcal.errors.GraphcalWarning`
        ('info' ones only in ``result.diagnostics``; False: none, only in the result: the folds of a cross-check,
        whose findings are the cross-check's to report).

    Returns
    -------
    Result

    Raises
    ------
    InputError
        An option of the wrong type or value, naming it (:mod:`graphcal.options`); ``robust``,
        ``drop_outlier_images``, ``pixel_sigma`` or a ``model`` other than 'auto' for a problem without marks (pose
        pairs: there are no marks to down-weight, images to drop by their marks or pixel noise to declare or
        model); ``pose_sigmas`` for a problem without pose observations; ``robust_threshold`` without ``robust``;
        ``hold`` without any ``start`` (the value held would be graphcal's own estimate).
    InputMistakeError
        Start values that reproduce no plate pose, explained by one of the usual input mistakes (poses in mm,
        the inverse robot pose direction, ...; :mod:`graphcal.mistakes`), naming it.
    ProjectionError
        (``StartProjectionError``) Start values that put the plate behind the camera or outside the camera model's
        valid region.
    DegenerateMotionError
        The robot motion leaves a direction unobservable that cannot be held automatically, or the data leave the
        linear system singular.

    A result that did not converge is returned with a 'not-converged' diagnostic (severity 'error'), issued as a
    warning with the others.
    """
    if not isinstance(problem, HandEyeProblem):
        raise InputError("problem", f"must be a HandEyeProblem, got {type(problem).__name__}")
    check_options(start=start, hold=hold, hold_pose_types=hold_pose_types, optimizer=optimizer,
                  max_iterations=max_iterations, relative_tolerance=relative_tolerance, pixel_sigma=pixel_sigma,
                  robust=robust, robust_threshold=robust_threshold, drop_outlier_images=drop_outlier_images,
                  pose_sigmas=pose_sigmas, robot_noise=robot_noise, estimate_robot_noise=estimate_robot_noise,
                  extensions=extensions, refine_intrinsics=refine_intrinsics, intrinsics_sigmas=intrinsics_sigmas,
                  model=model)  # fmt: skip
    refuse_guessed_holds(hold, start, problem.unknown_names)
    if not problem.mark_images:  # (options that act on marks would be ignored in silence)
        check_pose_pair_options(robust, drop_outlier_images, pixel_sigma, model)
    check_mark_options(pose_sigmas, bool(problem.pose_images))
    if robust is not None:
        robust_weights(np.ones(1), robust, robust_threshold)  # validates the loss and its constant
    robot_noise = _checked_robot_noise(robot_noise, estimate_robot_noise)
    request = request_model(model, problem.camera, refine_intrinsics, intrinsics_sigmas, robot_noise is not None)
    if request.model == "robot-noise" and robot_noise is None:
        estimate_robot_noise, robot_noise = True, INITIAL_ROBOT_NOISE
    intrinsics = None
    if request.refine is not None:
        if robot_noise is not None or not problem.mark_images:
            raise InputError("refine_intrinsics", "needs marks, and cannot be combined with noisy robot poses")
        intrinsics = IntrinsicsModel(problem.camera, request.refine, intrinsics_sigmas)
    # Gross marks, found by each image's own fit (no robot pose involved), are left out of every fit.
    screen = screen_problem(problem)
    options = FitOptions(optimizer, max_iterations, relative_tolerance, pixel_sigma, robust, robust_threshold,
                         pose_sigmas, robot_noise, estimate_robot_noise, tuple(extensions), intrinsics,
                         screened_marks=screen.by_image(), own_poses=screen.poses)  # fmt: skip
    EngineChoice(optimizer)  # validates the optimiser's name before any work
    starts, named = _start_values(_without_marks(problem, screen.by_image()), start, drop_outlier_images)
    unknowns, held_names = _unknowns(problem, starts, hold, hold_pose_types)
    result, solution = _calibrate_distinct(problem, unknowns, held_names, options, request)
    if drop_outlier_images and result.outlier_images:
        result = _drop_outlier_images(problem, result, solution, held_names, options, request)
    if named is not None and not set(named.images) <= set(result.dropped_images):
        # Started from the other images, the calibration did not find the named image an outlier (it settled
        # elsewhere: a review saw visp 70 deg off with nothing dropped): the chain test's refusal stands.
        raise named
    result = with_hold_notes(result, problem, unknowns, held_names)
    if not start:
        result = arbitrary_holds(result)
    if screen.marks:
        result = replace(result, diagnostics=tuple(screen.diagnostics()) + result.diagnostics)
    if diagnose_mistakes:
        result = _with_input_mistake(problem, result)
    if not result.converged:
        result = replace(result, diagnostics=(not_converged_diagnostic(result),) + result.diagnostics)
    mismatch = mismatch_diagnostic(result)  # the poses hold with the refined camera only
    if mismatch is not None:
        result = replace(result, diagnostics=result.diagnostics + (mismatch,))
    # Warnings for what deserves a look; 'info' findings (the result stands) stay in result.diagnostics, so that
    # a program that turns warnings into errors still runs a good calibration.
    for diagnostic in result.diagnostics if warn else ():
        if diagnostic.severity != "info":
            _warnings.warn(diagnostic.message, GraphcalWarning, stacklevel=2)
    return result


# The chain test's mistakes of one image, whose image drop_outlier_images leaves out when no start values fit.
_ONE_IMAGE = ("bad-pose", "reversed-corners")


def _start_values(problem: HandEyeProblem, start, drop_outlier_images: bool) -> tuple[dict, Any]:
    """(:func:`start_values` (of the problem without its gross marks: PnP would follow one), None); with
    ``drop_outlier_images``, when none fit and the chain test names one image (a bad robot pose, reversed corners),
    (those of the other images, the chain test's error): the calibration must then find that image an outlier and
    drop it, or the error is raised."""
    try:
        return start_values(problem, start), None
    except InputMistakeError as exc:
        if not (drop_outlier_images and exc.mistake in _ONE_IMAGE and len(exc.images) == 1):
            raise
        keep = [i for i in range(problem.num_images) if i not in exc.images]
        return start_values(problem.subset(keep), start), exc


def _without_marks(problem: HandEyeProblem, screened: Mapping[int, Sequence[int]]) -> HandEyeProblem:
    """The problem without the marks ``screened`` ({image: mark rows}; the problem itself when there are none)."""
    if not screened:
        return problem
    obs = list(problem.observations)
    for image, rows in screened.items():
        keep = np.ones(obs[image].num_points, dtype=bool)
        keep[list(rows)] = False
        obs[image] = Observation(obs[image].points_cal[keep], obs[image].pixels[keep])
    return replace(problem, observations=tuple(obs))


def _checked_robot_noise(robot_noise, estimate: bool) -> tuple | None:
    """The robot noise to start from (the default one when it is to be estimated), checked."""
    if estimate and robot_noise is None:
        robot_noise = INITIAL_ROBOT_NOISE
    if robot_noise is not None:
        if len(robot_noise) != 2 or not all(math.isfinite(v) and v > 0 for v in robot_noise):
            raise InputError("robot_noise", f"must be (rotation rad, translation m), both > 0, got {robot_noise!r}")
    return robot_noise


def _drop_outlier_images(problem, result: Result, solution: Solution, held_names, options, request) -> Result:
    """Calibrate again without the images that do not fit, from where the first calibration ended."""
    dropped = tuple(flag.image for flag in result.outlier_images)
    keep = [i for i in result.images if i not in dropped]
    if len(keep) < 3:
        named = ", ".join(problem.image_name(i) if problem.image_names is None else f"{problem.image_name(i)} ({i})"
                          for i in dropped)  # fmt: skip
        raise InputError("drop_outlier_images", f"dropping the outlier images {named} would leave {len(keep)} of "
                         f"{problem.num_images} images; a calibration needs at least 3")  # fmt: skip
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
        "mis-detected plate?)." + _reversed_words(problem, kept, dropped),
        images=dropped,
        parameters={"rms": [f.rms_px for f in result.outlier_images]},
    )
    earlier = tuple(d for d in result.diagnostics if d.code == "copies-used-once")
    return replace(kept, dropped_images=tuple(sorted(result.dropped_images + dropped)),
                   diagnostics=earlier + kept.diagnostics + (message,), start=result.start)  # fmt: skip


def _reversed_words(problem, kept: Result, dropped) -> str:
    """What the images-dropped warning adds for dropped images whose corners look reversed (graphcal.corner_order);
    fields ``{image[k]}`` of the dropped images' positions."""
    from graphcal.corner_order import reversed_images

    found = reversed_images(problem, kept.poses, dropped)
    return "".join(
        f" The corners of {{image[{dropped.index(i)}]}} look reversed: its plate pose turned 180 deg about the plate's "
        "normal fits the robot pose; check the detection's corner order."
        for i in found
    )


def _calibrate_distinct(problem, unknowns, held_names, options: FitOptions, request: ModelRequest):
    """Calibrate with each copy of an image used once (:func:`copies_of_images`; the copies are dropped images,
    named by a 'copies-used-once' warning): (Result, Solution)."""
    copies, labels = _copies_and_labels(problem)
    images = [i for i in range(problem.num_images) if i not in copies]
    if len(images) < 3:
        raise InputError("observations", f"{len(images)} distinct images ({len(copies)} are copies of others): "
                         "a hand-eye calibration needs at least 3")  # fmt: skip
    distinct = len(labels) > 0 and int(labels.max()) + 1 == len(labels)  # (no robot pose repeats: none in a subset)
    result, solution = _calibrate_model(problem, images, unknowns, held_names, options, request, distinct)
    if copies:
        result = replace(result, dropped_images=tuple(sorted(copies)),
                         diagnostics=result.diagnostics + (_copies_diagnostic(copies),))  # fmt: skip
    return result, solution


def copies_of_images(problem: HandEyeProblem) -> dict[int, int]:
    """The images that are copies of an earlier one, ``{copy: original}`` (problem indices): the same robot pose
    (:func:`graphcal.repeats.find_repeats`' tolerances) and identical marks (or, for pose observations, an
    identical plate pose). A copy carries no information of its own: it is used once."""
    return _copies_and_labels(problem)[0]


def _copies_and_labels(problem: HandEyeProblem) -> tuple[dict[int, int], np.ndarray]:
    """:func:`copies_of_images`, and the problem's robot pose labels it is found from
    (:func:`graphcal.repeats.pose_labels`)."""
    labels = pose_labels(problem.base_H_tool, checked=True)
    if len(labels) == 0 or int(labels.max()) + 1 == len(labels):  # (no pose repeats: no image can be a copy)
        return {}, labels
    first: dict[tuple, int] = {}
    out: dict[int, int] = {}
    for i, o in enumerate(problem.observations):
        content = o.pixels if isinstance(o, Observation) else np.asarray(o.cam_H_cal, dtype=float)
        # The values' bytes (finite values, -0.0 as 0.0: equal bytes <=> equal values): linear in the images.
        key = (int(labels[i]), isinstance(o, Observation), content.shape, (content + 0.0).tobytes())
        if key in first:
            out[i] = first[key]
        else:
            first[key] = i
    return out, labels


def _copies_diagnostic(copies: dict[int, int]) -> Diagnostic:
    pairs = sorted(copies.items())
    listed = "; ".join(f"{{image[{2 * k}]}} repeats {{image[{2 * k + 1}]}}" for k in range(len(pairs)))
    return Diagnostic(
        "copies-used-once",
        "warning",
        f"Images that repeat another (the same robot pose and the same marks) are used once: {listed}. A copy adds "
        "no information; check the image list and the pairing of images and robot poses.",
        images=tuple(i for pair in pairs for i in pair),
        parameters={"copies": len(pairs)},
    )


# HALCON type 0, the pose type of an unknown hold_pose_types does not name (PoseType.from_code(0)).
_DEFAULT_POSE_TYPE = PoseType.from_code(0)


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
        pose_type = (
            PoseType.from_code(types[name], name=f"hold_pose_types[{name!r}]") if name in types else _DEFAULT_POSE_TYPE
        )
        unknowns.append(PoseUnknown(name, starts[name], pose_type, idx))
        held_names[name] = tuple(PARAMETER_NAMES[i] for i in sorted(idx))
    if all(len(held) == len(PARAMETER_NAMES) for held in held_names.values()):
        raise InputError("hold", f"holds all six parameters of both {x_name!r} and {z_name!r}: nothing is left "
                         "to estimate (hold fewer)")  # fmt: skip
    return unknowns, held_names


def _calibrate_model(problem, images, unknowns, held_names, opt: FitOptions, request: ModelRequest,
                     distinct_poses: bool = False):  # fmt: skip
    """Calibrate on a subset of the images under the requested error model: (Result, Solution);
    ``distinct_poses``: the problem's robot poses repeat none (so each image is its own pose's label)."""
    opt, unknowns, exact, floor_weighted = _weighted(problem, images, unknowns, held_names, opt, request)
    if request.robot_noise:
        return _robot_noise_model(problem, images, unknowns, held_names, opt, exact, floor_weighted, request)
    result, solved = fit_images(problem, images, unknowns, held_names, opt)
    if solved.marks is None:
        return replace(result, model="pose-noise"), solved.solution
    sub = subproblem(problem, images)
    chain = sub.chain.subset(sub.mark_images)
    labels = np.arange(len(chain)) if distinct_poses else None  # (else marks_fit finds them)
    floor_rounds = _FLOOR_ROUNDS if floor_weighted and opt.intrinsics is not None else 0
    # (The own fits start at the screen's where their floor only enters the budget; where it weights the next
    # solve they start at the chain, as before: the rounding of where they stop must not reach the poses.)
    fit = marks_fit(solved.marks, solved.solution, chain, None if floor_rounds else solved.own_starts, labels)
    for _ in range(floor_rounds):
        # A camera refined with its priors has its own floor (a wrong camera inflated the first one): weight the
        # marks by it, until it settles.
        floor = math.sqrt(fit.systems.floor_variance) * fit.nominal
        if abs(floor - opt.pixel_sigma) <= 1e-3 * opt.pixel_sigma:
            break
        opt = replace(opt, pixel_sigma=floor)
        result, solved = fit_images(problem, images, _restart(solved.solution), held_names, opt)
        fit = marks_fit(solved.marks, solved.solution, chain, pose_group=labels)
    # Pixel noise alone, exact robot poses, the camera as given (or as its refinement was asked for): HALCON's
    # meaning of the quality outputs.
    pixel_covariance = result.covariance
    declared = opt.pixel_sigma is not None
    judged = _judge(problem, images, solved, fit, declared, request.per_image, held_names, opt)
    tests = [judged.assessment.test]
    fixed_cost = None
    notes: list[Diagnostic] = []
    if request.may_refine and fit.systems.full_rank and fit.systems.floor_variance > NOISE_FREE:
        # Are the camera's parameters part of the error? If the marks pull them, refine all of them.
        camera_tests = intrinsics_tests(judged.solved.marks, judged.solved.solution, judged.fit, judged.own)
        if judged.assessment.test.left_out:  # (the tests were of the fit without those images)
            camera_tests = tuple(replace(t, left_out=judged.assessment.test.left_out) for t in camera_tests)
        tests += camera_tests
        if any(t.present for t in camera_tests):
            model = IntrinsicsModel(sub.camera, refinable_parameters(sub.camera))
            refined_opt = replace(opt, intrinsics=model)
            try:
                refined = fit_images(problem, images, _restart(solved.solution), held_names, refined_opt)
            except GraphcalError as exc:  # the images cannot determine the camera: it stays as given
                notes.append(_not_refined(min(t.p_value for t in camera_tests), exc))
            else:
                fixed_cost = float(fit.systems.chain_sq.sum())
                result, solved = refined
                fit = marks_fit(solved.marks, solved.solution, chain, solved.own_starts, labels)
                judged = _judge(problem, images, solved, fit, declared, "test", held_names, refined_opt)
                refined_test = judged.assessment.test
                tests.append(replace(refined_test, method=refined_test.method + ", with the refined camera",
                                     label="per-image, refined camera"))  # fmt: skip
    assessment = judged.assessment
    name = request.model
    if name == "auto":
        parts = (["intrinsics"] if fit.extra else []) + (["per-image"] if assessment.has_per_image else [])
        name = "+".join(parts) or "pixel-noise"
    with_per_image = assessment.has_per_image or request.per_image == "yes"
    budget_input = BudgetInput(fit, assessment, tuple(tests), fixed_cost, name, with_per_image, request.model,
                                any(held_names.values()))  # fmt: skip
    result = with_budget(sub, images, result, solved, budget_input, pixel_covariance)
    if notes:
        result = replace(result, diagnostics=result.diagnostics + tuple(notes))
    return (_floor_labels(result) if floor_weighted else result), solved.solution


# Rounds of re-weighting the marks by the refined camera's floor, at most.
_FLOOR_ROUNDS = 5


def _weighted(problem, images, unknowns, held_names, opt: FitOptions, request: ModelRequest):
    """The options with the marks weighted by the images' floor when the objective has measurements with absolute
    sigmas (robot noise, the camera's priors, pose observations, extensions) and no pixel sigma was declared: then
    the marks must be weighted by their actual noise, not by 1 px. Returns (options, unknowns to start from, the
    exact-robot fit that gave the floor or None, whether the floor weights the marks)."""
    if opt.pixel_sigma is not None or not (request.robot_noise or _has_own_scales(problem, opt)):
        return opt, unknowns, None, False
    # The floor is the marks' own: the exact-robot fit of the marks (and pose observations) gives it.
    plain = replace(opt, robot_noise=None, estimate_robot_noise=False, intrinsics=None, extensions=())
    exact = fit_images(problem, images, unknowns, held_names, plain)
    if exact[1].marks is None:
        return opt, unknowns, exact, False
    sub = subproblem(problem, images)
    fit = marks_fit(exact[1].marks, exact[1].solution, sub.chain.subset(sub.mark_images))  # (its floor weights)
    unknowns = _restart(exact[1].solution)
    if fit.systems.floor_variance <= NOISE_FREE:  # (noise-free marks keep their nominal 1 px)
        return opt, unknowns, exact, False
    return replace(opt, pixel_sigma=math.sqrt(fit.systems.floor_variance) * fit.nominal), unknowns, exact, True


@dataclass(frozen=True)
class _Judged:
    """The per-image assessment of a fit, and the fit it was judged on.

    ``assessment``: the screened positions in the fit's images, with the test and the per-image size of the fit
    judged; ``own``: the same relative to the judged fit (for the camera tests); ``fit``, ``solved``: the judged
    fit (the fit itself, or a refit without the screened images).
    """

    assessment: Assessment
    own: Assessment
    fit: Any
    solved: Any


def _judge(problem, images, solved, fit, declared: bool, per_image: str, held_names, opt) -> _Judged:
    """Assess a fit; with images screened as gross errors, judge a refit without them (their pull moved the chain
    further than the linearised screening follows), and say so in the tests (``left_out``).

    The screened images are then judged again, each against the refit's prediction of it: an image that only
    looked off because the gross error had pulled the chain is put back (at most three rounds).
    """
    extra = len(fit.extra)
    first = assess(fit.systems, declared, per_image, extra, fit.pose_group)
    screened = set(first.screened)  # positions in the fit's images
    sub = subproblem(problem, images)
    if not screened:
        return _Judged(first, first, fit, solved)
    for _ in range(3):
        if not screened:  # the refit put every screened image back: the whole fit stands, nothing screened
            cleared = replace(first, screened=(), excess=())
            return _Judged(cleared, cleared, fit, solved)
        out = {sub.mark_images[i] for i in screened}  # positions in sub
        kept = [images[k] for k in range(len(images)) if k not in out]
        clean = fit_images(problem, kept, _restart(solved.solution), held_names, opt)[1]
        clean_sub = subproblem(problem, kept)
        clean_fit = marks_fit(clean.marks, clean.solution, clean_sub.chain.subset(clean_sub.mark_images),
                             clean.own_starts)  # fmt: skip
        own = assess(clean_fit.systems, declared, per_image, extra, clean_fit.pose_group)
        excess = _still_outlying(solved, clean.solution, sub, screened, own)
        still = set(excess)
        if still == screened:
            break
        screened = still
    test = replace(own.test, left_out=tuple(sorted(images[sub.mark_images[i]] for i in screened)))
    order = tuple(sorted(screened))
    assessment = Assessment(test, own.pixel_var, own.rot_var, own.trans_var, order, tuple(excess[i] for i in order))
    return _Judged(assessment, replace(own, test=test), clean_fit, clean)


def _still_outlying(solved, clean_solution, sub, screened: set, own: Assessment) -> dict:
    """The screened images (positions) that the refit without them still finds outside its budget: {position: its
    statistic over the threshold (:func:`graphcal.budget.outlier_excess`)}; ``solved`` the fit of all of them."""
    marks = solved.marks
    term = MarksTerm(marks.camera, marks.middles, marks.points_cal, marks.pixels, marks.pixel_sigma,
                     marks.point_weights)  # fmt: skip
    term.bind(clean_solution.unknowns)
    term.evaluate(clean_solution.values, jacobians=True)
    systems = image_systems(term.batch, sub.chain.subset(sub.mark_images), clean_solution.x_value,
                            clean_solution.z_value, solved.own_starts)  # fmt: skip
    keep = np.ones(len(systems.counts), dtype=bool)
    keep[sorted(screened)] = False
    statistics = discrepancy_statistics(systems, own.pixel_var, own.rot_var, own.trans_var, keep)
    return {
        i: outlier_excess(statistics[i], statistics[keep])
        for i in screened
        if is_outlier(statistics[i], statistics[keep])
    }


def _not_refined(p_value: float, exc: GraphcalError) -> Diagnostic:
    return Diagnostic(
        "intrinsics-not-refined",
        "warning",
        "The marks pull the camera's parameters away from the given ones (test p = {p:.2g}), but refining "
        "them with the poses failed ({reason}): the camera stays as given, and its error is not in the covariance.",
        parameters={"p": p_value, "reason": str(exc)},
    )


def _has_own_scales(problem: HandEyeProblem, opt: FitOptions) -> bool:
    """Whether the objective has measurements besides the marks whose sigmas are absolute: the camera's priors,
    pose observations, extensions (a second camera's pixel sigma, a sensor's in metres)."""
    priors = opt.intrinsics is not None and bool(opt.intrinsics.sigmas)
    return bool(problem.mark_images) and (priors or bool(problem.pose_images) or bool(opt.extensions))


def _floor_labels(result: Result) -> Result:
    """A result whose marks were weighted by the floor: its covariances' pixel sigma was estimated, not declared."""
    covs = {}
    for name in ("covariance", "pixel_covariance"):
        cov = getattr(result, name)
        if cov is not None and cov.scale == "declared":
            covs[name] = replace(cov, scale="floor")
    return replace(result, **covs)


def _restart(solution: Solution) -> list:
    return [restart_unknown(u, v) for u, v in zip(solution.unknowns, _values(solution))]


def _values(solution: Solution) -> tuple:
    return solution.x_value, solution.z_value


def _robot_noise_model(problem, images, unknowns, held_names, opt: FitOptions, exact, floor_weighted: bool,
                       request: ModelRequest):  # fmt: skip
    """The errors-in-variables model: robot poses as variables, each noise component with its own scale (a single
    variance factor would scale the robot's part too): the marks weighted by the floor unless declared."""
    if exact is None:  # a declared pixel sigma: the exact-robot fit only gives the floor and the pixel covariance
        plain = replace(opt, robot_noise=None, estimate_robot_noise=False)
        exact = fit_images(problem, images, unknowns, held_names, plain)
        unknowns = _restart(exact[1].solution)
    if exact[1].marks is None:
        return replace(exact[0], model="pose-noise"), exact[1].solution
    sub = subproblem(problem, images)
    fit = marks_fit(exact[1].marks, exact[1].solution, sub.chain.subset(sub.mark_images), exact[1].own_starts)
    result, eiv = fit_images(problem, images, unknowns, held_names, opt)
    noise = result.robot_noise
    test = assess(fit.systems, True, "no", pose_group=fit.pose_group).test
    pixel_var = fit.systems.floor_variance if opt.pixel_sigma is None else (opt.pixel_sigma / fit.nominal) ** 2
    assessment = Assessment(test, pixel_var, noise.rotation_sigma**2, noise.translation_sigma**2)
    budget = make_budget(fit, assessment, (test,), {}, None, [images[i] for i in sub.mark_images], request.model)
    covariance = replace(result.covariance, components=("pixels", "robot"))
    out = replace(result, covariance=covariance, pixel_covariance=exact[0].covariance, model="robot-noise",
                  error_budget=budget)  # fmt: skip
    out = replace(out, error_budget=replace(budget, **image_set_predictions(sub, out)))
    scale = plate_scale(fit, assessment)
    out = replace(
        out, diagnostics=out.diagnostics + tuple(plate_scale_diagnostic(scale, out.unknown_names, covariance.tangent))
    )
    return (_floor_labels(out) if floor_weighted else out), eiv.solution
