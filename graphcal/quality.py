"""How good a calibration is: covariance records, HALCON-style quality outputs, residual statistics.

The pixel-noise covariance is the inverse of the information matrix ``J^T J`` of the whitened reprojection
residuals at the solution (what gtsam's Marginals computes; gtsam-notes 3c matched it to Monte Carlo within 10 %),
scaled either by the pixel sigma the caller declared (then the residuals are already in sigmas: factor 1) or by the
a-posteriori variance factor ``s0^2 = sum(r^2) / (m - n)`` (m scalar residuals, n free parameters) when none was
declared. The covariance under an error budget (pixel noise and a per-image error, each with its own scale) is
computed in :mod:`graphcal.budget`; both end up in a :class:`Covariance` record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal import _linalg
from graphcal.engine.unknowns import PARAMETER_NAMES
from graphcal.errors import InputError
from graphcal.pose import tangent_params_jacobian

__all__ = [
    "Covariance",
    "joint_covariance",
    "pixel_noise_covariance",
    "covariance_of_variables",
    "output_maps",
    "pose_chain_errors",
    "PoseChainErrors",
    "image_summary",
]


@dataclass(frozen=True)
class Covariance:
    """Joint covariance of the two unknown poses, plate pose first (HALCON's order: base..., then cam...), and of
    the camera parameters refined with them (after the 12 pose parameters, which keep their order).

    Attributes
    ----------
    names : (str, str)
        (plate pose, camera pose): ``('base_H_cal', 'cam_H_tool')`` or ``('tool_H_cal', 'cam_H_base')``.
    tangent : (12 + k, 12 + k) float
        In gtsam's right-perturbation tangent of each pose, ``[rot (3), trans (3)]`` per pose, plate first;
        radians and the length unit (translation in the pose's own, body, frame); then the k refined camera
        parameters in their units.
    parameters : (12 + k, 12 + k) float
        In the parameters of each pose's representation (HALCON pose type ``pose_types``): ``tx, ty, tz`` (length
        unit), ``rx, ry, rz`` (degrees; unitless for Rodriguez types), plate first; then the k camera parameters.
        Held parameters have zero rows.
    parameter_names : tuple of 12 + k str
        ``'base_H_cal.tx'`` ..., ``'intrinsics.fx'`` ...; the poses' HALCON keywords in :attr:`halcon_names`.
    pose_types : (int, int)
        HALCON type codes of the plate and camera pose parameters.
    scale : {'declared', 'a-posteriori', 'floor', 'error-budget', 'time-correlated'}
        'declared': residuals scaled by the pixel sigma (pose pairs alone: the pose sigmas) the caller declared;
        'a-posteriori': by the estimated
        variance factor; 'floor': the marks weighted by the images' own fits' floor (beside measurements with
        absolute sigmas); 'error-budget': each component of the error budget with its own estimated scale
        (:mod:`graphcal.budget`); 'time-correlated': stream data, a sandwich over the samples in time order (their
        correlation fitted as white noise plus AR(1)) with the time offset's uncertainty
        (:mod:`graphcal.streams.uncertainty`).
    variance_factor : float
        s0^2 = sum of squared residuals (in declared sigmas) / degrees of freedom; 1 is a model that fits its
        declared noise.
    pixel_sigma : float
        The pixel noise the covariance assumes: the declared one, or sqrt(variance_factor) x the nominal one, or
        the budget's.
    components : tuple of str
        The errors it includes: ``'pixels'``, and ``'per_image'`` (a per-image pose error), ``'intrinsics'``
        (the refined camera parameters' uncertainty), ``'robot'`` (robot poses as noisy variables); stream data:
        ``('pose_noise', 'time_correlation', 'time_offset')``.
    """

    names: tuple
    tangent: np.ndarray
    parameters: np.ndarray
    parameter_names: tuple
    pose_types: tuple
    scale: str
    variance_factor: float
    pixel_sigma: float
    components: tuple = ("pixels",)

    @property
    def size(self) -> int:
        """12 + the number of refined camera parameters."""
        return len(self.parameter_names)

    @property
    def halcon_names(self) -> tuple:
        """The operator's keywords in this order: baseTx ... baseRg, camTx ... camRg."""
        suffix = ("Tx", "Ty", "Tz", "Ra", "Rb", "Rg")
        return tuple(f"base{s}" for s in suffix) + tuple(f"cam{s}" for s in suffix)

    @property
    def standard_deviations(self) -> np.ndarray:
        """(12 + k,) standard deviations of :attr:`parameters` (length unit and degrees; camera parameters' units)."""
        return np.sqrt(np.clip(np.diag(self.parameters), 0.0, None))

    @property
    def tangent_standard_deviations(self) -> np.ndarray:
        """(12 + k,) standard deviations of :attr:`tangent` (radians and the length unit; camera parameters' units)."""
        return np.sqrt(np.clip(np.diag(self.tangent), 0.0, None))

    @property
    def correlations(self) -> np.ndarray:
        """(12 + k, 12 + k) correlation matrix of :attr:`parameters`; 0 in rows and columns of held parameters."""
        sd = self.standard_deviations
        with np.errstate(divide="ignore", invalid="ignore"):
            corr = self.parameters / np.outer(sd, sd)
        corr[~np.isfinite(corr)] = 0.0
        np.fill_diagonal(corr, np.where(sd > 0, 1.0, 0.0))
        return corr

    def strongest_correlations(self, count: int = 5) -> list[tuple[str, str, float]]:
        """The ``count`` largest off-diagonal correlations as (name, name, value), strongest first."""
        corr = self.correlations
        pairs = [(abs(corr[i, j]), i, j) for i in range(self.size) for j in range(i + 1, self.size)]
        pairs.sort(reverse=True)
        return [(self.parameter_names[i], self.parameter_names[j], float(corr[i, j])) for _, i, j in pairs[:count]]

    def halcon_standard_deviation(self) -> list[float]:
        """HALCON's 'standard_deviation': 12 values, baseTx ... camRg (length unit and degrees)."""
        return [float(v) for v in self.standard_deviations[:12]]

    def halcon_covariance(self) -> list[float]:
        """HALCON's 'covariance': 144 values, row-major, baseTx ... camRg."""
        return [float(v) for v in self.parameters[:12, :12].ravel()]


def joint_covariance(
    solution, pixel_sigma: float | None, robust_sigma: float | None = None, nominal_sigma: float = 1.0
) -> Covariance:
    """The pixel-noise :class:`Covariance` of a :class:`graphcal.engine.Solution` (the inverse information).

    Parameters
    ----------
    solution : Solution
        Holds the two unknowns; its information matrix is over the free variables (X first, then Z).
    pixel_sigma : float or None
        The declared pixel noise the solution's residuals were divided by, or None for the a-posteriori factor
        (the solution was then computed with a nominal sigma of 1 px).
    robust_sigma : float, optional
        With robust estimation and no declared sigma: the robust scale estimate (pixels), used instead of the
        weighted residuals' variance factor, which the down-weighted outliers inflate.
    nominal_sigma : float
        The pixel sigma the marks' residuals were divided by in the solve (the declared one, or 1 px).
    """
    n = solution.information.shape[0]
    return pixel_noise_covariance(solution, _linalg.inv(solution.information) if n else np.zeros((0, 0)),
                                  pixel_sigma, robust_sigma, nominal_sigma)  # fmt: skip


def pixel_noise_covariance(
    solution,
    cov_vars: np.ndarray,
    pixel_sigma: float | None,
    robust_sigma: float | None = None,
    nominal_sigma: float = 1.0,
    extra: tuple = (),
) -> Covariance:
    """:func:`joint_covariance` from the inverse information ``cov_vars`` over the free variables (and ``extra``).

    ``extra`` names the variables after X and Z and their scales: ``((name, scale), ...)``, the parameter being
    ``scale`` times the variable (refined intrinsics).
    """
    n = cov_vars.shape[0]
    dof = solution.num_residuals - n
    if dof <= 0:
        raise InputError("observations", f"{solution.num_residuals} residuals cannot determine {n} parameters")
    variance_factor = solution.cost / dof
    if pixel_sigma is None and robust_sigma is not None:
        factor = (robust_sigma / nominal_sigma) ** 2
        scale, sigma = "a-posteriori", float(robust_sigma)
    elif pixel_sigma is None:
        scale, factor, sigma = "a-posteriori", variance_factor, math.sqrt(variance_factor) * nominal_sigma
    else:
        scale, factor, sigma = "declared", 1.0, float(pixel_sigma)
    return covariance_of_variables(
        solution.unknowns, (solution.x_value, solution.z_value), factor * cov_vars, scale, variance_factor, sigma,
        extra=extra,
    )  # fmt: skip


def output_maps(unknowns, values, extra_scales: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
    """The linear maps from the free variables (X block, Z block, then extras) to a :class:`Covariance`'s outputs
    (plate block, camera block, then extras): (tangent map, parameter map), each (12 + k, n + k).

    ``extra_scales``: per extra variable, the parameter per unit of the variable. The maps are read-only: the
    last ones are handed out again for the same unknowns at the same values (the budget, the covariance and the
    result's record all ask for those of one solution).
    """
    last = _LAST_MAPS[0]  # (one read, one write: threads see a whole entry or none)
    if last is not None and _same_point(last[0], unknowns, values, extra_scales):
        return last[1]
    maps = _output_maps(unknowns, values, extra_scales)
    for m in maps:
        m.flags.writeable = False
    # (Array values are copied into the key: an array changed in place afterwards must not match.)
    kept = tuple(np.array(v, copy=True) if isinstance(v, np.ndarray) else v for v in values)
    _LAST_MAPS[0] = ((tuple(unknowns), kept, tuple(extra_scales)), maps)
    return maps


# The last output maps and what they were computed for (:func:`output_maps`): [(key, maps)] or [None].
_LAST_MAPS: list = [None]


def _same_point(key: tuple, unknowns, values, extra_scales) -> bool:
    """Whether ``key`` (unknowns, values, scales) is the same unknowns (identity) at equal values, equal scales."""
    old_unknowns, old_values, old_scales = key
    x, z = unknowns
    if old_unknowns[0] is not x or old_unknowns[1] is not z:
        return False
    for a, b in zip(old_values, values):
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            if isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b):
                continue
            return False
        if a is not b:  # (other values, gtsam's poses, are not changed in place)
            return False
    return tuple(old_scales) == tuple(extra_scales)


# A free Pose3 variable's tangent Jacobian (PoseUnknown.tangent_jacobian's identity).
_I6 = np.eye(6)


def _output_maps(unknowns, values, extra_scales: tuple) -> tuple[np.ndarray, np.ndarray]:
    x, z = unknowns
    dims = [u.dim if u.kind != "constant" else 0 for u in (x, z)]
    n, k = sum(dims), len(extra_scales)
    tangent_map = np.zeros((12 + k, n + k))
    param_map = np.zeros((12 + k, n + k))
    offsets = {"x": 0, "z": dims[0]}
    for unknown, value, rows, key in ((z, values[1], slice(0, 6), "z"), (x, values[0], slice(6, 12), "x")):
        if unknown.kind == "constant":
            continue
        cols = slice(offsets[key], offsets[key] + unknown.dim)
        written = None
        if unknown.kind == "pose3":  # (the tangent is the variable; the parameters' map written out where it can be)
            tangent_map[rows, cols] = _I6
            written = tangent_params_jacobian(unknown.params(value), unknown.pose_type)
        else:
            tangent_map[rows, cols] = unknown.tangent_jacobian(value)
        param_map[rows, cols] = unknown.params_jacobian(value) if written is None else written
    for j, s in enumerate(extra_scales):
        tangent_map[12 + j, n + j] = param_map[12 + j, n + j] = s
    return tangent_map, param_map


# The variables' order (X's tangent, then Z's) to the covariance's (plate pose Z, then camera pose X).
_PLATE_FIRST = np.r_[6:12, 0:6]
# The parameter names of both setups' pose pairs (plate pose, camera pose): written once.
_PARAMETER_NAMES = {
    (z, x): tuple(f"{name}.{p}" for name in (z, x) for p in PARAMETER_NAMES)
    for x, z in (("cam_H_tool", "base_H_cal"), ("cam_H_base", "tool_H_cal"))
}


def covariance_of_variables(
    unknowns,
    values,
    cov_vars: np.ndarray,
    scale: str,
    variance_factor: float,
    pixel_sigma: float,
    extra: tuple = (),
    components: tuple = ("pixels",),
) -> Covariance:
    """The :class:`Covariance` record of a covariance over the free variables (X block, Z block, then ``extra``).

    Parameters
    ----------
    unknowns : (Unknown, Unknown)
        X and Z as solved.
    values : (value, value)
        Their values at the solution.
    cov_vars : (n + k, n + k) float
        Covariance of the free variables (X's, then Z's, then the ``k`` extra ones).
    extra : sequence of (str, float)
        The extra variables' names and scales (parameter = scale x variable).
    scale, variance_factor, pixel_sigma, components
        As the record's attributes.
    """
    x, z = unknowns
    tangent_map, param_map = output_maps(unknowns, values, tuple(s for _, s in extra))
    if cov_vars.shape != (tangent_map.shape[1],) * 2:
        raise ValueError(f"cov_vars must be {(tangent_map.shape[1],) * 2}, got {cov_vars.shape}")
    names = (z.name, x.name)
    pose_names = _PARAMETER_NAMES.get(names) or tuple(f"{name}.{p}" for name in names for p in PARAMETER_NAMES)
    if tangent_map.shape == (12, 12) and x.kind == "pose3" and z.kind == "pose3":
        # Free Pose3 variables: the tangent map only reorders them (plate first), so the product is the
        # reordered covariance (a product with ones and zeros adds exact zeros to each entry).
        tangent = cov_vars[_PLATE_FIRST][:, _PLATE_FIRST]
    else:
        tangent = tangent_map @ cov_vars @ tangent_map.T
    return Covariance(
        names=names,
        tangent=tangent,
        parameters=param_map @ cov_vars @ param_map.T,
        parameter_names=pose_names + tuple(f"intrinsics.{e}" for e, _ in extra),
        pose_types=(z.pose_type.code, x.pose_type.code),
        scale=scale,
        variance_factor=float(variance_factor),
        pixel_sigma=float(pixel_sigma),
        components=tuple(components),
    )


@dataclass(frozen=True)
class PoseChainErrors:
    """Residuals of the pose chain against per-image plate poses (HALCON's 'error_pose').

    Per image, the plate pose measured from its own marks (PnP) is compared with the chain ``X A_i Z``:
    translation = distance between the two plate origins in the camera frame (length unit), rotation = angle
    of ``inv(P_i) C_i`` (degrees).
    """

    translation: np.ndarray  # (M,)
    rotation_deg: np.ndarray  # (M,)

    @property
    def rms_translation(self) -> float:
        """RMS plate-origin distance between chain and measured pose, the poses' length unit."""
        return float(np.sqrt(np.mean(self.translation**2)))

    @property
    def rms_rotation_deg(self) -> float:
        """RMS rotation angle between chain and measured pose, degrees."""
        return float(np.sqrt(np.mean(self.rotation_deg**2)))

    @property
    def max_translation(self) -> float:
        """Largest plate-origin distance, the poses' length unit."""
        return float(self.translation.max())

    @property
    def max_rotation_deg(self) -> float:
        """Largest rotation angle, degrees."""
        return float(self.rotation_deg.max())

    def halcon_error_pose(self) -> list[float]:
        """[RMS translation, RMS rotation (deg), max translation, max rotation (deg)] as HALCON's Errors."""
        return [self.rms_translation, self.rms_rotation_deg, self.max_translation, self.max_rotation_deg]


def pose_chain_errors(chain_poses: np.ndarray, plate_poses: np.ndarray) -> PoseChainErrors:
    """Compare (M, 4, 4) chain poses ``X A_i Z`` with (M, 4, 4) measured plate poses ``cam_H_cal_i``."""
    step = chain_poses[:, :3, 3] - plate_poses[:, :3, 3]
    trans = np.sqrt(np.add.reduce(step * step, axis=1))  # (np.linalg.norm's steps along an axis, without it)
    # (the poses are the solve's and PnP's: rotations already, not checked again.) transforms.angle_between's
    # arithmetic: D_i = C_i^T P_i for all images in one product (each image's the 3 x 3 product it was), then its
    # formula on D's entries as Python floats (their ** is libm's pow, as on numpy's scalars; an array's is not).
    d = np.matmul(chain_poses[:, :3, :3].transpose(0, 2, 1), plate_poses[:, :3, :3]).reshape(-1, 9).tolist()
    rot = np.array([math.degrees(_angle_of(e)) for e in d])  # (math.degrees: np.degrees' product by 180 / pi)
    return PoseChainErrors(trans, rot)


def _angle_of(e: list) -> float:
    """transforms.angle_between's angle (rad) of the rotation whose 9 entries (row-major) are ``e``."""
    s = 0.5 * math.sqrt((e[7] - e[5]) ** 2 + (e[2] - e[6]) ** 2 + (e[3] - e[1]) ** 2)
    c = 0.5 * (e[0] + e[4] + e[8] - 1.0)
    return math.atan2(s, c)


def image_summary(residuals, sight_distances, weights=None) -> list[dict]:
    """One row per image: points, RMS and max pixel residual, RMS line-of-sight distance, down-weighted points.

    Parameters
    ----------
    residuals : sequence of (N_i, 2) float
        Pixel residuals per image.
    sight_distances : sequence of (N_i,) float
        Line-of-sight distances per image (length unit).
    weights : sequence of (N_i,) float, optional
        Robust weights per point (1 = full weight).
    """
    rows = []
    for i, (r, d) in enumerate(zip(residuals, sight_distances)):
        norm = np.sqrt(np.sum(r**2, axis=1))
        row = {
            "image": i,
            "points": int(len(r)),
            "rms_px": float(np.sqrt(np.mean(norm**2))),
            "max_px": float(norm.max()),
            "rms_sight": float(np.sqrt(np.mean(d**2))),
        }
        if weights is not None:
            row["downweighted"] = int(np.sum(weights[i] < 0.5))
        rows.append(row)
    return rows
