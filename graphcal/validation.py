"""Judge a calibration on its own data: leave-one-image-out prediction, and whether its error bars hold.

For each image ``k``: calibrate without it, predict it from its robot pose through the calibrated chain
``X A_k Z`` (its marks, or its pose observation), and compare with what was measured. The pixel RMS over all
predicted marks needs no reference result, and it punishes both over-fitting and model error (robot inaccuracy,
wrong intrinsics). The cross-check compares it with what each fold's calibration expected (its covariance and
error budget, :mod:`graphcal.prediction`), and the spread of the fold solutions with the reported sigmas (the
jackknife). The same protocol with OpenCV's closed form (``calibrateHandEye`` PARK on PnP plate poses, the plate
pose as the chordal mean of the per-image chain) gives the baseline most users have today.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import gtsam
import numpy as np

from graphcal.errors import InputError
from graphcal.initialize import plate_poses, project_to_rotation
from graphcal.pose import invert
from graphcal.prediction import expected_mark_error, expected_pose_error
from graphcal.problem import HandEyeProblem

__all__ = [
    "LeaveOneOut",
    "leave_one_out",
    "opencv_park",
    "CrossCheck",
    "cross_check",
    "blocked_leave_out",
    "AGREEMENT_RATIO",
    "AGREEMENT_JACKKNIFE",
    "CROSS_CHECK_LIMIT",
]

METHODS = ("graphcal", "opencv-park")


#: The cross-check agrees when actual over predicted leave-one-out error lies in this band (about the 95 % range of
#: the ratio for a correct error model with 6 to 15 images, measured in bench/honesty.py) ...
AGREEMENT_RATIO = (0.55, 1.6)
#: ... and the median jackknife ratio in this one (the same, for the spread of the leave-one-out solutions).
AGREEMENT_JACKKNIFE = (0.5, 2.2)


@dataclass(frozen=True)
class LeaveOneOut:
    """Leave-one-image-out prediction errors, and what the calibrations predicted for them.

    Attributes
    ----------
    method : str
    images : tuple of int
        The images with marks predicted.
    rms_per_image : (K,) float
        RMS distance between predicted and measured marks of each left-out image, pixels.
    rms : float
        RMS over all predicted marks, pixels (NaN without marks).
    predicted_rms_per_image : (K,) float or None
        The RMS error the calibration without image k expected for image k's marks: its pixel noise, its
        per-image error and the calibration's covariance (:func:`graphcal.prediction.expected_mark_error`), pixels.
        None for the OpenCV baseline.
    predicted_rms : float
        ``sqrt(sum predicted^2 / count)`` pooled over all left-out marks, pixels.
    jackknife_sigma_ratio : (12,) float or None
        In the order of ``Result.covariance.tangent`` (plate pose first): the jackknife standard deviation of the
        leave-one-out solutions (``sqrt((K - 1) / K sum (t_k - mean)^2)``, ``t_k`` their tangent offsets from the
        full solution; every image left out once, marks and pose observations) over the standard deviation the
        full calibration reports; NaN where that is 0 (a pose held as a whole). A parameter held in a pose's
        HALCON parameters is not a tangent direction, so its pose's tangent ratios stay finite.
    pose_images : tuple of int
        The images with a pose observation predicted (pose-pair problems).
    pose_rms_per_image, predicted_pose_rms_per_image : (P, 2) float
        Their actual and expected pose residual ``Log(inv(P_k) X A_k Z)``: rotation angle (deg), translation
        (length unit).
    pose_rms, predicted_pose_rms : (2,) float
        Pooled RMS over the pose images: (deg, length unit); NaN without pose images.
    blocks : tuple of (int, int)
        Blocked cross-check (stream data, :func:`blocked_leave_out`): the first and last image of each block left
        out together; empty when every image was left out alone.
    """

    method: str
    images: tuple
    rms_per_image: np.ndarray
    rms: float
    predicted_rms_per_image: np.ndarray | None = None
    predicted_rms: float = math.nan
    jackknife_sigma_ratio: np.ndarray | None = None
    pose_images: tuple = ()
    pose_rms_per_image: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    predicted_pose_rms_per_image: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    pose_rms: np.ndarray = field(default_factory=lambda: np.full(2, math.nan))
    predicted_pose_rms: np.ndarray = field(default_factory=lambda: np.full(2, math.nan))
    blocks: tuple = ()

    @property
    def ratio(self) -> float:
        """Actual over predicted leave-one-out error: marks (pixels), else the pose pairs (mean of the rotation
        and translation ratios). NaN without predictions."""
        if self.images and math.isfinite(self.predicted_rms) and self.predicted_rms > 0:
            return self.rms / self.predicted_rms
        if self.pose_images and np.all(self.predicted_pose_rms > 0):
            return float(np.mean(self.pose_rms / self.predicted_pose_rms))
        return math.nan

    @property
    def median_jackknife_ratio(self) -> float:
        """The median of :attr:`jackknife_sigma_ratio` over the free parameters (NaN without it)."""
        if self.jackknife_sigma_ratio is None or not np.any(np.isfinite(self.jackknife_sigma_ratio)):
            return math.nan
        return float(np.nanmedian(self.jackknife_sigma_ratio))

    @property
    def agrees(self) -> bool:
        """Whether the calibration's error model passed the cross-check: :attr:`ratio` within
        :data:`AGREEMENT_RATIO` and :attr:`median_jackknife_ratio` within :data:`AGREEMENT_JACKKNIFE`."""
        r, j = self.ratio, self.median_jackknife_ratio
        return bool(
            AGREEMENT_RATIO[0] <= r <= AGREEMENT_RATIO[1] and AGREEMENT_JACKKNIFE[0] <= j <= AGREEMENT_JACKKNIFE[1]
        )

    def as_dict(self) -> dict:
        """JSON values (pixels; degrees and the length unit for pose pairs; None where not finite)."""

        def num(v):
            return float(v) if math.isfinite(v) else None

        return {
            "method": self.method,
            "images": list(self.images),
            "rms_px": num(self.rms),
            "rms_per_image_px": [num(v) for v in self.rms_per_image],
            "predicted_rms_px": num(self.predicted_rms),
            "predicted_rms_per_image_px": None
            if self.predicted_rms_per_image is None
            else [num(v) for v in self.predicted_rms_per_image],
            "jackknife_sigma_ratio": None
            if self.jackknife_sigma_ratio is None
            else [num(v) for v in self.jackknife_sigma_ratio],
            "pose_images": list(self.pose_images),
            "pose_rms": [num(v) for v in self.pose_rms],
            "predicted_pose_rms": [num(v) for v in self.predicted_pose_rms],
            "ratio": num(self.ratio),
            "median_jackknife_ratio": num(self.median_jackknife_ratio),
            "agrees": self.agrees,
            "agreement_bands": {"ratio": list(AGREEMENT_RATIO), "jackknife": list(AGREEMENT_JACKKNIFE)},
            "left_out": (
                f"contiguous blocks of samples ({len(self.blocks)} blocks, each longer than the errors' correlation "
                "in time), one block per calibration"
                if self.blocks
                else "one image per calibration"
            ),
            "blocks": [list(b) for b in self.blocks],
        }


def opencv_park(middles: np.ndarray, cam_H_cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X, Z of ``cam_H_cal_i = X A_i Z`` by OpenCV's calibrateHandEye (PARK) and a chordal-mean plate pose.

    OpenCV's "gripper2base" is ``inv(A_i)`` (moving camera: base_H_tool; stationary: tool_H_base) and its result
    "cam2gripper" is ``inv(X)``.
    """
    inv_a = np.array([invert(a) for a in middles])
    r, t = cv2.calibrateHandEye(
        [np.ascontiguousarray(h[:3, :3]) for h in inv_a],
        [np.ascontiguousarray(h[:3, 3:4]) for h in inv_a],
        [np.ascontiguousarray(c[:3, :3]) for c in cam_H_cal],
        [np.ascontiguousarray(c[:3, 3:4]) for c in cam_H_cal],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    x_inv = np.eye(4)
    x_inv[:3, :3] = project_to_rotation(r)
    x_inv[:3, 3] = np.ravel(t)
    zs = inv_a @ x_inv @ cam_H_cal
    z = np.eye(4)
    z[:3, :3] = project_to_rotation(zs[:, :3, :3].sum(axis=0))
    z[:3, 3] = zs[:, :3, 3].mean(axis=0)
    return invert(x_inv), z


def leave_one_out(problem: HandEyeProblem, method: str = "graphcal", result=None, **calibrate_options) -> LeaveOneOut:
    """Leave-one-image-out prediction of ``problem``'s images, and (graphcal) what each calibration predicted.

    Every image is left out once; each fold reruns the whole calibration (the default model choice included) on
    the others and predicts the left-out image from its robot pose: its marks (pixels), or its pose observation
    (rotation and translation). Everything that predicts image k, the estimate, its covariance, the error budget
    and the model choice, is computed without image k.

    Parameters
    ----------
    problem : HandEyeProblem
        Needs at least 4 images.
    method : {'graphcal', 'opencv-park'}
    result : Result, optional
        ``calibrate(problem, **calibrate_options)``, when it is at hand (graphcal method; saves one calibration).
    **calibrate_options
        Passed to :func:`graphcal.calibrate` (graphcal method only), e.g. ``robust='huber'``,
        ``robot_noise=(rad, m)``, ``refine_intrinsics=True`` or ``model='pixel-noise'`` (the left-out image is
        then predicted with the camera refined without it).

    Images the calibration dropped (``drop_outlier_images=True``: ``result.dropped_images``) are neither predicted
    nor in the folds' fits: the cross-check tests the result on the images it is computed from.
    """
    if method not in METHODS:
        raise InputError("method", f"must be one of {METHODS}, got {method!r}")
    if problem.num_images < 4:
        raise InputError("problem", f"leave-one-out needs at least 4 images, got {problem.num_images}")
    if method == "opencv-park" and not problem.mark_images:
        raise InputError("problem", "has no images with marks to predict")
    if method == "opencv-park":
        return _park_leave_one_out(problem)
    return _leave_out(problem, [[k] for k in range(problem.num_images)], result, False, calibrate_options)


def blocked_leave_out(problem: HandEyeProblem, blocks, result=None, **calibrate_options) -> LeaveOneOut:
    """:func:`leave_one_out` with contiguous blocks of images left out together (samples of a stream).

    Samples whose errors are correlated in time are not independent: leaving one out, its neighbours still hold
    most of its error, and the left-out sample looks better predicted, the folds' solutions more alike, than new
    data would be. Blocks longer than the errors' correlation length are nearly independent: each block is left out
    once, its samples predicted from the calibration of the others, and the jackknife is the delete-a-block one
    (``(B - 1) / B sum (t_b - mean)^2`` over the B blocks' solutions).

    Parameters
    ----------
    problem : HandEyeProblem
    blocks : sequence of sequences of int
        At least 4 blocks of image indices (each contiguous in time), together every image once.
    result : Result, optional
        The whole calibration (its covariance is the one judged; for stream data the time-correlated one).
    **calibrate_options
        As :func:`leave_one_out`.

    Notes
    -----
    A fold's prediction of its left-out samples uses the whole calibration's covariance scaled by ``K / K_fold``
    (the fold's own covariance from :func:`graphcal.calibrate` would assume independent samples).
    """
    folds = [sorted(int(i) for i in b) for b in blocks]
    if len(folds) < 4 or sorted(i for f in folds for i in f) != list(range(problem.num_images)):
        raise InputError("blocks", f"must be at least 4 blocks holding each of the {problem.num_images} images once")
    return _leave_out(problem, folds, result, True, calibrate_options)


def _leave_out(problem, folds, result, blocked: bool, calibrate_options) -> LeaveOneOut:
    """Calibrate without each fold, predict its images; ``blocked``: the folds predict with the whole calibration's
    covariance scaled by the images kept (else each with its own)."""
    from graphcal.calibration import calibrate

    x_name, z_name = problem.unknown_names
    calibrate_options = dict(calibrate_options)
    given_start = calibrate_options.pop("start", None)  # the folds start where the whole calibration ended
    quiet = {**calibrate_options, "warn": False}  # the calibrations are the cross-check's: it reports their findings
    full = result if result is not None else calibrate(problem, start=given_start, **quiet)
    start = {x_name: full.poses[x_name], z_name: full.poses[z_name]}
    # Images the calibration dropped (drop_outlier_images) are neither predicted nor fitted: the cross-check tests
    # the result on the images it stands on (a dropped image with a swapped pose would be 'predicted' 240 px off).
    dropped = set(full.dropped_images)
    kept = [i for i in range(problem.num_images) if i not in dropped]
    folds = [f for f in ([k for k in fold if k not in dropped] for fold in folds) if f]
    marks = _Pooled()
    poses = _Pooled()
    replicates = []
    mark_images = set(problem.mark_images)
    for fold_images in folds:
        left = set(fold_images)
        others = [i for i in kept if i not in left]
        # (the whole calibration has said what input mistake it sees; a fold would only repeat it)
        fold = calibrate(problem.subset(others), start=start, **{**quiet, "diagnose_mistakes": False})
        replicates.append(_tangent_offset(full, fold))
        if blocked:
            fold = _with_scaled_covariance(fold, full.covariance, len(kept) / len(others))
        for k in fold_images:
            obs = problem.observations[k]
            chain = fold.poses[x_name] @ problem.chain_middles[k] @ fold.poses[z_name]
            if k in mark_images:
                p_cam = obs.points_cal @ chain[:3, :3].T + chain[:3, 3]
                sq = np.sum((fold.camera.project(p_cam, check=False) - obs.pixels) ** 2, axis=1)
                predicted = expected_mark_error(fold, obs.points_cal, problem.base_H_tool[k])
                marks.add(k, [float(np.sum(sq))], [predicted**2 * len(sq)], len(sq))
            else:
                e = gtsam.Pose3.Logmap(gtsam.Pose3(invert(obs.cam_H_cal) @ chain))
                rot_deg, trans = expected_pose_error(fold, problem.base_H_tool[k])
                actual = [math.degrees(float(np.linalg.norm(e[:3]))) ** 2, float(np.sum(e[3:] ** 2))]
                poses.add(k, actual, [rot_deg**2, trans**2], 1)
    return LeaveOneOut(
        "graphcal",
        tuple(marks.images),
        marks.per_image()[:, 0],
        marks.pooled()[0],
        predicted_rms_per_image=marks.per_image(predicted=True)[:, 0],
        predicted_rms=marks.pooled(predicted=True)[0],
        jackknife_sigma_ratio=_jackknife_ratio(np.array(replicates), full),
        pose_images=tuple(poses.images),
        pose_rms_per_image=poses.per_image(),
        predicted_pose_rms_per_image=poses.per_image(predicted=True),
        pose_rms=poses.pooled(),
        predicted_pose_rms=poses.pooled(predicted=True),
        blocks=tuple((f[0], f[-1]) for f in folds) if blocked else (),
    )


def _with_scaled_covariance(fold, covariance, factor: float):
    """``fold`` predicting with ``covariance`` (a :class:`graphcal.quality.Covariance`) times ``factor``."""
    from dataclasses import replace

    return replace(
        fold,
        covariance=replace(covariance, tangent=factor * covariance.tangent, parameters=factor * covariance.parameters),
    )


class _Pooled:
    """Squared errors of the left-out images, actual and predicted, pooled by count."""

    def __init__(self):
        self.images, self.actual, self.predicted, self.counts = [], [], [], []

    def add(self, image: int, actual, predicted, count: int) -> None:
        self.images.append(image)
        self.actual.append(actual)
        self.predicted.append(predicted)
        self.counts.append(count)

    def per_image(self, predicted: bool = False) -> np.ndarray:
        if not self.images:
            return np.zeros((0, 2))
        sums = np.array(self.predicted if predicted else self.actual, dtype=float).reshape(len(self.images), -1)
        return np.sqrt(sums / np.array(self.counts, dtype=float)[:, None])

    def pooled(self, predicted: bool = False) -> np.ndarray:
        if not self.images:
            return np.full(2, math.nan)
        sums = np.array(self.predicted if predicted else self.actual, dtype=float).reshape(len(self.images), -1)
        return np.sqrt(sums.sum(axis=0) / float(sum(self.counts)))


def _tangent_offset(full, fold) -> np.ndarray:
    """(12,) the fold's poses as right perturbations of the full calibration's, plate pose first."""
    out = []
    for name in (full.unknown_names[1], full.unknown_names[0]):
        out.append(gtsam.Pose3.Logmap(gtsam.Pose3(invert(full.poses[name]) @ fold.poses[name])))
    return np.concatenate(out)


def _jackknife_ratio(replicates: np.ndarray, full) -> np.ndarray:
    k = len(replicates)
    spread = np.sqrt((k - 1) / k * np.sum((replicates - replicates.mean(axis=0)) ** 2, axis=0))
    reported = full.covariance.tangent_standard_deviations[:12]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = spread / reported
    ratio[~(reported > 1e-15 * max(float(reported.max()), 1e-300))] = math.nan
    return ratio


def _park_leave_one_out(problem: HandEyeProblem) -> LeaveOneOut:
    """OpenCV's closed form, the same protocol over the images with marks (no predictions of its own)."""
    plates = plate_poses(problem)
    per_image, sq_sum, count = [], 0.0, 0
    for k in problem.mark_images:
        others = [i for i in range(problem.num_images) if i != k]
        x, z = opencv_park(problem.chain_middles[others], plates[others])
        obs = problem.observations[k]
        chain = x @ problem.chain_middles[k] @ z
        p_cam = obs.points_cal @ chain[:3, :3].T + chain[:3, 3]
        sq = np.sum((problem.camera.project(p_cam, check=False) - obs.pixels) ** 2, axis=1)
        per_image.append(math.sqrt(float(np.mean(sq))))
        sq_sum += float(np.sum(sq))
        count += len(sq)
    return LeaveOneOut("opencv-park", problem.mark_images, np.array(per_image), math.sqrt(sq_sum / count))


#: The cross-check runs up to this many images by default (each image one more calibration).
CROSS_CHECK_LIMIT = 50


@dataclass(frozen=True)
class CrossCheck:
    """Whether a calibration's error bars held on its own data (leave-one-image-out), or why it was not run.

    Attributes
    ----------
    ran : bool
    reason : str
        Why not, when it did not run ('' when it ran).
    leave_one_out : LeaveOneOut or None
    """

    ran: bool
    reason: str = ""
    leave_one_out: LeaveOneOut | None = None

    @property
    def agrees(self) -> bool | None:
        """:attr:`LeaveOneOut.agrees`; None when it did not run."""
        return None if self.leave_one_out is None else self.leave_one_out.agrees

    @property
    def summary(self) -> str:
        """One sentence: what the left-out images showed against what was expected, and the verdict."""
        if self.leave_one_out is None:
            return f"not run: {self.reason}"
        loo = self.leave_one_out
        if loo.images:
            seen = f"left-out images off by {loo.rms:.3g} px where {loo.predicted_rms:.3g} px was expected"
        else:
            seen = (
                f"left-out pose pairs off by {loo.pose_rms[0]:.3g} deg / {1000 * loo.pose_rms[1]:.3g} mm where "
                f"{loo.predicted_pose_rms[0]:.3g} deg / {1000 * loo.predicted_pose_rms[1]:.3g} mm was expected"
            )
        verdict = "agrees" if loo.agrees else "DISAGREES"
        if loo.blocks:  # stream data: samples correlated in time are left out by contiguous blocks
            verdict += f" (blocked: {len(loo.blocks)} contiguous blocks of samples left out in turn)"
        folds = "leave-a-block-out" if loo.blocks else "leave-one-out"
        return (
            f"{verdict}: {seen} (ratio {loo.ratio:.2f}, band {AGREEMENT_RATIO[0]}-{AGREEMENT_RATIO[1]}); the "
            f"{folds} solutions spread {loo.median_jackknife_ratio:.2f} times the reported sigmas (median, band "
            f"{AGREEMENT_JACKKNIFE[0]}-{AGREEMENT_JACKKNIFE[1]})"
        )

    def as_dict(self) -> dict:
        """JSON values."""
        out = {"ran": self.ran, "reason": self.reason, "agrees": self.agrees, "summary": self.summary}
        if self.leave_one_out is not None:
            out["leave_one_out"] = self.leave_one_out.as_dict()
        return out


def cross_check(
    problem: HandEyeProblem, result=None, limit: int = CROSS_CHECK_LIMIT, blocks=None, **calibrate_options
) -> CrossCheck:
    """The leave-one-image-out cross-check of a calibration when it is affordable (``limit`` images at most).

    Parameters
    ----------
    problem : HandEyeProblem
    result : Result, optional
        ``calibrate(problem, **calibrate_options)`` when it is at hand (saves one calibration).
    limit : int
        Skip problems with more images with marks (each costs one calibration), or ten times as many pose pairs.
    blocks : sequence of sequences of int, optional
        Stream data: the blocks of samples left out together (:func:`blocked_leave_out`; one calibration per
        block, whatever the number of samples). An empty sequence: the recording is too short for enough blocks
        longer than its errors' correlation, and the cross-check is not run.
    **calibrate_options
        As the calibration used them.
    """
    if blocks is not None:
        if len(blocks) < 4:
            return CrossCheck(
                False,
                f"{len(blocks)} blocks of samples longer than the errors' correlation in time: a blocked cross-check "
                "needs at least 4 (leaving single samples out would be optimistic)",
            )
        return CrossCheck(True, "", blocked_leave_out(problem, blocks, result=result, **calibrate_options))
    marks = len(problem.mark_images)
    if marks > limit or problem.num_images > 10 * limit:  # (a pose pair costs a tenth of an image)
        return CrossCheck(False, f"{problem.num_images} images, more than {limit} (each costs a calibration)")
    if problem.num_images < 4:
        return CrossCheck(False, f"{problem.num_images} images: leave-one-out needs at least 4")
    return CrossCheck(True, "", leave_one_out(problem, result=result, **calibrate_options))
