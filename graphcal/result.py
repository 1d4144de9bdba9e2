"""The result of :func:`graphcal.calibrate`: an immutable record, and the records it is made of.

Metres and radians throughout (degrees only where a name ends in ``_deg``); poses are (4, 4) arrays named by
their frames. Nothing in a :class:`Result` refers to the solver that produced it: every array is a copy.
"""

from __future__ import annotations

import math
import warnings as _warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from graphcal._readonly import ReadOnlyDict
from graphcal.budget import ErrorBudget
from graphcal.diagnostics import Diagnostic
from graphcal.engine import MotionAnalysis
from graphcal.errors import InputError
from graphcal.pose import as_transform, invert
from graphcal.quality import Covariance, PoseChainErrors, image_summary

__all__ = ["Result", "IterationStats", "RobotNoise", "RefinedIntrinsics"]

#: The farthest point :meth:`Result.camera_to_base` maps (m): beyond it the points are millimetres.
_FARTHEST_POINT_M = 100.0


@dataclass(frozen=True)
class IterationStats:
    """One entry of the error history (entry 0 at the start values).

    Attributes
    ----------
    iteration : int
        0 for the start values, then 1, 2, ...
    cost : float
        Sum of the squared whitened (and weighted) residuals of all measurements.
    rms_pixels : float
        RMS reprojection error of the marks, pixels (NaN without marks).
    rms_metres : float
        RMS distance of the plate points from their marks' lines of sight (HALCON's NumErrors), metres.
    damping : float or None
        Levenberg-Marquardt's damping factor lambda after the iteration (gtsam's ``lambda_()``); None at the start
        values, for Gauss-Newton, and for the entries that repeat a converged value.
    accepted : bool or None
        Whether the iteration moved the estimate (False: LM found no step that lowers the cost); None at the
        start values and for repeated entries.
    """

    iteration: int
    cost: float
    rms_pixels: float
    rms_metres: float
    damping: float | None
    accepted: bool | None


@dataclass(frozen=True)
class RobotNoise:
    """The robot-pose noise model of a calibration with noisy robot poses (``robot_noise=``).

    Attributes
    ----------
    rotation_sigma : float
        Standard deviation per rotation component, radians: as given, or as estimated.
    translation_sigma : float
        Standard deviation per translation component, metres.
    estimated : bool
        True when the sigmas were estimated from the data (``estimate_robot_noise=True``).
    images : tuple of int
        The problem's image indices of the rows below (the images with marks).
    corrections : (M, 6) float
        ``Log(inv(reported) estimated)`` per image: [rot (rad), trans (m)] in the tool frame.
    base_H_tool : (M, 4, 4) float
        The estimated robot poses.
    """

    rotation_sigma: float
    translation_sigma: float
    estimated: bool
    images: tuple[int, ...]
    corrections: np.ndarray
    base_H_tool: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "corrections", _read_only(self.corrections))
        object.__setattr__(self, "base_H_tool", _read_only(self.base_H_tool))

    def as_dict(self) -> dict:
        """The record as the dict ``Result.robot`` held before (keys as the attribute names, without images)."""
        return {
            "rotation_sigma": self.rotation_sigma,
            "translation_sigma": self.translation_sigma,
            "estimated": self.estimated,
            "corrections": self.corrections,
            "base_H_tool": self.base_H_tool,
        }


@dataclass(frozen=True)
class RefinedIntrinsics:
    """The camera parameters a calibration refined (``refine_intrinsics=``), in their own units.

    Attributes
    ----------
    names : tuple of str
        The refined parameters (HALCON names; fx, fy, cx, cy, k1, ... for a pinhole camera).
    start, refined, standard_deviations, prior_sigmas : mapping of str to float
        Start and refined values, posterior standard deviations (scaled as the covariance is), and the prior
        sigmas given (only for the parameters that had one).
    """

    names: tuple[str, ...]
    start: Mapping[str, float]
    refined: Mapping[str, float]
    standard_deviations: Mapping[str, float]
    prior_sigmas: Mapping[str, float]

    def __post_init__(self) -> None:
        for name in ("start", "refined", "standard_deviations", "prior_sigmas"):
            object.__setattr__(self, name, ReadOnlyDict({k: float(v) for k, v in getattr(self, name).items()}))

    def as_dict(self) -> dict:
        """The record as the dict ``Result.intrinsics`` held before."""
        return {
            "names": self.names,
            "start": dict(self.start),
            "refined": dict(self.refined),
            "standard_deviations": dict(self.standard_deviations),
            "prior_sigmas": dict(self.prior_sigmas),
        }


@dataclass(frozen=True)
class Result:
    """An immutable calibration result.

    Attributes
    ----------
    setup : {'moving', 'stationary'}
    unknown_names : (str, str)
        (camera pose, plate pose): ``('cam_H_tool', 'base_H_cal')`` for a moving camera, ``('cam_H_base',
        'tool_H_cal')`` for a stationary one.
    poses : mapping of str to (4, 4) float
        The two calibrated unknowns by name, metres. Also as attributes (``result.cam_H_tool``) and as
        :attr:`camera_pose`, :attr:`plate_pose`.
    start : mapping of str to (4, 4) float
        The start values used.
    pose_parameters : mapping of str to (6,) float
        The two poses' parameters in their pose types (``hold_pose_types``, default HALCON type 0): tx, ty, tz
        (metres), then the three angles (degrees; unitless for Rodriguez types). Held parameters are exactly
        their start values.
    history_pixels : tuple of float
        RMS reprojection error in pixels at the start values and after each iteration.
    history_metres : tuple of float
        RMS distance of the transformed plate points from their marks' lines of sight (HALCON's NumErrors),
        metres, same entries.
    iteration_stats : tuple of IterationStats
        One record per history entry (the start values first): cost, both RMS errors, LM damping, accepted.
    iterations : int
    stop_reason : str
    converged : bool
    held : mapping of str to tuple of str
        Which parameters (``'tx'`` ... ``'rz'`` of ``hold_pose_types``) were held, per pose: the caller's and those
        held automatically because the data cannot determine them (``'t_along_axis'``: the translation along a
        single rotation axis that is not a coordinate axis).
    residuals : tuple of (N_i, 2) float
        Per image used (in the order of :attr:`images`) and point, projected minus measured mark, pixels (x, y).
    sight_distances : tuple of (N_i,) float
        Per image used and point, distance from the line of sight, metres.
    covariance : Covariance
        Joint covariance of both poses (tangent space and pose parameters; see :mod:`graphcal.quality`), and of the
        refined camera parameters after them, under the error model :attr:`model`: every component of the error
        budget with its own estimated scale (docs/quality.md, "The error budget").
    error_pose : PoseChainErrors or None
        The pose chain against per-image PnP plate poses (HALCON's 'error_pose'); None for telecentric cameras.
    diagnostics : tuple of Diagnostic
        What the calibration has to say about itself (:mod:`graphcal.diagnostics`): parameters held because they
        are unobservable, outliers, dropped images, ... with a code, a severity and the images concerned.
    point_weights : tuple of (N_i,) float
        Robust weight of each mark (all 1 without robust estimation).
    outlier_points : tuple of (N_i,) int arrays
        Per image used, the marks flagged as outliers (residual above 3.717 sigma).
    outlier_images : tuple of ImageFlag
        Images more than half of whose marks are outliers (a wrong robot pose, a mis-detected plate).
    dropped_images : tuple of int
        Images left out (``drop_outlier_images=True``), indices into the problem given.
    images : tuple of int
        The problem's image indices the result is computed from (all but the dropped ones).
    image_names : tuple of str or None
        The problem's image names (one per image of the problem given, by index), if it had any.
    pose_residuals : mapping of int to (6,) float
        For images with a PoseObservation: Log(inv(measured) chain) as [rot (rad), trans (m)].
    pose_sigmas : (float, float) or None
        Rotation (rad) and translation (m) sigma of the pose observations, given or estimated.
    pose_sigmas_estimated : bool
        True when ``pose_sigmas`` were estimated from the residuals.
    robot_noise : RobotNoise or None
        With noisy robot poses: the sigmas used or estimated, the corrections, the estimated robot poses.
    extensions : mapping
        ``Extension.results`` of each extension, by its name.
    camera : CameraModel
        The camera model the result uses: the problem's, or the refined one (``refine_intrinsics``).
    refined_intrinsics : RefinedIntrinsics or None
        With ``refine_intrinsics``: start and refined values, their standard deviations, the prior sigmas.
    information : (n, n) float
        ``J^T J`` of the whitened residuals over the free parameters of both poses (camera pose first, each in its
        variable's coordinates), at the solution.
    newton_decrement : float
        The cost decrease a full Gauss-Newton step would still predict (about 0 at a minimum).
    motion : MotionAnalysis or None
        What the robot motion allows (general, single-axis, translations only).
    model : str
        The error model of the estimate and its covariance (:data:`graphcal.model_choice.MODELS`): chosen by the
        data (``model='auto'``) or forced.
    error_budget : ErrorBudget or None
        What explains the residuals: pixel noise, a per-image error, wrong intrinsics, each in its units and with
        its share, and the tests that decided (:mod:`graphcal.budget`); None without marks.
    pixel_covariance : Covariance or None
        The covariance from pixel noise alone (the residuals' variance factor, or the declared sigma): what
        graphcal reported before the budget, and what the HALCON quality outputs mean (:meth:`halcon_quality`).
        None: the same as :attr:`covariance`.
    """

    setup: str
    unknown_names: tuple[str, str]
    poses: Mapping[str, np.ndarray]
    start: Mapping[str, np.ndarray]
    pose_parameters: Mapping[str, np.ndarray]
    history_pixels: tuple
    history_metres: tuple
    iteration_stats: tuple[IterationStats, ...]
    iterations: int
    stop_reason: str
    converged: bool
    held: Mapping[str, tuple]
    residuals: tuple
    sight_distances: tuple
    covariance: Covariance
    error_pose: PoseChainErrors | None
    diagnostics: tuple[Diagnostic, ...]
    point_weights: tuple
    outlier_points: tuple
    outlier_images: tuple
    dropped_images: tuple
    images: tuple
    image_names: tuple[str, ...] | None
    pose_residuals: Mapping[int, np.ndarray]
    pose_sigmas: tuple | None
    pose_sigmas_estimated: bool
    robot_noise: RobotNoise | None
    extensions: Mapping
    camera: object
    refined_intrinsics: RefinedIntrinsics | None
    information: np.ndarray
    newton_decrement: float
    motion: MotionAnalysis | None
    model: str = "pixel-noise"
    error_budget: ErrorBudget | None = None
    pixel_covariance: Covariance | None = None

    def __post_init__(self) -> None:
        for name in ("poses", "start", "pose_parameters"):
            copied = {k: _read_only(v) for k, v in getattr(self, name).items()}
            object.__setattr__(self, name, ReadOnlyDict(copied))
        object.__setattr__(self, "held", ReadOnlyDict(dict(self.held)))
        object.__setattr__(self, "pose_residuals", ReadOnlyDict(dict(self.pose_residuals)))
        object.__setattr__(self, "extensions", ReadOnlyDict(dict(self.extensions)))
        object.__setattr__(self, "information", _read_only(self.information))
        object.__setattr__(self, "diagnostics", tuple(self.diagnostics))

    # ------------------------------------------------------------------------------------------ the poses
    @property
    def camera_pose(self) -> np.ndarray:
        """(4, 4) the camera-side unknown: ``cam_H_tool`` (moving camera) or ``cam_H_base`` (stationary)."""
        return self.poses[self.unknown_names[0]]

    @property
    def derived_name(self) -> str:
        """The name of the camera's own pose, the inverse of the camera-side unknown: ``tool_H_cam`` (moving camera)
        or ``base_H_cam`` (stationary)."""
        return "tool_H_cam" if self.setup == "moving" else "base_H_cam"

    @property
    def derived_pose(self) -> np.ndarray:
        """(4, 4) the camera's own pose (:attr:`derived_name`): the camera in the tool or the base frame, metres."""
        return invert(self.camera_pose)

    @property
    def plate_pose(self) -> np.ndarray:
        """(4, 4) the plate-side unknown: ``base_H_cal`` (moving camera) or ``tool_H_cal`` (stationary)."""
        return self.poses[self.unknown_names[1]]

    def _pose(self, name: str) -> np.ndarray:
        if name not in self.poses:
            raise AttributeError(f"a {self.setup}-camera result has {sorted(self.poses)}, not {name!r}")
        return self.poses[name]

    @property
    def cam_H_tool(self) -> np.ndarray:
        """(4, 4) maps tool coordinates into the camera frame (moving camera only)."""
        return self._pose("cam_H_tool")

    @property
    def base_H_cal(self) -> np.ndarray:
        """(4, 4) the plate in the robot base frame (moving camera only)."""
        return self._pose("base_H_cal")

    @property
    def cam_H_base(self) -> np.ndarray:
        """(4, 4) maps base coordinates into the camera frame (stationary camera only)."""
        return self._pose("cam_H_base")

    @property
    def tool_H_cal(self) -> np.ndarray:
        """(4, 4) the plate in the tool frame (stationary camera only)."""
        return self._pose("tool_H_cal")

    # ------------------------------------------------------------------------------------------ summaries
    @property
    def warnings(self) -> tuple[str, ...]:
        """The diagnostics' messages, in the library's words."""
        return tuple(d.message for d in self.diagnostics)

    @property
    def trusted(self) -> bool:
        """True when the optimiser converged and no diagnostic has severity 'error' (the library's verdict; a
        ``graphcal calibrate`` run adds its own findings, such as the input-pose check's, to ``result.json``)."""
        return self.converged and not any(d.severity == "error" for d in self.diagnostics)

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

    def image_name(self, index: int) -> str:
        """How the user knows problem image ``index``: its name, or ``'image <index>'``."""
        return self.image_names[index] if self.image_names is not None else f"image {index}"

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
        [RMS translation, RMS rotation (deg), max translation, max rotation (deg)]. As in HALCON, the standard
        deviations and the covariance are those of pixel noise (:attr:`pixel_covariance`); :attr:`covariance`
        includes the whole error budget.
        """
        pixel = self.pixel_covariance if self.pixel_covariance is not None else self.covariance
        if quality_type == "standard_deviation":
            return pixel.halcon_standard_deviation()
        if quality_type == "covariance":
            return pixel.halcon_covariance()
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
            Points in the camera frame, metres (at most 100 m from the camera: a camera in a robot cell sees
            nothing farther, and millimetres would be a thousand times that).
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
        if pts.shape[-1] != 3 or pts.ndim != 2:
            raise InputError("points_cam", f"must have shape (N, 3) or (3,), got {np.shape(points_cam)}")
        if not np.all(np.isfinite(pts)):
            raise InputError("points_cam", "must be finite, got NaN or inf")
        far = float(np.linalg.norm(pts, axis=1).max())
        if far > _FARTHEST_POINT_M:
            raise InputError("points_cam", f"has a point {far:.4g} m from the camera: the points are in metres "
                             "(millimetres given?)")  # fmt: skip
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

    # ------------------------------------------------------------------------------------------ moved
    @property
    def robot(self) -> dict | None:
        """Deprecated: :attr:`robot_noise` (a :class:`RobotNoise` record); this dict is ``robot_noise.as_dict()``."""
        _warnings.warn("Result.robot is deprecated: use Result.robot_noise", DeprecationWarning, stacklevel=2)
        return None if self.robot_noise is None else self.robot_noise.as_dict()

    @property
    def intrinsics(self) -> dict | None:
        """Deprecated: :attr:`refined_intrinsics` (a :class:`RefinedIntrinsics` record), as a dict."""
        _warnings.warn(
            "Result.intrinsics is deprecated: use Result.refined_intrinsics", DeprecationWarning, stacklevel=2
        )
        return None if self.refined_intrinsics is None else self.refined_intrinsics.as_dict()


def _read_only(a) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out
