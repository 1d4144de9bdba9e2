"""Image streams: time-stamped images paired with a robot stream at the clocks' estimated offset.

The plate pose of each image whose plate is found, by PnP of its marks (``cam_H_cal``, metres), at the image's
stamp (camera clock) makes a target stream; :func:`graphcal.streams.align_streams` aligns it with the robot stream
(the coarse offset, the sample selection, the joint fit of the offset and the hand-eye poses). The image
calibration then runs on the images' marks, each image with the robot pose interpolated at its aligned robot time
``t - offset``: the offset is held there, and :func:`with_offset_uncertainty` adds the offset's uncertainty to the
calibration's covariance (docs/datasets.md, "Streams of images").
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import gtsam
import numpy as np

from graphcal.errors import GraphcalError, InputError
from graphcal.pose import invert
from graphcal.streams.alignment import MIN_SAMPLES, AlignmentOptions, TimeAlignment, align_streams
from graphcal.streams.selection import REASONS
from graphcal.streams.stream import PoseStream

__all__ = ["IMAGE_REASONS", "ImageAlignment", "align_images", "with_offset_uncertainty"]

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
    """

    pose_alignment: TimeAlignment
    image_times: np.ndarray
    detected: np.ndarray
    used: np.ndarray
    reasons: tuple
    base_H_tool: np.ndarray = field(repr=False)

    # What the results, the notes and the figure read of a TimeAlignment.
    @property
    def seconds(self) -> float:
        """The offset, camera clock minus robot clock, s."""
        return self.pose_alignment.seconds

    @property
    def sigma_seconds(self) -> float:
        """Its sigma, s (the time correlation accounted for)."""
        return self.pose_alignment.sigma_seconds

    @property
    def correlation_factor(self) -> float:
        return self.pose_alignment.correlation_factor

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
        d = a.seconds if offset is None else float(offset)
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
        text = (
            f"time offset {1e3 * a.seconds:+.2f} ms +- {1e3 * a.sigma_seconds:.2f} ms (camera clock minus robot "
            f"clock, from the images' PnP plate poses; coarse {1e3 * a.coarse.seconds:+.1f} ms)"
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
        d["samples"] = {"total": len(self.reasons), **self.counts()}
        d["used_samples"] = [int(i) for i in self.used]
        d["offset_in_calibration"] = "held at the alignment's value; its sigma is propagated into the covariance"
        return d


def align_images(
    setup: str,
    robot: PoseStream,
    image_times,
    observations: list,
    camera,
    options: AlignmentOptions | None = None,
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
            f"the plate has a pose in only {len(detected)} of {len(times)} images, at least {MIN_SAMPLES} are needed "
            "to align an image stream with the robot stream",
        )
    found = np.array(detected, dtype=int)
    target = PoseStream(times[found], np.array(poses), "image stream")
    pose_alignment = align_streams(setup, robot, target, options)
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


def with_offset_uncertainty(result, problem, alignment: ImageAlignment, calibrate: Callable):
    """``result`` with the offset's uncertainty added to its covariance (component ``'time_offset'``).

    The calibration held the offset at ``alignment.seconds``. It is calibrated again with the robot poses
    interpolated at the offset plus and minus its sigma (started at the result): half the difference of the
    results is the change one sigma of offset makes, ``s``, and ``s s^T`` is added to the covariance (tangent and
    parameters; refined camera parameters too). The pixel-noise covariance (``result.pixel_covariance``) is kept
    as it was. The drift's uncertainty, when a drift is estimated, is not propagated.

    Parameters
    ----------
    result : graphcal.Result
        The image calibration of ``problem``.
    problem : HandEyeProblem
        Its images are ``alignment.used``, in that order.
    alignment : ImageAlignment
    calibrate : callable(problem, start) -> graphcal.Result
        Calibrates as ``result`` was (same options), from the start poses given by name.
    """
    from graphcal.problem import HandEyeProblem

    used = np.asarray(alignment.used, dtype=int)
    if len(problem.base_H_tool) != len(used):
        raise InputError(
            "problem", f"has {len(problem.base_H_tool)} images, the image stream's alignment uses {len(used)}"
        )
    cov = result.covariance
    sigma = alignment.sigma_seconds
    if not (np.isfinite(sigma) and sigma > 0):
        return result
    runs = []
    for sign in (1.0, -1.0):
        b = alignment.robot_poses(alignment.seconds + sign * sigma)[used]
        shifted = HandEyeProblem(
            problem.setup, problem.camera, list(problem.observations), b, image_names=problem.image_names
        )
        runs.append(calibrate(shifted, {k: np.asarray(v) for k, v in result.poses.items()}))
    plus, minus = runs
    plate, cam = cov.names
    tangent = np.zeros(cov.size)
    params = np.zeros(cov.size)
    for rows, name in ((slice(0, 6), plate), (slice(6, 12), cam)):
        tangent[rows] = 0.5 * _pose_delta(minus.poses[name], plus.poses[name])
        params[rows] = 0.5 * _angle_delta(minus.pose_parameters[name], plus.pose_parameters[name])
    for k, pname in enumerate(cov.parameter_names[12:]):
        key = pname.split(".", 1)[1]
        d = 0.5 * (plus.refined_intrinsics.refined[key] - minus.refined_intrinsics.refined[key])
        tangent[12 + k] = params[12 + k] = d
    added = replace(
        cov,
        tangent=cov.tangent + np.outer(tangent, tangent),
        parameters=cov.parameters + np.outer(params, params),
        components=tuple(cov.components) + ("time_offset",),
    )
    pixel = result.pixel_covariance if result.pixel_covariance is not None else cov
    return replace(result, covariance=added, pixel_covariance=pixel)
