"""The plate's scale, measured after the fit: a declared plate size (or a robot translation unit) that is off.

A plate whose lengths are all ``s`` times those declared (a printer that scaled the board, a wrong square size)
projects exactly like the declared plate at ``1 / s`` of its distance: each image's own plate pose absorbs ``s``
completely, and a refined focal length or a per-image error absorbs much of what is left. Only the chain sees it:
the plate poses' translations are ``1 / s`` times what the robot's translations (and rotations about the plate's
offset) imply. Equivalently, the robot's translations are ``1 / s`` times too large.

So ``s`` is one extra parameter around the final fit. With the plate points ``p`` scaled to ``exp(e) p``, a
central camera sees image ``i``'s plate pose ``C_i = [R_i, t_i]`` (camera frame) as ``[R_i, exp(-e) t_i]``: for a
small ``e`` the left perturbation ``[0, -e t_i]`` (rotation, translation), and its marks' Jacobian column is
``J_C,i [0, -t_i]``; ``s = exp(e)``. Added to the fit's
linearisation (the marks' compressed Jacobians, whitened) it gives

* the estimate: one Gauss-Newton step from the solution (where the other variables' gradient is zero),
  ``e = (H^-1)_ee sum_i u_i^T N_i d_i`` with ``u_i = [0, -t_i]``, ``N_i`` the image's information about its plate
  pose and ``d_i`` the step its own fit takes from the chain (:class:`graphcal.budget.ImageSystems`);
* its sigma: the chosen model's honest covariance, the budget's sandwich (:func:`graphcal.budget.sandwich`) with
  the scale's column added, so that a per-image error or a refined focal length that trades with the scale
  widens the sigma instead of hiding the bias;
* what it means: the change of the poses if the scale were corrected, ``-H_thth^-1 h_th,e e`` (the fit with the
  scale held at its estimate, linearised).

The check is a few small matrix products and one (n + 1)-square inverse (n: the free variables, 12 plus the
refined camera parameters). docs/quality.md ('The plate's scale') gives the rule and its simulations.

Units: ``scale`` is dimensionless (true plate lengths = scale x declared ones); the poses' shifts in metres and
radians inside, millimetres and degrees in the message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal.budget import sandwich
from graphcal.diagnostics import Diagnostic
from graphcal.transforms import exp_se3

__all__ = ["PlateScale", "plate_scale", "plate_scale_diagnostic", "SIGNIFICANCE", "MIN_DEVIATION"]

#: A scale is named when it is this many of its sigmas from 1 ...
SIGNIFICANCE = 5.0
#: ... and at least this far from 1 (relative): below, the bias it causes is within what the robot's own accuracy
#: and the plate's manufacturing (a printed board: ~0.1 %) leave.
MIN_DEVIATION = 0.003
#: A sigma above this (relative) means the motions do not determine the scale: said as an 'info' note.
UNDETERMINED_SIGMA = 0.02


@dataclass(frozen=True)
class PlateScale:
    """The plate's scale measured around a fit.

    Attributes
    ----------
    scale : float
        True plate lengths over the declared ones (1: as declared); equivalently the robot's true translations
        are ``1 / scale`` times those given.
    sigma : float
        Its standard deviation under the chosen model's budget (dimensionless).
    plate_shift, camera_shift : (6,) float
        The change of the plate pose and of the camera pose (their tangents, ``[rot (rad), trans (m)]``, as in
        :attr:`graphcal.quality.Covariance.tangent`) if the scale were corrected to ``scale``.
    """

    scale: float
    sigma: float
    plate_shift: np.ndarray
    camera_shift: np.ndarray

    @property
    def z(self) -> float:
        """Its distance from 1 in sigmas."""
        return abs(self.scale - 1.0) / self.sigma if self.sigma > 0 else math.inf

    @property
    def significant(self) -> bool:
        """Whether the rule names it (:data:`SIGNIFICANCE` sigmas and :data:`MIN_DEVIATION` from 1)."""
        return self.z > SIGNIFICANCE and abs(self.scale - 1.0) > MIN_DEVIATION


def plate_scale(fit, assessment) -> PlateScale | None:
    """The plate's scale around a chain fit of marks, under its budget.

    Parameters
    ----------
    fit : graphcal.model_choice.MarksFit
        The chosen model's fit, linearised at its solution (whitened).
    assessment : graphcal.model_choice.Assessment
        Its budget: the pixel variance and the per-image error's variances.

    Returns None where the check does not apply: a camera whose images do not determine their plate poses (a
    telecentric one: its projection does not scale with depth), or no images.
    """
    systems, pose, params, group = fit.systems, fit.pose, fit.params, fit.pose_group
    n = params.shape[2]
    other = np.zeros((n + 1, n + 1))
    other[:n, :n] = fit.information - fit.marks_information
    if assessment.screened:  # images screened as outliers: their pull is not the plate's
        keep = np.ones(len(systems.counts), dtype=bool)
        keep[list(assessment.screened)] = False
        systems, pose, params, group = systems.subset(keep), pose[keep], params[keep], group[keep]
    if len(systems.counts) == 0 or not systems.full_rank:
        return None
    chain = exp_se3(-systems.d) @ systems.own  # own = Exp(d) C
    u = np.zeros((len(chain), 6))
    u[:, 3:] = -chain[:, :3, 3]  # d C_i / d e (camera frame, left): the plate at exp(-e) of its distance
    column = np.einsum("mrk,mk->mr", pose, u)[:, :, None]
    h, meat = sandwich(pose, np.concatenate([params, column], axis=2), systems.robot_map, assessment.rot_var,
                       assessment.trans_var, assessment.pixel_var, other, _relabel(group))  # fmt: skip
    try:
        inverse = np.linalg.inv(h)
    except np.linalg.LinAlgError:
        return None
    pull = float(np.einsum("mi,mij,mj->", u, systems.N, systems.d))  # -J_e^T r at the solution
    e = float(inverse[n, n]) * pull  # the log of the scale: translations x exp(-e), symmetric in s and 1 / s
    cov = inverse @ meat @ inverse
    sigma = math.sqrt(max(float(cov[n, n]), 0.0))
    # The fit with the scale held at its estimate: the other variables move by -H^-1 h_e e (linearised).
    shift = -np.linalg.solve(h[:n, :n], h[:n, n]) * e
    tangent = fit.tangent_map[:12] @ shift
    scale = math.exp(e)
    return PlateScale(scale, sigma * scale, tangent[:6], tangent[6:12])


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0, 1, ... (a subset's)."""
    return np.unique(labels, return_inverse=True)[1].astype(int).reshape(-1)


def plate_scale_diagnostic(found: PlateScale | None, names: tuple[str, str], tangent: np.ndarray,
                           severity: str = "error") -> list:  # fmt: skip
    """The 'plate-scale' diagnostic when the rule names the scale; an 'info' note when the motions do not
    determine it; nothing otherwise. ``names``: the camera pose's and the plate pose's names (``Result.unknown_names``);
    ``tangent``: the result's covariance of the poses' tangents (12 + k, 12 + k), for their sigmas."""
    if found is None:
        return []
    percent, sigma_percent = 100.0 * (found.scale - 1.0), 100.0 * found.sigma
    if found.significant:
        camera_mm = 1000.0 * float(np.linalg.norm(found.camera_shift[3:]))
        plate_mm = 1000.0 * float(np.linalg.norm(found.plate_shift[3:]))
        sigmas = [1000.0 * math.sqrt(max(float(np.trace(tangent[k : k + 3, k : k + 3])), 0.0)) for k in (9, 3)]
        larger = "larger" if found.scale > 1 else "smaller"
        return [
            Diagnostic(
                "plate-scale",
                severity,
                "The chain through the robot poses measures the plate x {scale:.4f} +- {sigma:.4f} of its declared "
                "size ({z:.3g} sigma from 1): the plate is {abs_percent:.2g} % " + larger + " than declared, or the "
                "robot's translations are x {robot:.4f} of their true size. Check the plate's declared size (square "
                "size / the target file) or the robot's translation unit/scale. The poses carry the bias: with the "
                "scale corrected, {camera} moves by about {camera_mm:.3g} mm (its sigma {camera_sigma_mm:.3g} mm) "
                "and {plate} by {plate_mm:.3g} mm (its sigma {plate_sigma_mm:.3g} mm).",
                parameters={"scale": found.scale, "sigma": found.sigma, "z": found.z, "percent": percent,
                            "abs_percent": abs(percent), "robot": 1.0 / found.scale, "camera": names[0],
                            "camera_mm": camera_mm, "plate": names[1], "plate_mm": plate_mm,
                            "camera_sigma_mm": sigmas[0], "plate_sigma_mm": sigmas[1]},
            )  # fmt: skip
        ]
    if found.sigma > UNDETERMINED_SIGMA:
        return [
            Diagnostic(
                "plate-scale-undetermined",
                "info",
                "The motions determine the plate's scale only to +- {sigma_percent:.2g} % (with this model's "
                "per-image error and camera freedom): a declared plate size that is off by less would not show.",
                parameters={"scale": found.scale, "sigma": found.sigma, "sigma_percent": sigma_percent},
            )
        ]
    return []
