"""Time alignment of a robot stream and a target stream, and the hand-eye poses, estimated together.

Steps (docs/datasets.md, "Streams"):

1. the coarse offset from the rotation speeds (:mod:`graphcal.streams.coarse`);
2. the camera samples the robot stream can be interpolated at (:mod:`graphcal.streams.selection`);
3. start values of the hand-eye poses in closed form from the pairs at the coarse offset;
4. one factor graph: X, Z and the clock (offset, and the drift if asked) with each sample's robot pose interpolated
   at its offset time (:class:`graphcal.engine.terms.InterpolatedPosesTerm`); the pose sigmas re-estimated from
   the residuals, samples beyond 5 sigma left out, solved again until settled;
5. the covariance of X, Z and the clock from the samples' residuals and Jacobians in time order, accounting for
   errors shared by neighbouring samples (:mod:`graphcal.streams.uncertainty`: a sandwich with the scores'
   correlation in time fitted); the Marginals alone, which count every sample as independent, would be far too
   small.

The offset is the camera clock minus the robot clock: the camera stamps an instant ``t + offset`` that the robot
stamps ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from graphcal.engine import EngineChoice, PoseUnknown, SolveInput, StopRule, solve
from graphcal.engine.terms.interpolated_poses import InterpolatedPosesTerm
from graphcal.errors import InputError, NotConvergedError
from graphcal.initialize import closed_form_start
from graphcal.pose import PoseType
from graphcal.streams.coarse import CoarseOffset, coarse_offset
from graphcal.streams.selection import Selection, SelectionLimits, select_samples
from graphcal.streams.stream import PoseStream
from graphcal.streams.uncertainty import StreamCovariance, hac_covariance, sample_jacobians

__all__ = ["AlignmentOptions", "TimeAlignment", "align_streams", "MIN_SAMPLES", "GROSS_ROTATION", "GROSS_TRANSLATION"]

#: A calibration from streams needs at least this many usable camera samples.
MIN_SAMPLES = 10
# Samples whose whitened residual norm exceeds this (per component of 6) are left out as outliers.
_OUTLIER_SIGMAS = 5.0
_MAX_ROUNDS = 8
# Closed-form start values from at most this many evenly spread samples (it is O(n), but needs no more).
_START_SAMPLES = 300
#: At the coarse offset, pairs whose chain closes worse than this (RMS, rad / m) stop the alignment at once: the
#: stamps' pairing errors are far smaller (60 deg/s over half a 50 Hz period: 0.6 deg; the ETH set closes to
#: 0.6 deg / 3.5 mm), so the inputs are wrong, and the fine alignment would search for minutes in vain.
GROSS_ROTATION = np.radians(3.0)
GROSS_TRANSLATION = 0.03
# The closure test fits at most this many evenly spread samples (the mistakes it catches are gross).
_CLOSURE_SAMPLES = 120


@dataclass(frozen=True)
class AlignmentOptions:
    """How :func:`align_streams` works (seconds, radians, metres).

    Parameters
    ----------
    search_range : (float, float)
        Lowest and highest offset the coarse search tries, s (camera clock minus robot clock). Default +-1 s.
    drift : bool
        Also estimate a linear clock drift (s per s). Off by default: over a minute, a drift of 10 ppm moves the
        stamps by 0.6 ms, below what the offset's sigma resolves on most recordings.
    limits : SelectionLimits
        Which samples are used.
    pose_sigmas : (float, float) or None
        Rotation (rad) and translation (m) sigma of each component of a measured target pose; None: estimated
        from the residuals.
    """

    search_range: tuple = (-1.0, 1.0)
    drift: bool = False
    limits: SelectionLimits = field(default_factory=SelectionLimits)
    pose_sigmas: tuple | None = None

    def __post_init__(self) -> None:
        try:
            lo, hi = (float(v) for v in self.search_range)
        except (TypeError, ValueError):
            raise InputError(
                "search_range", f"must be (lowest, highest) offset in seconds, got {self.search_range!r}"
            ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(
                "search_range", f"must be (lowest, highest) with lowest < highest, got {self.search_range!r}"
            )
        object.__setattr__(self, "search_range", (lo, hi))
        if self.pose_sigmas is not None:
            s = tuple(float(v) for v in self.pose_sigmas)
            if len(s) != 2 or not all(np.isfinite(v) and v > 0 for v in s):
                raise InputError("pose_sigmas", f"must be (rotation rad, translation m) > 0, got {self.pose_sigmas!r}")
            object.__setattr__(self, "pose_sigmas", s)


@dataclass(frozen=True)
class TimeAlignment:
    """The streams aligned: the offset, its sigma, the samples used and the pose pairs they give.

    Attributes
    ----------
    seconds : float
        The offset, camera clock minus robot clock, s.
    sigma_seconds : float
        Its standard deviation, s, with the time correlation of the residuals accounted for (:attr:`covariance`).
    sigma_seconds_white : float
        The Marginals' sigma, s (as if the samples' errors were independent).
    correlation_factor : float
        ``(sigma_seconds / sigma_seconds_white)^2``: the offset's variance against the independent-samples one
        (about 1 for white errors, about the samples one error spans for errors shared by neighbours).
    drift : float or None
        The clock drift, s per s (camera clock runs ``1 + drift`` as fast), None when not estimated.
    sigma_drift : float or None
        Its sigma (time correlation accounted for).
    reference_time : float
        The camera time the offset refers to when the drift is estimated, s (the used samples' mean).
    coarse : CoarseOffset
        The cross-correlation's offset.
    selection : Selection
        The samples the interpolation can be trusted at (before outliers).
    used : (K,) int
        Indices into the target stream of the samples finally used (selection minus outliers).
    outliers : (L,) int
        Indices into the target stream of the samples left out as outliers (beyond 5 sigma).
    times : (K,) float
        The used samples' camera stamps, s.
    base_H_tool : (K, 4, 4) float
        The robot stream interpolated at the used samples' robot times, metres.
    cam_H_target : (K, 4, 4) float
        The used samples' measured target poses, metres.
    x, z : (4, 4) float
        The hand-eye poses of the joint fit (moving: cam_H_tool, base_H_cal; stationary: cam_H_base, tool_H_cal).
    pose_sigmas : (float, float)
        Rotation (rad) and translation (m) sigma of the measured poses, estimated or as given.
    rms_rotation, rms_translation : float
        RMS residual per component, rad and m, over the used samples.
    robot_rate, target_rate : float
        The streams' median rates, Hz.
    iterations : int
        LM iterations of the last round.
    covariance : StreamCovariance
        The joint fit's covariance over [X tangent, Z tangent, offset (, drift)] (gtsam right perturbations,
        [rot (rad), trans (m)]; s, s/s), the time correlation and the offset's uncertainty included, and the
        Marginals' for comparison (:mod:`graphcal.streams.uncertainty`).
    robot, target : PoseStream
        The streams aligned (for the plot of their rotation speeds).
    setup : {'moving', 'stationary'}
    bend : (float, float)
        The largest correction of the robot stream's interpolation for the path's bend at the used samples,
        rotation (rad) and translation (m): how far the geodesic alone would be off there
        (:meth:`PoseStream.bend`).
    """

    seconds: float
    sigma_seconds: float
    sigma_seconds_white: float
    correlation_factor: float
    drift: float | None
    sigma_drift: float | None
    reference_time: float
    coarse: CoarseOffset
    selection: Selection
    used: np.ndarray
    outliers: np.ndarray
    times: np.ndarray
    base_H_tool: np.ndarray
    cam_H_target: np.ndarray
    x: np.ndarray
    z: np.ndarray
    pose_sigmas: tuple
    rms_rotation: float
    rms_translation: float
    robot_rate: float
    target_rate: float
    iterations: int
    covariance: StreamCovariance = field(repr=False)
    robot: PoseStream = field(repr=False)
    target: PoseStream = field(repr=False)
    setup: str = "moving"
    bend: tuple = (0.0, 0.0)

    @property
    def x_covariance(self) -> np.ndarray:
        """(6, 6) covariance of X's right-perturbation tangent [rot (rad), trans (m)] (:attr:`covariance`)."""
        return self.covariance.covariance[:6, :6]

    @property
    def z_covariance(self) -> np.ndarray:
        """(6, 6) the same for Z."""
        return self.covariance.covariance[6:12, 6:12]

    def as_dict(self) -> dict:
        """The ``time_offset`` record of result.json (JSON values: seconds, rad, m; degrees in ``_deg`` keys)."""
        counts = self.selection.counts()
        counts["used"] = int(len(self.used))
        if len(self.outliers):
            counts["outlier"] = int(len(self.outliers))
        return {
            "seconds": self.seconds,
            "sigma_seconds": self.sigma_seconds,
            "sigma_seconds_white": self.sigma_seconds_white,
            "correlation_factor": self.correlation_factor,
            "definition": "camera clock minus robot clock: the camera stamps t + seconds an instant the robot stamps t",
            "coarse_seconds": self.coarse.seconds,
            "coarse_correlation": self.coarse.correlation,
            # (null for an unbounded side: a CoarseOffset built without its search range)
            "coarse_searched": [float(v) if np.isfinite(v) else None for v in self.coarse.searched],
            "drift": self.drift,
            "sigma_drift": self.sigma_drift,
            "drift_modelled": self.drift is not None,
            "reference_time": self.reference_time,
            "samples": {"total": len(self.selection.reasons), **counts},
            "used_samples": [int(i) for i in self.used],
            "robot_rate_hz": self.robot_rate,
            "target_rate_hz": self.target_rate,
            "pose_sigmas": {"rotation_deg": float(np.degrees(self.pose_sigmas[0])), "translation": self.pose_sigmas[1]},
            "rms_rotation_deg": float(np.degrees(self.rms_rotation)),
            "rms_translation": self.rms_translation,
            "covariance_method": (
                "sandwich over the samples in time order, the scores' correlation in time fitted as white noise "
                "plus AR(1); the joint fit of X, Z and the clock, so the offset's uncertainty is included "
                "(docs/datasets.md, 'Streams')"
            ),
            "correlation_seconds": self.covariance.correlation_samples / self.target_rate,
            "correlated_share": self.covariance.correlated,
            "long_run_factor": self.covariance.factor,
            "interpolation_bend": {"rotation_deg": float(np.degrees(self.bend[0])), "translation": self.bend[1]},
        }

    def describe_covariance(self) -> str:
        """One line on the sigmas: how they account for the time correlation and the offset, and how much smaller
        independent samples would make them."""
        factors = self.covariance.variance_factors[:12]
        if self.covariance.rho <= 0:
            return (
                "no correlation in time between neighbouring samples' errors was found: the sigmas are those of "
                "independent samples, with the offset's uncertainty"
            )
        return (
            "the sigmas account for errors correlated in time between neighbouring samples (correlation time "
            f"{self.covariance.correlation_samples / self.target_rate:.2g} s, {100 * self.covariance.correlated:.0f} % "
            "of the error) and for the offset's uncertainty; counting the samples as independent would make the "
            "poses' sigmas "
            f"{np.sqrt(np.median(factors)):.1f}x smaller (median; the offset's {np.sqrt(self.correlation_factor):.1f}x)"
        )

    def describe(self) -> str:
        """One line: 'time offset +12.34 ms +- 0.56 ms (camera clock minus robot clock), 1650 of 1703 samples used'."""
        text = (
            f"time offset {1e3 * self.seconds:+.2f} ms +- {1e3 * self.sigma_seconds:.2f} ms (camera clock minus robot "
            f"clock; coarse {1e3 * self.coarse.seconds:+.1f} ms)"
        )
        if self.drift is not None:
            text += f", drift {1e6 * self.drift:+.1f} +- {1e6 * (self.sigma_drift or 0.0):.1f} ppm"
        if self.coarse.searched != self.coarse.search_range:
            (a, b), (lo, hi) = self.coarse.searched, self.coarse.search_range
            text += (
                f"; the coarse search kept to {a:+.3f} ... {b:+.3f} s of the search range {lo:g} ... {hi:g} s (beyond, "
                "the streams share less than half the shorter one)"
            )
        if self.bend[0] > 0.5 * self.pose_sigmas[0] or self.bend[1] > 0.5 * self.pose_sigmas[1]:
            text += (
                f"; between the robot stream's samples the path bends by up to {np.degrees(self.bend[0]):.3g} deg / "
                f"{1e3 * self.bend[1]:.3g} mm at the samples used (pose sigmas {np.degrees(self.pose_sigmas[0]):.2g} "
                f"deg / {1e3 * self.pose_sigmas[1]:.2g} mm): interpolated with the bend's correction"
            )
        counts = self.selection.describe()
        if len(self.outliers):
            counts += f"; {len(self.outliers)} more left out as outliers (beyond {_OUTLIER_SIGMAS:g} sigma)"
        return f"{text}; {counts}"


def _middles(setup: str, base_H_tool: np.ndarray) -> np.ndarray:
    return np.linalg.inv(base_H_tool) if setup == "moving" else base_H_tool


def _refuse_an_open_chain(setup, robot, target, offset, used) -> None:
    """Raise when the pairs at the coarse offset close the chain worse than GROSS_ROTATION / GROSS_TRANSLATION."""
    from graphcal.chain_fit import chain_middles, fit_as_given

    pick = used[np.unique(np.linspace(0, len(used) - 1, min(len(used), _CLOSURE_SAMPLES)).astype(int))]
    b = robot.interpolate(target.times[pick] - offset)
    closure = fit_as_given(chain_middles(setup, b), target.poses[pick])
    if closure is not None and (closure.rotation > GROSS_ROTATION or closure.translation > GROSS_TRANSLATION):
        raise InputError(
            "streams",
            f"the robot and target streams do not fit one hand-eye chain: paired at the coarse offset "
            f"{1e3 * offset:+.1f} ms, {len(pick)} camera samples close it to {closure.words()} (RMS): check each "
            "stream's direction (base_H_tool, cam_H_target), quaternion order and length unit, and the setup "
            "(graphcal.mistakes.diagnose names the usual mistakes)",
        )


def _start(setup, robot, target, offset, used) -> tuple[np.ndarray, np.ndarray]:
    pick = used if len(used) <= _START_SAMPLES else used[np.linspace(0, len(used) - 1, _START_SAMPLES).astype(int)]
    b = robot.interpolate(target.times[pick] - offset)
    return closed_form_start(_middles(setup, b), target.poses[pick])


def _solve(setup, robot, target, samples, x, z, clock, sigmas, drift):
    term = InterpolatedPosesTerm(
        setup, robot.at, target.times[samples], target.poses[samples], sigmas[0], sigmas[1], clock[0], drift
    )
    term.start[:] = clock if drift else clock[:1]
    unknowns = (PoseUnknown("X", x, PoseType()), PoseUnknown("Z", z, PoseType()))
    try:
        solution = solve(
            SolveInput(unknowns, [term], StopRule("converge", 50, relative_tolerance=1e-10), EngineChoice())
        )
    except NotConvergedError as exc:  # (only 'min_error' raises it)
        raise InputError("streams", str(exc)) from None
    return term, solution


#: A median tool speed (m/s) beyond which a robot stream's unit is wrong (industrial arms move below about 2-3 m/s;
#: millimetres read as metres make a 0.2 m/s motion 200 m/s).
_IMPLAUSIBLE_SPEED = 10.0


def align_streams(
    setup: str,
    robot: PoseStream,
    target: PoseStream,
    options: AlignmentOptions | None = None,
    *,
    coarse: CoarseOffset | None = None,
) -> TimeAlignment:
    """Estimate the clocks' offset and the hand-eye poses from a robot stream and a target stream.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    robot : PoseStream
        ``base_H_tool`` on the robot clock (metres).
    target : PoseStream
        ``cam_H_target`` (the measured plate pose in the camera frame, metres) on the camera clock.
    options : AlignmentOptions, optional
    coarse : CoarseOffset, optional
        The coarse offset when the caller has it already (:func:`graphcal.streams.coarse_offset` of these streams
        over ``options.search_range``); default: computed.

    Returns
    -------
    TimeAlignment

    Raises
    ------
    InputError
        A search range without a clear best offset (:func:`graphcal.streams.coarse.coarse_offset`), fewer than
        :data:`MIN_SAMPLES` usable samples (the message counts the reasons), pairs at the coarse offset whose chain
        closes worse than :data:`GROSS_ROTATION` or :data:`GROSS_TRANSLATION` (a stream's direction, quaternion
        order or unit, or the setup, wrong: in seconds, not after minutes of fitting).
    """
    if setup not in ("moving", "stationary"):
        raise InputError("setup", f"must be 'moving' or 'stationary', got {setup!r}")
    opt = options or AlignmentOptions()
    coarse = coarse or coarse_offset(robot, target, opt.search_range)
    selection = select_samples(robot, target, coarse.seconds, opt.limits, coarse.jumps)
    if len(selection.used) < MIN_SAMPLES:
        raise _too_few_samples(robot, selection, coarse)
    _refuse_an_open_chain(setup, robot, target, coarse.seconds, selection.used)
    x, z = _start(setup, robot, target, coarse.seconds, selection.used)
    fit = _fitted(setup, robot, target, selection.used, x, z, coarse.seconds, opt)
    return _alignment(setup, robot, target, coarse, selection, fit, opt.drift)


def _too_few_samples(robot: PoseStream, selection: Selection, coarse: CoarseOffset) -> InputError:
    """Fewer than :data:`MIN_SAMPLES` pairs at the coarse offset: a robot that moves implausibly fast (millimetres
    read as metres), or the selection's reasons counted."""
    speed = float(np.median(np.linalg.norm(robot.body_velocities()[1][:, 3:], axis=1)))
    if speed > _IMPLAUSIBLE_SPEED:  # not a limit to widen: millimetres read as metres
        return InputError(
            "robot_poses.unit",
            f"the robot stream's tool moves at a median {speed:.3g} m/s, which no robot arm does "
            f"({selection.describe()}): its positions look like millimetres read as metres; set "
            "robot_poses.unit: mm",
        )
    return InputError(
        "streams",
        f"only {len(selection.used)} camera samples can be paired with the robot stream at the offset "
        f"{coarse.seconds:+.4f} s, at least {MIN_SAMPLES} are needed: {selection.describe()}. The limits are "
        "options (SelectionLimits; docs/datasets.md, 'Streams')",
    )


@dataclass(frozen=True)
class _Fit:
    """The joint fit of the clock and the chain after its last round: the term and solution, the poses (metres),
    the clock ``(offset s, drift)``, the pose sigmas (rad, m), the samples kept and left out, their residuals."""

    term: InterpolatedPosesTerm
    sol: Any  # the engine's solution
    x: np.ndarray
    z: np.ndarray
    clock: np.ndarray
    sigmas: tuple
    samples: np.ndarray
    outliers: np.ndarray
    res: np.ndarray


def _fitted(setup, robot, target, used, x, z, offset: float, opt: AlignmentOptions) -> _Fit:
    """Fit the clock and the chain in rounds (at most :data:`_MAX_ROUNDS`): each re-estimates the pose sigmas from
    the residuals (unless given) and leaves out the samples beyond :data:`_OUTLIER_SIGMAS`, until the sigmas settle
    with no outlier left."""
    sigmas = opt.pose_sigmas or (1e-3, 1e-3)
    clock = np.array([offset, 0.0])
    samples = used
    outliers = np.zeros(0, dtype=int)
    for _ in range(_MAX_ROUNDS):
        term, sol = _solve(setup, robot, target, samples, x, z, clock, sigmas, opt.drift)
        x, z = sol.x_matrix, sol.z_matrix
        clock = np.resize(term.clock(sol.values), 2) if opt.drift else np.array([term.clock(sol.values)[0], 0.0])
        res = term.residuals(sol.values)
        dof = max(3 * len(res) - 3 - (1 if not opt.drift else 2), 1)
        new = (
            sigmas
            if opt.pose_sigmas
            else (
                float(np.sqrt(np.sum(res[:, :3] ** 2) / dof)),
                float(np.sqrt(np.sum(res[:, 3:] ** 2) / dof)),
            )
        )
        norm = np.sqrt(np.sum((res / np.repeat(new, 3)) ** 2, axis=1) / 6.0)
        bad = norm > _OUTLIER_SIGMAS
        settled = np.allclose(new, sigmas, rtol=1e-3) and not bad.any()
        sigmas = new
        if bad.any():
            outliers = np.sort(np.concatenate([outliers, samples[bad]]))
            samples = samples[~bad]
            if len(samples) < MIN_SAMPLES:
                raise InputError("streams", f"only {len(samples)} samples are left after leaving out outliers")
        if settled:
            break
    return _Fit(term, sol, x, z, clock, sigmas, samples, outliers, res)


def _alignment(setup, robot, target, coarse, selection, fit: _Fit, drift: bool) -> TimeAlignment:
    """The alignment the fit gives: the clock with its sigmas (HAC covariance of the samples' residuals), the pairs
    at the fitted clock (the robot stream interpolated at the samples' robot times) and the fit's statistics."""
    term, sol, samples, res, clock = fit.term, fit.sol, fit.samples, fit.res, fit.clock
    whitened, jacobians = sample_jacobians(term, sol.values)
    hac = hac_covariance(whitened, jacobians)
    clock_cov, clock_white = hac.covariance[12:, 12:], hac.white[12:, 12:]
    sigma_white = float(np.sqrt(clock_white[0, 0]))
    times = target.times[samples]
    tau = np.array([term.robot_time(i, term.clock(sol.values)) for i in range(len(samples))])
    base_H_tool = robot.interpolate(tau)
    bend = robot.bend(tau)
    return TimeAlignment(
        seconds=float(clock[0]),
        sigma_seconds=float(np.sqrt(clock_cov[0, 0])),
        sigma_seconds_white=sigma_white,
        correlation_factor=float(clock_cov[0, 0] / clock_white[0, 0]),
        drift=float(clock[1]) if drift else None,
        sigma_drift=float(np.sqrt(clock_cov[1, 1])) if drift else None,
        reference_time=term.t_ref,
        coarse=coarse,
        selection=selection,
        used=samples,
        outliers=fit.outliers,
        times=times,
        base_H_tool=base_H_tool,
        cam_H_target=np.asarray(target.poses[samples]),
        x=fit.x,
        z=fit.z,
        pose_sigmas=tuple(fit.sigmas),
        rms_rotation=float(np.sqrt(np.mean(res[:, :3] ** 2))),
        rms_translation=float(np.sqrt(np.mean(res[:, 3:] ** 2))),
        robot_rate=robot.rate,
        target_rate=target.rate,
        iterations=int(sol.iterations),
        covariance=hac,
        robot=robot,
        target=target,
        setup=setup,
        bend=(float(np.max(bend[:, 0])), float(np.max(bend[:, 1]))),
    )
