"""The Pythonic API: ``calibrate(problem) -> Result``.

Metres and radians throughout; poses are (4, 4) arrays named by their frames. Robot poses enter as
``base_H_tool`` for both setups (see :mod:`graphcal.problem`).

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
from dataclasses import dataclass, field

import gtsam
import numpy as np

from graphcal.errors import GraphcalWarning, InputError
from graphcal.extensions import Solved
from graphcal.initialize import closed_form_start, complete_start, plate_poses
from graphcal.intrinsics import INTRINSICS_KEY, IntrinsicsModel, refinable_parameters
from graphcal.pose import PoseType, as_transform, invert
from graphcal.problem import HandEyeProblem
from graphcal.quality import Covariance, PoseChainErrors, image_summary, joint_covariance, pose_chain_errors
from graphcal.robot_factors import robot_corrections
from graphcal.robust import ImageFlag, flag_images, flag_points, robust_scale, robust_weights
from graphcal.solve import X_KEY, Z_KEY, ChainSolution, StopRule, solve_chain
from graphcal.unknowns import PARAMETER_NAMES, PoseUnknown

__all__ = ["calibrate", "Result", "start_values"]


@dataclass(frozen=True)
class Result:
    """An immutable calibration result.

    Attributes
    ----------
    setup : {'moving', 'stationary'}
    poses : dict of str to (4, 4) float
        The two calibrated unknowns by name, metres: moving camera ``cam_H_tool`` and ``base_H_cal``, stationary
        camera ``cam_H_base`` and ``tool_H_cal``. Also as attributes (``result.cam_H_tool``).
    start : dict of str to (4, 4) float
        The start values used.
    history_pixels : tuple of float
        RMS reprojection error in pixels at the start values and after each iteration.
    history_metres : tuple of float
        RMS distance of the transformed plate points from their marks' lines of sight (HALCON's NumErrors),
        metres, same entries.
    iterations : int
    stop_reason : str
    converged : bool
    held : dict of str to tuple of str
        Which parameters (``'tx'`` ... ``'rz'`` of ``hold_pose_types``) were held, per pose: the caller's and those
        held automatically because the data cannot determine them (``'t_along_axis'``: the translation along a
        single rotation axis that is not a coordinate axis).
    residuals : tuple of (N_i, 2) float
        Per image and point, projected minus measured mark, pixels (x, y).
    sight_distances : tuple of (N_i,) float
        Per image and point, distance from the line of sight, metres.
    covariance : Covariance
        Joint covariance of both poses (tangent space and pose parameters; see :mod:`graphcal.quality`).
    error_pose : PoseChainErrors or None
        The pose chain against per-image PnP plate poses (HALCON's 'error_pose'); None for telecentric cameras.
    warnings : tuple of str
        Plain-words warnings (parameters held because unobservable, outliers, dropped images).
    point_weights : tuple of (N_i,) float
        Robust weight of each mark (all 1 without robust estimation).
    outlier_points : tuple of (N_i,) int arrays
        Per image, the marks flagged as outliers (residual above 3.717 sigma).
    outlier_images : tuple of ImageFlag
        Images more than half of whose marks are outliers (a wrong robot pose, a mis-detected plate).
    dropped_images : tuple of int
        Images left out (``drop_outlier_images=True``), indices into the problem given.
    images : tuple of int
        The problem's image indices the result is computed from (all but the dropped ones).
    pose_residuals : dict of int to (6,) float
        For images with a PoseObservation: Log(inv(measured) chain) as [rot (rad), trans (m)].
    pose_sigmas : (float, float) or None
        Rotation (rad) and translation (m) sigma of the pose observations, given or estimated.
    pose_sigmas_estimated : bool
        True when ``pose_sigmas`` were estimated from the residuals.
    robot : dict or None
        With noisy robot poses: ``rotation_sigma`` (rad), ``translation_sigma`` (m) used or estimated,
        ``estimated`` (bool), ``corrections`` (M, 6) Log(inv(reported) estimated) per image with marks,
        ``base_H_tool`` (M, 4, 4) the estimated robot poses.
    extensions : dict
        ``Extension.results`` of each extension, by its name.
    camera : CameraModel
        The camera model the result uses: the problem's, or the refined one (``refine_intrinsics``).
    intrinsics : dict or None
        With ``refine_intrinsics``: ``names``, ``start`` and ``refined`` values, their ``standard_deviations``
        (posterior, same units), the ``prior_sigmas``.
    """

    setup: str
    poses: dict
    start: dict
    history_pixels: tuple
    history_metres: tuple
    iterations: int
    stop_reason: str
    converged: bool
    held: dict
    residuals: tuple
    sight_distances: tuple
    covariance: Covariance
    error_pose: PoseChainErrors | None
    warnings: tuple
    point_weights: tuple
    outlier_points: tuple
    outlier_images: tuple
    dropped_images: tuple
    images: tuple
    pose_residuals: dict
    pose_sigmas: tuple | None
    pose_sigmas_estimated: bool
    robot: dict | None
    extensions: dict
    camera: object
    intrinsics: dict | None
    solution: ChainSolution = field(repr=False)

    def __getattr__(self, name: str):
        poses = object.__getattribute__(self, "poses")
        if name in poses:
            return poses[name]
        if name in ("cam_H_tool", "base_H_cal", "cam_H_base", "tool_H_cal"):
            raise AttributeError(f"a {self.setup}-camera result has {sorted(poses)}, not {name!r}")
        raise AttributeError(name)

    @property
    def rms_pixels(self) -> float:
        """Final RMS reprojection error, pixels."""
        return self.history_pixels[-1]

    @property
    def rms_metres(self) -> float:
        """Final RMS line-of-sight distance, metres."""
        return self.history_metres[-1]

    @property
    def per_image_rms_pixels(self) -> np.ndarray:
        """(M,) RMS reprojection error of each image, pixels (NaN for pose-observation images)."""
        return np.array([math.sqrt(np.mean(np.sum(r**2, axis=1))) if len(r) else math.nan for r in self.residuals])

    def image_table(self) -> list[dict]:
        """One row per image used: ``image`` (index into the problem), points, RMS/max pixel residual, RMS
        line-of-sight distance (metres), down-weighted marks."""
        rows = image_summary(self.residuals, self.sight_distances, self.point_weights)
        for row, index in zip(rows, self.images):
            row["image"] = index
        return rows

    def halcon_quality(self, quality_type: str = "error_pose") -> list[float]:
        """HALCON's Quality output: 'error_pose' (4 values), 'standard_deviation' (12), 'covariance' (144).

        Parameters are ordered baseTx ... baseRg, camTx ... camRg (length unit, degrees); 'error_pose' is
        [RMS translation, RMS rotation (deg), max translation, max rotation (deg)].
        """
        if quality_type == "standard_deviation":
            return self.covariance.halcon_standard_deviation()
        if quality_type == "covariance":
            return self.covariance.halcon_covariance()
        if quality_type == "error_pose":
            if self.error_pose is None:
                raise InputError(
                    "quality_type", "'error_pose' needs per-image plate poses (not for telecentric cameras)"
                )
            return self.error_pose.halcon_error_pose()
        raise InputError(
            "quality_type", f"must be 'error_pose', 'standard_deviation' or 'covariance', got {quality_type!r}"
        )

    def camera_to_base(self, points_cam, base_H_tool=None) -> np.ndarray:
        """Map points measured in the camera frame into the robot base frame.

        Parameters
        ----------
        points_cam : (N, 3) or (3,) float
            Points in the camera frame, metres.
        base_H_tool : (4, 4) float, optional
            The robot pose when the points were measured; required for a moving camera (base_H_cam =
            base_H_tool @ inv(cam_H_tool)), not used for a stationary one (base_H_cam = inv(cam_H_base)).

        Returns
        -------
        (N, 3) or (3,) float
            The points in the base frame, metres.
        """
        pts = np.asarray(points_cam, dtype=float)
        single = pts.ndim == 1
        pts = np.atleast_2d(pts)
        if pts.shape[-1] != 3 or pts.ndim != 2 or not np.all(np.isfinite(pts)):
            raise InputError("points_cam", f"must be finite with shape (N, 3) or (3,), got {np.shape(points_cam)}")
        if self.setup == "moving":
            if base_H_tool is None:
                raise InputError("base_H_tool", "a moving camera needs the robot pose at which the points were seen")
            base_H_cam = as_transform(base_H_tool, "base_H_tool") @ invert(self.poses["cam_H_tool"])
        else:
            if base_H_tool is not None:
                raise InputError("base_H_tool", "a stationary camera does not move: leave base_H_tool out")
            base_H_cam = invert(self.poses["cam_H_base"])
        out = pts @ base_H_cam[:3, :3].T + base_H_cam[:3, 3]
        return out[0] if single else out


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
        automatically, with a warning (:mod:`graphcal.observability`).
    hold_pose_types : dict of str to int, optional
        HALCON pose type code per pose name for ``hold`` and for the parameter covariance (default 0).
    optimizer : {'lm', 'gauss-newton'}
    max_iterations : int
    relative_tolerance : float
        Stop when an iteration lowers the pixel cost by at most this fraction.
    pixel_sigma : float, optional
        Mark noise you declare, pixels: the covariance is scaled by it. Without it the covariance uses the
        a-posteriori variance factor (the noise the residuals show); ``result.covariance.scale`` says which.
    robust : {None, 'huber', 'cauchy'}
        Per-point robust loss (iteratively reweighted least squares, :mod:`graphcal.robust`).
    robust_threshold : float, optional
        The loss's tuning constant in sigmas (default 1.345 for Huber, 2.3849 for Cauchy).
    drop_outlier_images : bool
        Leave out images more than half of whose marks are outliers, and calibrate again; reported in
        ``result.dropped_images`` and ``result.warnings``.
    pose_sigmas : (float, float), optional
        Rotation (rad) and translation (m) standard deviation of the PoseObservation images. Without them both are
        estimated from the residuals (alternating with the solve until they settle).
    robot_noise : (float, float), optional
        The robot's pose accuracy, rotation (rad) and translation (m) standard deviation per component: the
        robot poses of the images with marks become variables with these priors (errors in variables,
        :mod:`graphcal.robot_factors`). Default: exact robot poses.
    estimate_robot_noise : bool
        Estimate the robot's actual noise from the corrections (variance component estimation, starting from
        ``robot_noise`` or 1 mrad / 1 mm), alternating with the solve until it settles; reported in
        ``result.robot``.
    extensions : sequence of Extension
        Extra measurements with their own variables and factors (:mod:`graphcal.extensions`); their results
        are in ``result.extensions``.
    refine_intrinsics : sequence of str or bool
        Camera parameters to refine with the poses (True: all of :func:`graphcal.intrinsics.refinable_parameters`:
        focal length, distortion, principal point); the refined camera is ``result.camera``.
    intrinsics_sigmas : dict, optional
        Prior standard deviations from a previous camera calibration, per refined parameter (its units).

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
    intrinsics = None
    if refine_intrinsics:
        names = refinable_parameters(problem.camera) if refine_intrinsics is True else tuple(refine_intrinsics)
        intrinsics = IntrinsicsModel(problem.camera, names, intrinsics_sigmas)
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
    starts = start_values(problem, start)
    unknowns, held_names = _unknowns(problem, starts, hold, hold_pose_types)
    result = _calibrate_images(problem, list(range(problem.num_images)), unknowns, held_names, options)
    if drop_outlier_images and result.outlier_images:
        dropped = tuple(flag.image for flag in result.outlier_images)
        keep = [i for i in range(problem.num_images) if i not in dropped]
        if len(keep) < 3:
            raise InputError("observations", f"dropping outlier images {list(dropped)} would leave {len(keep)} images")
        sol = result.solution
        restart = [_continue(u, v) for u, v in zip(sol.unknowns, (sol.x_value, sol.z_value))]
        kept = _calibrate_images(problem, keep, restart, held_names, options)
        message = (
            "Dropped images "
            + ", ".join(
                f"{f.image} (RMS {f.rms_px:.3g} px, {100 * f.outlier_fraction:.0f} % outlier marks)"
                for f in result.outlier_images
            )
            + ": they do not fit the others (a robot pose paired with the wrong image, or a mis-detected plate?)."
        )
        result = _replace(kept, dropped_images=dropped, warnings=kept.warnings + (message,), start=result.start)
    for message in result.warnings:
        _warnings.warn(message, GraphcalWarning, stacklevel=2)
    return result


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
    intrinsics: object = None  # IntrinsicsModel


# Rounds of re-estimating noise levels and robust weights between solves, at most.
_MAX_ROUNDS = 30
# The robot's noise to start from when it is estimated: 1 mrad, 1 mm.
_INITIAL_ROBOT_NOISE = (1e-3, 1e-3)
# An estimated robot noise above this (deg, mm per component) is not robot noise: a warning says so.
_PLAUSIBLE_ROBOT_NOISE = (0.5, 5.0)


def _calibrate_images(problem, images, unknowns, held_names, opt: _Options) -> Result:
    """Calibrate on a subset of the images (indices into ``problem``), robustly if asked."""
    sub = problem if len(images) == problem.num_images else problem.subset(images)
    marks = [sub.observations[i] for i in sub.mark_images]
    mark_middles = sub.chain_middles[list(sub.mark_images)]
    pose_idx = list(sub.pose_images)
    stop = StopRule("converge", opt.max_iterations, relative_tolerance=opt.relative_tolerance)
    sigma = 1.0 if opt.pixel_sigma is None else float(opt.pixel_sigma)
    estimate_pose_sigmas = bool(pose_idx) and opt.pose_sigmas is None
    sigmas = _INITIAL_POSE_SIGMAS if opt.pose_sigmas is None else tuple(float(v) for v in opt.pose_sigmas)
    robot_noise = opt.robot_noise

    def run(x, z, weights, sigmas, robot_noise):
        poses = None
        if pose_idx:
            poses = {
                "middles": sub.chain_middles[pose_idx],
                "measured": np.array([sub.observations[i].cam_H_cal for i in pose_idx]),
                "rotation_sigma": sigmas[0],
                "translation_sigma": sigmas[1],
            }
        robot = None
        if robot_noise is not None:
            robot = {
                "base_H_tool": sub.base_H_tool[list(sub.mark_images)],
                "rotation_sigma": robot_noise[0],
                "translation_sigma": robot_noise[1],
            }
        return solve_chain(
            sub.camera,
            mark_middles,
            [o.points_cal for o in marks],
            [o.pixels for o in marks],
            x,
            z,
            optimizer=opt.optimizer,
            stop=stop,
            pixel_sigma=sigma,
            point_weights=weights,
            poses=poses,
            robot=robot,
            extensions=opt.extensions,
            setup=sub.setup,
            names=sub.unknown_names,
            image_middles=sub.chain_middles,
            images=images,
            intrinsics=opt.intrinsics,
            robot_images=[images[i] for i in sub.mark_images],
        )

    def restart(solution):
        return [_continue(u, v) for u, v in zip(solution.unknowns, (solution.x_value, solution.z_value))]

    solution = run(unknowns[0], unknowns[1], None, sigmas, robot_noise)
    weights = None
    settled = True
    # Alternate: re-estimate the noise levels and the marks' robust weights until all settle.
    for _ in range(_MAX_ROUNDS):
        settled = True
        if estimate_pose_sigmas:
            new_sigmas = _estimate_pose_sigmas(solution)
            settled &= np.allclose(new_sigmas, sigmas, rtol=1e-3)
            sigmas = new_sigmas
        if opt.estimate_robot_noise and marks:
            new_noise = _estimate_robot_noise(solution, robot_noise)
            # A component far below the data's resolution is "no detectable noise": settled.
            settled &= all(
                abs(n - o) <= 1e-3 * o or n < 1e-3 * s for n, o, s in zip(new_noise, robot_noise, _INITIAL_ROBOT_NOISE)
            )
            robot_noise = new_noise
        if opt.robust is not None and marks:
            norms = _residual_norms(solution)
            scale = opt.pixel_sigma if opt.pixel_sigma is not None else robust_scale(np.concatenate(norms))
            new = _pad(
                [robust_weights(n / scale, opt.robust, opt.robust_threshold) for n in norms], solution.batch.mask
            )
            settled &= weights is not None and np.max(np.abs(new - weights)) < 1e-4
            weights = new
        if settled:
            break
        x, z = restart(solution)
        solution = run(x, z, weights, sigmas, robot_noise)
    robot = None
    extra_warnings = []
    if not settled:
        extra_warnings.append(
            f"The re-estimated noise levels / robust weights had not settled after {_MAX_ROUNDS} rounds; the result is "
            "the last round's."
        )
    if robot_noise is not None and marks and opt.estimate_robot_noise:
        rot_deg, trans_mm = math.degrees(robot_noise[0]), 1000 * robot_noise[1]
        if rot_deg > _PLAUSIBLE_ROBOT_NOISE[0] or trans_mm > _PLAUSIBLE_ROBOT_NOISE[1]:
            extra_warnings.append(
                f"The estimated robot pose noise ({rot_deg:.3g} deg, {trans_mm:.3g} mm per component) is larger than "
                f"an industrial robot's ({_PLAUSIBLE_ROBOT_NOISE[0]} deg, {_PLAUSIBLE_ROBOT_NOISE[1]} mm): the robot "
                "poses are probably absorbing other model errors (wrong intrinsics: try refine_intrinsics=True; "
                "unsynchronised images and poses). Compare leave_one_out with and without it."
            )
    if robot_noise is not None and marks:
        keys = solution.batch.robot_keys
        robot = {
            "rotation_sigma": robot_noise[0],
            "translation_sigma": robot_noise[1],
            "estimated": opt.estimate_robot_noise,
            "corrections": robot_corrections(sub.base_H_tool[list(sub.mark_images)], solution.values, keys),
            "base_H_tool": np.array([solution.values.atPose3(k).matrix() for k in keys]),
        }
    result = _result(
        sub,
        images,
        unknowns,
        held_names,
        solution,
        opt.pixel_sigma,
        weights is not None,
        sigmas if pose_idx else None,
        estimate_pose_sigmas,
        robot,
        opt.extensions,
        opt.intrinsics,
    )
    return _replace(result, warnings=result.warnings + tuple(extra_warnings)) if extra_warnings else result


def _estimate_robot_noise(solution, noise) -> tuple[float, float]:
    """Variance component estimate of the robot's rotation and translation noise (docs: robot_factors).

    sigma^2 = sum |eps|^2 / r, with redundancy r = 3M - sum_i trace(Sigma_i) / sigma^2 per group.
    """
    batch = solution.batch
    corrections = robot_corrections(batch.reported_base_H_tool, solution.values, batch.robot_keys)
    marginals = gtsam.Marginals(solution.graph, solution.values)
    covs = np.array([marginals.marginalCovariance(k) for k in batch.robot_keys])
    m = len(batch.robot_keys)
    out = []
    for part, sigma in ((slice(0, 3), noise[0]), (slice(3, 6), noise[1])):
        redundancy = 3 * m - float(np.sum(np.trace(covs[:, part, part], axis1=1, axis2=2))) / sigma**2
        out.append(math.sqrt(float(np.sum(corrections[:, part] ** 2)) / max(redundancy, 1e-9)))
    return max(out[0], 1e-12), max(out[1], 1e-12)


# Pose observations' sigmas (rad, length unit) to start from when they are estimated from the residuals.
_INITIAL_POSE_SIGMAS = (1e-3, 1e-3)


def _estimate_pose_sigmas(solution) -> tuple[float, float]:
    """Rotation and translation sigma of the pose observations from their residuals.

    Each is the RMS of its three residual components, corrected for the parameters fitted: with K observations
    (6K residuals) and n free parameters the sums are divided by (3K) * (6K - n) / (6K), sharing the lost degrees
    of freedom in proportion (docs/halcon.md, "Pose observations").
    """
    res = solution.pose_observations.residuals(solution.x_value, solution.z_value)
    k = len(res)
    n = solution.information.shape[0]
    share = max(6 * k - n, 1) / (6 * k)
    rot = float(np.sqrt(np.sum(res[:, :3] ** 2) / (3 * k * share)))
    trans = float(np.sqrt(np.sum(res[:, 3:] ** 2) / (3 * k * share)))
    return max(rot, 1e-12), max(trans, 1e-12)


def _continue(unknown, value):
    """An unknown restarted at its current value (held values unchanged)."""
    if isinstance(unknown, PoseUnknown):
        if unknown.kind in ("reduced", "constant"):
            return PoseUnknown(
                unknown.name,
                unknown.matrix(value),
                unknown.pose_type,
                unknown.held,
                start_params=unknown.full_params(value) if unknown.kind == "reduced" else unknown.start_params,
            )
        return PoseUnknown(unknown.name, unknown.matrix(value), unknown.pose_type)
    # An automatically held pose (observability): restart it free; the solver holds it again, at this value.
    return PoseUnknown(unknown.name, unknown.matrix(value), unknown.pose_type)


def _residual_norms(solution) -> list[np.ndarray]:
    batch = solution.batch
    return [np.sqrt(np.sum(batch.point_residuals(i) ** 2, axis=1)) for i in range(batch.num_images)]


def _pad(per_image, mask) -> np.ndarray:
    out = np.zeros(mask.shape)
    for i, w in enumerate(per_image):
        out[i, : len(w)] = w
    return out


def _result(
    problem,
    images,
    unknowns,
    held_names,
    solution,
    pixel_sigma,
    robust: bool,
    pose_sigmas=None,
    pose_sigmas_estimated=False,
    robot=None,
    extensions=(),
    intrinsics=None,
) -> Result:
    x_name, z_name = problem.unknown_names
    batch = solution.batch
    m = problem.num_images
    mark_of = {img: k for k, img in enumerate(problem.mark_images)}  # image in problem -> row of the batch
    residuals, sight, weights = [], [], []
    dist = batch.line_of_sight_distances() if batch is not None else None
    for i in range(m):
        if i in mark_of:
            k = mark_of[i]
            residuals.append(batch.point_residuals(k))
            sight.append(dist[k, : batch.counts[k]].copy())
            weights.append(batch.point_weights[k, : batch.counts[k]].copy())
        else:
            residuals.append(np.zeros((0, 2)))
            sight.append(np.zeros(0))
            weights.append(np.zeros(0))
    norms = [np.sqrt(np.sum(r**2, axis=1)) for r in residuals]
    warnings = list(solution.warnings)
    outlier_points = tuple(np.zeros(0, dtype=int) for _ in range(m))
    outlier_images: tuple = ()
    if batch is not None:
        mark_norms = [norms[i] for i in problem.mark_images]
        scale = pixel_sigma if pixel_sigma is not None else robust_scale(np.concatenate(mark_norms))
        outlier_points = tuple(flag_points(norms, scale))
        outlier_images = tuple(
            ImageFlag(images[problem.mark_images[f.image]], f.rms_px, f.outlier_fraction)
            for f in flag_images(mark_norms, scale, robust)
        )
        n_out = sum(len(p) for p in outlier_points)
        # 1 clean mark in 1000 exceeds the threshold: warn only when clearly more do (no crying wolf on good data).
        expected = 1e-3 * sum(len(n) for n in mark_norms)
        total = sum(len(n) for n in mark_norms)
        if n_out > 0.3 * total:
            rms = math.sqrt(float(np.mean(np.concatenate(mark_norms) ** 2)))
            warnings.append(
                f"The reprojection RMS ({rms:.3g} px) is {rms / (math.sqrt(2) * scale):.3g} times what a pixel sigma "
                "of "
                f"{scale:.3g} px explains, in most images: not a few outliers but a model that does not fit the data "
                "(inaccurate robot poses: try robot_noise=(rad, m); wrong intrinsics; a wrong setup or pose "
                "direction), "
                "or gross outliers that pull the whole fit (try robust='huber')."
            )
        elif n_out > expected + 4.0 * math.sqrt(expected) + 2.0:
            where = ", ".join(f"{images[i]}: {len(p)}" for i, p in enumerate(outlier_points) if len(p))
            verb = "down-weighted" if robust else "left in the fit (use robust='huber' to down-weight them)"
            warnings.append(
                f"{n_out} marks have residuals above 3.7 sigma ({scale:.3g} px) and were {verb}; per image: {where}."
            )
        for flag in outlier_images:
            warnings.append(
                f"Image {flag.image} does not fit the others: RMS {flag.rms_px:.3g} px, "
                f"{100 * flag.outlier_fraction:.0f} % outlier marks (a robot pose paired with the wrong image, or a "
                "mis-detected plate?); drop_outlier_images=True leaves it out."
            )
    pose_residuals = {}
    if solution.pose_observations is not None:
        res = solution.pose_observations.residuals(solution.x_value, solution.z_value)
        pose_residuals = {images[i]: r for i, r in zip(problem.pose_images, res)}
    robust_sigma = None
    if robust and pixel_sigma is None and batch is not None:
        robust_sigma = robust_scale(np.concatenate([norms[i] for i in problem.mark_images]))
    covariance = joint_covariance(solution, pixel_sigma, robust_sigma)
    error_pose = None
    if problem.camera is None or not problem.camera.is_telecentric:
        chain = solution.x_matrix @ problem.chain_middles @ solution.z_matrix
        error_pose = pose_chain_errors(chain, plate_poses(problem))
    return Result(
        setup=problem.setup,
        poses={x_name: solution.x_matrix, z_name: solution.z_matrix},
        start={x_name: unknowns[0].start, z_name: unknowns[1].start},
        history_pixels=solution.history_pixels,
        history_metres=solution.history_sight,
        iterations=solution.iterations,
        stop_reason=solution.stop_reason,
        converged=solution.converged,
        held=_held_names(held_names, solution),
        residuals=tuple(residuals),
        sight_distances=tuple(sight),
        covariance=covariance,
        error_pose=error_pose,
        warnings=tuple(warnings),
        point_weights=tuple(weights),
        outlier_points=outlier_points,
        outlier_images=outlier_images,
        dropped_images=(),
        images=tuple(images),
        pose_residuals=pose_residuals,
        pose_sigmas=pose_sigmas,
        pose_sigmas_estimated=pose_sigmas_estimated,
        robot=robot,
        extensions=_extension_results(extensions, solution),
        camera=problem.camera if intrinsics is None else solution.batch.camera,
        intrinsics=_intrinsics_result(intrinsics, solution, covariance),
        solution=solution,
    )


def _held_names(user_held: dict, solution) -> dict:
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


def _intrinsics_result(model, solution, covariance: Covariance) -> dict | None:
    if model is None:
        return None
    v = np.asarray(solution.values.atVector(INTRINSICS_KEY), dtype=float)
    cov = gtsam.Marginals(solution.graph, solution.values).marginalCovariance(INTRINSICS_KEY)
    if covariance.scale == "a-posteriori":
        cov = cov * covariance.variance_factor
    return {
        "names": model.names,
        "start": dict(zip(model.names, model.start)),
        "refined": model.parameters(v),
        "standard_deviations": dict(zip(model.names, np.sqrt(np.diag(cov)) * model.scales)),
        "prior_sigmas": dict(model.sigmas),
    }


def _extension_results(extensions, solution) -> dict:
    if not extensions:
        return {}
    solved = Solved(solution.values, solution.graph, solution.labels, X_KEY, Z_KEY)
    out = {}
    for ext in extensions:
        name = getattr(ext, "name", type(ext).__name__)
        out[name] = ext.results(solved) if hasattr(ext, "results") else {}
    return out


def _replace(result: Result, **changes) -> Result:
    from dataclasses import replace

    return replace(result, **changes)
