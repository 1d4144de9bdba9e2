"""Image streams: time-stamped images paired with a robot stream at the clocks' estimated offset.

The plate pose of each image whose plate is found, by PnP of its marks (``cam_H_cal``, metres), at the image's
stamp (camera clock) makes a target stream; :func:`graphcal.streams.align_streams` aligns it with the robot stream
(the coarse offset, the sample selection, the joint fit of the offset and the hand-eye poses). The image
calibration then runs on the images' marks, each image with the robot pose interpolated at its aligned robot time
``t - offset``; :func:`fit_offset_on_marks` estimates the offset on the marks (the calibration's profile over the
offset) and adds its uncertainty to the covariance (docs/datasets.md, "Streams of images").
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import gtsam
import numpy as np

from graphcal.errors import GraphcalError, InputError
from graphcal.pose import invert
from graphcal.streams.alignment import MIN_SAMPLES, AlignmentOptions, TimeAlignment, align_streams
from graphcal.streams.selection import REASONS
from graphcal.streams.stream import PoseStream

__all__ = ["IMAGE_REASONS", "ImageAlignment", "OffsetOnMarks", "align_images", "fit_offset_on_marks"]

#: Why an image of an image stream is left out (the keys of :data:`graphcal.streams.REASONS`, and these).
IMAGE_REASONS = {
    "not found": "the plate was not found in it",
    "no pose": "PnP found no plate pose from its marks",
    **REASONS,
    "outlier": "its plate pose is an outlier of the time alignment (beyond 5 sigma)",
}


@dataclass(frozen=True)
class ImageAlignment:
    """An image stream aligned with a robot stream.

    Attributes
    ----------
    pose_alignment : TimeAlignment
        The alignment of the images' PnP plate poses (its target stream's sample ``j`` is image ``detected[j]``).
    image_times : (M,) float
        Every image's stamp, camera clock, s.
    detected : (K,) int
        The images with a plate pose, increasing.
    used : (U,) int
        The images the calibration uses (the selection's, minus the outliers), increasing.
    reasons : tuple of M (str or None)
        Per image, the key of :data:`IMAGE_REASONS` it was left out for, or None if used.
    base_H_tool : (M, 4, 4) float
        Every image's robot pose interpolated at its robot time (metres); for images left out it is taken at the
        nearest end of the robot stream and means nothing.
    marks_offset : (float, float) or None
        The offset and its sigma (s) estimated on the images' marks (:func:`fit_offset_on_marks`); None: the PnP
        poses' alignment is the offset.
    """

    pose_alignment: TimeAlignment
    image_times: np.ndarray
    detected: np.ndarray
    used: np.ndarray
    reasons: tuple
    base_H_tool: np.ndarray = field(repr=False)
    marks_offset: tuple | None = None

    # What the results, the notes and the figure read of a TimeAlignment.
    @property
    def seconds(self) -> float:
        """The offset, camera clock minus robot clock, s: the marks' estimate if made, else the PnP poses'."""
        return self.pose_alignment.seconds if self.marks_offset is None else self.marks_offset[0]

    @property
    def sigma_seconds(self) -> float:
        """Its sigma, s (the PnP poses': with the time correlation accounted for)."""
        return self.pose_alignment.sigma_seconds if self.marks_offset is None else self.marks_offset[1]

    @property
    def source(self) -> str:
        """Which estimate :attr:`seconds` is: ``'marks'`` or ``'pnp poses'``."""
        return "pnp poses" if self.marks_offset is None else "marks"

    @property
    def correlation_factor(self) -> float:
        return self.pose_alignment.correlation_factor

    @property
    def coarse(self):
        """The coarse step of the PnP poses' alignment (:class:`~graphcal.streams.coarse.CoarseOffset`)."""
        return self.pose_alignment.coarse

    @property
    def robot(self) -> PoseStream:
        return self.pose_alignment.robot

    @property
    def target(self) -> PoseStream:
        """The images' PnP plate poses as a stream."""
        return self.pose_alignment.target

    @property
    def setup(self) -> str:
        return self.pose_alignment.setup

    def robot_times(self, offset: float | None = None) -> np.ndarray:
        """(M,) every image's robot time, s: ``t - offset [- drift (t - t_ref)]`` (default the estimated offset)."""
        a = self.pose_alignment
        d = self.seconds if offset is None else float(offset)
        t = np.asarray(self.image_times, dtype=float)
        return t - d - ((a.drift or 0.0) * (t - a.reference_time))

    def robot_poses(self, offset: float | None = None) -> np.ndarray:
        """(M, 4, 4) every image's robot pose at :meth:`robot_times` (clamped to the robot stream), metres."""
        tau = np.clip(self.robot_times(offset), self.robot.times[0], self.robot.times[-1])
        return self.robot.interpolate(tau)

    def counts(self) -> dict:
        """{'used': n, reason: n, ...} over the images (only the reasons that occurred)."""
        c = Counter(r for r in self.reasons if r is not None)
        return {"used": int(len(self.used)), **{k: int(c[k]) for k in IMAGE_REASONS if c[k]}}

    def describe(self) -> str:
        """One line: the offset, its sigma, the images used and why the others were left out."""
        a = self.pose_alignment
        source = (
            "from the images' PnP plate poses"
            if self.marks_offset is None
            else f"on the images' marks; PnP plate poses {1e3 * a.seconds:+.2f} ms +- {1e3 * a.sigma_seconds:.2f} ms"
        )
        text = (
            f"time offset {1e3 * self.seconds:+.2f} ms +- {1e3 * self.sigma_seconds:.2f} ms (camera clock minus "
            f"robot clock, {source}; coarse {1e3 * a.coarse.seconds:+.1f} ms)"
        )
        if a.drift is not None:
            text += f", drift {1e6 * a.drift:+.1f} +- {1e6 * (a.sigma_drift or 0.0):.1f} ppm"
        counts = self.counts()
        left = [f"{counts[k]} {IMAGE_REASONS[k]}" for k in IMAGE_REASONS if k in counts]
        text += f"; {counts['used']} of {len(self.reasons)} images used"
        return text + (f" (left out: {'; '.join(left)})" if left else "")

    def as_dict(self) -> dict:
        """result.json's ``time_offset`` (as :meth:`TimeAlignment.as_dict`), its samples counted over the images:
        ``samples`` per reason, ``used_samples`` the used images' indices (the data set's image order)."""
        d = self.pose_alignment.as_dict()
        d["source"] = "images"
        d["estimated_on"] = self.source
        d["pnp_seconds"] = self.pose_alignment.seconds
        d["pnp_sigma_seconds"] = self.pose_alignment.sigma_seconds
        if self.marks_offset is not None:  # the PnP fit's own statistics describe that fit, not this offset
            for key in _PNP_FIT_KEYS:
                d[f"pnp_{key}"] = d.pop(key)
            d["covariance_method"] = (
                "the curvature of the marks' reprojection cost over the offset (a profile: every other unknown free "
                "at each offset); docs/datasets.md, 'Streams of images'"
            )
        d["seconds"], d["sigma_seconds"] = self.seconds, self.sigma_seconds
        d["samples"] = {"total": len(self.reasons), **self.counts()}
        d["used_samples"] = [int(i) for i in self.used]
        return d


def align_images(
    setup: str,
    robot: PoseStream,
    image_times,
    observations: list,
    camera,
    options: AlignmentOptions | None = None,
    check_chain: Callable | None = None,
) -> ImageAlignment:
    """Align an image stream with a robot stream from the images' PnP plate poses.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    robot : PoseStream
        ``base_H_tool`` on the robot clock, metres.
    image_times : (M,) float
        The images' stamps, camera clock, s, strictly increasing.
    observations : list of M (Observation or None)
        Each image's detected marks (None: the plate was not found).
    camera : CameraModel
        A perspective camera (PnP).
    options : AlignmentOptions, optional
    check_chain : callable(robot, target, offset, used), optional
        Called between the coarse offset and the fine alignment with the robot stream, the PnP poses' stream, the
        coarse offset (s) and the samples that can be paired: the data-set layer's chain test of the usual input
        mistakes (:func:`graphcal.datasets.stream_mistakes.check_stream_chain`), which raises when one explains
        the streams.

    Raises
    ------
    InputError
        Stamps and observations of different lengths, fewer than :data:`MIN_SAMPLES` images with a plate pose,
        and :func:`align_streams`' errors (parameter ``streams`` or ``search_range``).
    """
    from graphcal.initialize import plate_pose_of

    times = np.asarray(image_times, dtype=float).reshape(-1)
    if len(times) != len(observations):
        raise InputError("image_times", f"{len(times)} stamps for {len(observations)} images")
    reasons: list = [None] * len(times)
    detected, poses = [], []
    for i, obs in enumerate(observations):
        if obs is None:
            reasons[i] = "not found"
            continue
        try:
            poses.append(plate_pose_of(camera, obs))
        except GraphcalError:
            reasons[i] = "no pose"
            continue
        detected.append(i)
    if len(detected) < MIN_SAMPLES:
        raise InputError(
            "images",
            (
                f"the plate has a pose in only {len(detected)} of {len(times)} images"
                if len(detected) < len(times)
                else f"the stream has only {len(times)} images"
            )
            + f", at least {MIN_SAMPLES} with a plate pose are needed to align an image stream with the robot stream",
        )
    found = np.array(detected, dtype=int)
    target = PoseStream(times[found], np.array(poses), "image stream")
    coarse = None
    if check_chain is not None:
        from graphcal.streams.coarse import coarse_offset
        from graphcal.streams.selection import select_samples

        opt = options or AlignmentOptions()
        coarse = coarse_offset(robot, target, opt.search_range)
        pairable = select_samples(robot, target, coarse.seconds, opt.limits, coarse.jumps).used
        if len(pairable) >= 3:  # (fewer: align_streams says how many it needs and why they were left out)
            check_chain(robot, target, coarse.seconds, pairable)
    pose_alignment = align_streams(setup, robot, target, options, coarse=coarse)
    for j, why in enumerate(pose_alignment.selection.reasons):
        reasons[found[j]] = why
    for j in pose_alignment.outliers:
        reasons[found[j]] = "outlier"
    used = found[pose_alignment.used]
    aligned = ImageAlignment(pose_alignment, times, found, used, tuple(reasons), np.zeros((0, 4, 4)))
    return replace(aligned, base_H_tool=aligned.robot_poses())


def _pose_delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(6,) ``Log(inv(a) b)`` in gtsam's right-perturbation tangent, [rot (rad), trans (m)]."""
    return np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(invert(a) @ b)))


def _angle_delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Parameter differences ``b - a``, angles (the last three, degrees) wrapped into [-180, 180)."""
    d = np.asarray(b, dtype=float)[:6] - np.asarray(a, dtype=float)[:6]
    d[3:] = (d[3:] + 180.0) % 360.0 - 180.0
    return d


@dataclass(frozen=True)
class OffsetOnMarks:
    """The image calibration with the offset estimated on the marks (:func:`fit_offset_on_marks`).

    Attributes
    ----------
    result : graphcal.Result
        The calibration at the final offset, the offset's sigma in its covariance (component ``'time_offset'``).
    problem : HandEyeProblem
        The problem it calibrated: the images, each with the robot pose interpolated at the final offset.
    alignment : ImageAlignment
        The alignment with the final offset (``source`` says whether the marks' or the PnP poses').
    """

    result: Any
    problem: Any
    alignment: ImageAlignment


# Rounds of the offset's profile on the marks (each: calibrations at the centre +- the PnP sigma).
#: The keys of the PnP poses' alignment record that describe its own fit (``pnp_`` ones when the marks fix the offset).
_PNP_FIT_KEYS = (
    "sigma_seconds_white",
    "correlation_factor",
    "covariance_method",
    "correlation_seconds",
    "correlated_share",
    "long_run_factor",
    "pose_sigmas",
    "rms_rotation_deg",
    "rms_translation",
)
#: The unknowns a profile of the offset fits: both poses (12) and the offset.
_PROFILED_UNKNOWNS = 13
_PROFILE_ROUNDS = 3


def _with_robot_poses(problem, base_H_tool):
    from graphcal.problem import HandEyeProblem

    return HandEyeProblem(
        problem.setup, problem.camera, list(problem.observations), base_H_tool, image_names=problem.image_names
    )


def _squared_pixels(result) -> float:
    return float(sum(np.sum(np.asarray(r, dtype=float) ** 2) for r in result.residuals))


def fit_offset_on_marks(
    result, problem, alignment: ImageAlignment, calibrate: Callable, final: Callable | None = None
) -> OffsetOnMarks:
    """Estimate the offset on the images' marks, calibrate at it, and add its sigma to the covariance.

    ``result`` calibrated ``problem`` with the offset held at the PnP alignment's (``alignment.seconds``, sigma
    ``h``). The problem is calibrated again with the robot poses interpolated at the offset ``+- h`` (started at
    the result, the same options). Their reprojection costs ``C(d)`` (sum of squared pixel residuals) and the
    result's make a parabola: its lowest point is the offset that the marks fit best with all the other unknowns
    free (the offset's profile), and its curvature gives the offset's sigma ``sqrt(2 s^2 / C'')``, ``s`` the
    pixel sigma the result's covariance assumes (declared, or estimated from the residuals). The problem is
    calibrated once more at that offset. The poses' change per second of offset ``g`` (from the two calibrations
    at the last centre ``+- h``) makes the covariance of the joint estimate, ``cov(poses | offset) + g g^T
    sigma^2`` (tangent and parameters; refined camera parameters too).

    Three cases keep the PnP alignment's offset and sigma instead (``alignment.source`` says which was used): an
    error model other than pixel noise (per-image errors are shared by an image's marks, so the marks' cost would
    overstate how well they fix the offset), a robust loss that weighted marks down (the sum of squares is not what
    was minimised), and a cost that does not curve upwards, or whose lowest point is not reached in three rounds
    (the marks do not fix the offset). A lowest point more than ``2 h`` away is sampled again around a centre moved
    by ``2 h`` towards it. The drift, when estimated, is held and its sigma not propagated.

    When the final calibration refines camera parameters that the calibrations at ``+- h`` held (it chose another
    error model), the offset's share in those parameters is left out (their entries of ``g`` are 0).

    Parameters
    ----------
    result : graphcal.Result
        The image calibration of ``problem``.
    problem : HandEyeProblem
        Its images are ``alignment.used``, in that order.
    alignment : ImageAlignment
    calibrate : callable(problem, start) -> graphcal.Result
        Calibrates as ``result`` was (same options, the same error model), from the start poses given by name.
    final : callable(problem, start) -> graphcal.Result, optional
        Calibrates the problem at the final offset (default ``calibrate``): with the options ``result`` was
        calibrated with (``model='auto'`` chooses the error model again, and the result says it was not forced).
    """
    used = np.asarray(alignment.used, dtype=int)
    if len(problem.base_H_tool) != len(used):
        raise InputError(
            "problem", f"has {len(problem.base_H_tool)} images, the image stream's alignment uses {len(used)}"
        )
    d0, h = alignment.seconds, alignment.sigma_seconds
    if not (np.isfinite(h) and h > 0):
        return OffsetOnMarks(result, problem, alignment)
    start = {k: np.asarray(v) for k, v in result.poses.items()}
    marks = sum(len(r) for r in result.residuals)
    unweighted = all(np.all(np.asarray(w) == 1.0) for w in result.point_weights)  # no robust loss at work
    # More residuals than the 12 pose parameters and the offset: the profile's curvature says something.
    profile = result.model == "pixel-noise" and unweighted and marks * 2 > _PROFILED_UNKNOWNS
    last = final or calibrate
    final_result, sigma, centre, at_centre = result, h, d0, result
    first: tuple = ()
    for _ in range(_PROFILE_ROUNDS):
        plus, minus = (
            calibrate(_with_robot_poses(problem, alignment.robot_poses(centre + sign * h)[used]), start)
            for sign in (1, -1)
        )
        first = first or (plus, minus)
        c_minus, c0, c_plus = _squared_pixels(minus), _squared_pixels(at_centre), _squared_pixels(plus)
        curvature = (c_minus - 2.0 * c0 + c_plus) / h**2
        if not (profile and curvature > 0):
            break
        shift = 0.5 * h * (c_minus - c_plus) / (c_minus - 2.0 * c0 + c_plus)
        if abs(shift) > 2.0 * h:  # beyond the parabola's reach: sample again nearer the lowest point
            centre += float(np.clip(shift, -2.0 * h, 2.0 * h))
            at_centre = calibrate(_with_robot_poses(problem, alignment.robot_poses(centre)[used]), start)
            continue
        d1, sigma = centre + shift, float(np.sqrt(2.0 * result.covariance.pixel_sigma**2 / curvature))
        problem = _with_robot_poses(problem, alignment.robot_poses(d1)[used])
        final_result = last(problem, start)
        alignment = replace(alignment, marks_offset=(float(d1), sigma), base_H_tool=alignment.robot_poses(d1))
        break
    if alignment.marks_offset is None:  # the PnP poses' offset, held; the changes around it
        plus, minus = first
    cov = final_result.covariance
    scale = sigma / h  # the calibrations at +- h, scaled to one sigma of the final offset
    plate, cam = cov.names
    tangent = np.zeros(cov.size)
    params = np.zeros(cov.size)
    for rows, name in ((slice(0, 6), plate), (slice(6, 12), cam)):
        tangent[rows] = 0.5 * scale * _pose_delta(minus.poses[name], plus.poses[name])
        params[rows] = 0.5 * scale * _angle_delta(minus.pose_parameters[name], plus.pose_parameters[name])
    for k, pname in enumerate(cov.parameter_names[12:]):
        key = pname.split(".", 1)[1]
        stepped = [r.refined_intrinsics.refined if r.refined_intrinsics is not None else {} for r in (plus, minus)]
        if key not in stepped[0] or key not in stepped[1]:
            continue  # the calibrations at +- h held this camera parameter (the final one chose another model)
        tangent[12 + k] = params[12 + k] = 0.5 * scale * (stepped[0][key] - stepped[1][key])
    added = replace(
        cov,
        tangent=cov.tangent + np.outer(tangent, tangent),
        parameters=cov.parameters + np.outer(params, params),
        components=tuple(cov.components) + ("time_offset",),
    )
    pixel = final_result.pixel_covariance if final_result.pixel_covariance is not None else cov
    return OffsetOnMarks(replace(final_result, covariance=added, pixel_covariance=pixel), problem, alignment)
