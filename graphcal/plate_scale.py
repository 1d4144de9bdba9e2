"""The plate's scale, measured after the fit: a declared plate size (or a robot translation unit) that is off.

A plate whose lengths are all ``s`` times those declared (a printer that scaled the board, a wrong square size)
projects exactly like the declared plate at ``1 / s`` of its distance: each image's own plate pose absorbs ``s``
completely, and a refined focal length or a per-image error absorbs much of what is left. Only the chain sees it:
the plate poses' translations are ``1 / s`` times what the robot's translations (and rotations about the plate's
offset) imply. Equivalently, the robot's translations are ``1 / s`` times too large.

So ``s`` is one extra parameter around the final fit. With the plate points ``p`` scaled to ``exp(e) p``, a
central camera sees image ``i``'s plate pose ``C_i = [R_i, t_i]`` (camera frame) as ``[R_i, exp(-e) t_i]``: for a
small ``e`` the left perturbation ``[0, -e t_i]`` (rotation, translation), and its marks' Jacobian column is
``J_C,i [0, -t_i]``; ``s = exp(e)``. Added to the fit's linearisation (the marks' compressed Jacobians,
whitened) it gives

* the estimate: one Gauss-Newton step from the solution (where the other variables' gradient is zero),
  ``e = (H^-1)_ee sum_i u_i^T N_i d_i`` with ``u_i = [0, -t_i]``, ``N_i`` the image's information about its plate
  pose and ``d_i`` the step its own fit takes from the chain (:class:`graphcal.budget.ImageSystems`);
* its sigma: the chosen model's honest covariance, the budget's sandwich (:func:`graphcal.budget.sandwich`) with
  the scale's column added, so that a per-image error or a refined focal length that trades with the scale
  widens the sigma instead of hiding the bias (the per-image error re-sized with the scale fitted: the budget's
  own estimate holds the scale's misfit);
* what it means: the change of the poses if the scale were corrected, ``-H_thth^-1 h_th,e e`` (the fit with the
  scale held at its estimate, linearised).

The check is a few small matrix products and one (n + 1)-square inverse (n: the free variables, 12 plus the
refined camera parameters). docs/quality.md ('The plate's scale') gives the rule and its simulations.

Units: ``scale`` is dimensionless (true plate lengths = scale x declared ones); the poses' shifts in metres and
radians inside, millimetres in the message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal import _linalg
from graphcal.budget import GROSS_SCREEN_FACTOR
from graphcal.diagnostics import Diagnostic
from graphcal.transforms import _cross

__all__ = [
    "PlateScale",
    "plate_scale",
    "plate_scale_diagnostic",
    "SIGNIFICANCE",
    "MIN_DEVIATION",
    "BIAS_SIGMAS",
    "bias_in_sigmas",
]

#: A scale is named when it is this many of its sigmas from 1 ...
SIGNIFICANCE = 5.0
#: ... and at least this far from 1 (relative): below, the bias it causes is within what the robot's own accuracy
#: and the plate's manufacturing (a printed board: ~0.1 %) leave.
MIN_DEVIATION = 0.003
#: A named scale whose correction moves a pose by more than this many of its sigmas makes the result untrusted.
BIAS_SIGMAS = 2.0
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
    telecentric one: its projection does not scale with depth), no images, images the budget screened as gross
    errors (:data:`graphcal.budget.GROSS_SCREEN_FACTOR`: they are in the fit and pull its scale; their own error
    names them), or a fit whose information with the scale's column added cannot be inverted (the scale then not
    determined by the fit).
    """
    if any(excess >= GROSS_SCREEN_FACTOR for excess in assessment.excess):
        # Images that do not belong to their robot poses (an error of their own) pull the chain, and its scale
        # with them: a trial's swapped pair read as a plate x 3.7 its size, an error sending the user to the plate.
        return None
    systems, pose, params, group = fit.systems, fit.pose, fit.params, fit.pose_group
    n = params.shape[2]
    marks_info, other = fit.marks_information, fit.other_information  # (the fit's, formed once)
    # (Images screened as outliers stay in: the result's poses are the fit of all images, and one Gauss-Newton
    # step needs the other variables' gradient zero, which it is only over all of them.)
    if len(systems.counts) == 0 or not systems.full_rank:
        return None
    # The chain's translations (own = Exp(d) C, to first order in d: t_C = t_own - w x t_own - v; the second order
    # is |w|^2 |t|, below a micrometre).
    t_own = systems.own[:, :3, 3]
    u = np.zeros((len(t_own), 6))
    u[:, 3:] = _cross(systems.d[:, :3], t_own) + systems.d[:, 3:] - t_own  # d C_i / d e: the plate at exp(-e)
    column = (pose @ u[:, :, None])[:, :, 0]  # (M, R): the marks' column of the scale
    rot_var, trans_var = assessment.rot_var, assessment.trans_var
    cross = None  # (M, 6, n + 1): J_C^T J_theta per image, the scale last (for the per-image error's levers)
    if assessment.has_per_image:
        cross = pose.transpose(0, 2, 1) @ np.concatenate([params, column[:, :, None]], axis=2)
        # The per-image error estimated with the scale fitted: the budget's own took the scale's misfit for a
        # per-image error, which would grow the sigma with the bias (z stuck near 5 whatever the scale).
        rot_var, trans_var = _per_image_with_scale(systems, cross[:, :, :n], u, assessment.pixel_var, rot_var,
                                                   trans_var)  # fmt: skip
    # The budget's sandwich (graphcal.budget.sandwich) with the scale's column added.
    g = np.empty((n + 1, n + 1))
    g[:n, :n] = marks_info
    g[:n, n] = g[n, :n] = params.reshape(-1, n).T @ column.reshape(-1)
    g[n, n] = float(np.sum(column * column))
    h = g.copy()
    h[:n, :n] += other
    meat = assessment.pixel_var * g
    meat[:n, :n] += other
    if cross is not None and (rot_var > 0 or trans_var > 0):
        lever = systems.robot_map.transpose(0, 2, 1) @ cross
        labels = np.unique(group, return_inverse=True)[1].reshape(-1)
        if labels.max() + 1 < len(labels):  # images that repeat a robot pose: one draw of its error
            grouped = np.zeros((int(labels.max()) + 1,) + lever.shape[1:])
            np.add.at(grouped, labels, lever)
            lever = grouped
        lever = lever * np.sqrt(np.array([rot_var] * 3 + [trans_var] * 3))[:, None]
        meat += _gram(lever.reshape(-1, n + 1))
    try:
        inverse = _linalg.inv(h)
    except np.linalg.LinAlgError:
        return None
    pull = float(np.sum(u * (systems.N @ systems.d[:, :, None])[:, :, 0]))  # -J_e^T r at the solution
    e = float(inverse[n, n]) * pull  # the log of the scale: translations x exp(-e), symmetric in s and 1 / s
    sigma = math.sqrt(max(float(inverse[n] @ meat @ inverse[:, n]), 0.0))
    # The fit with the scale held at its estimate: the other variables move by -H^-1 h_e e (linearised).
    shift = -_linalg.solve(h[:n, :n], h[:n, n]) * e
    tangent = fit.tangent_map[:12] @ shift
    scale = math.exp(e)
    return PlateScale(scale, sigma * scale, tangent[:6], tangent[6:12])


def _gram(a: np.ndarray) -> np.ndarray:
    return a.T @ a


def _per_image_with_scale(systems, cross: np.ndarray, u: np.ndarray, pixel_var: float, rot_var: float,
                          trans_var: float) -> tuple[float, float]:  # fmt: skip
    """The per-image error's variances with the scale fitted too: the budget's shape (its rotation / translation
    ratio), sized by the moment of the residual discrepancies as :func:`graphcal.budget.estimate_per_image` sizes
    it (observed minus the pixel noise's share, over a unit size's share).

    The discrepancies ``d_i`` are fitted on every variable's effect on the image's own plate pose: ``N_i^-1
    cross_i`` (``cross_i = J_C^T J_theta``: for X and Z that is the chain's ``T_i``; for refined camera parameters
    the own fit's move when they change, which ``T_i`` lacks) and the scale's ``u_i`` (M, 6).
    """
    n_info = systems.N
    n_chain = systems.T.shape[2]
    moves = [systems.T]  # (X's and Z's: the chain's map; the camera's: the own fit's move, solved for)
    if cross.shape[2] > n_chain:
        moves.append(_linalg.solve_matrices(n_info, cross[:, :, n_chain:]))
    t = np.concatenate(moves + [u[:, :, None]], axis=2)
    k = t.shape[2]
    nt = n_info @ t
    w, vec = _linalg.eigh((t.transpose(0, 2, 1) @ nt).sum(axis=0))
    kept = w > 1e-12 * w[-1]  # (a pseudo-inverse: camera parameters the plate poses hardly see)
    inverse = (vec[:, kept] / w[kept]) @ vec[:, kept].T
    delta = inverse @ (nt.reshape(-1, k).T @ systems.d.reshape(-1))
    residual = systems.d - t @ delta
    observed = float(np.sum(residual * (n_info @ residual[:, :, None])[:, :, 0]))
    # E[r' N r] when the discrepancies have covariance V: sum tr(N_i V_i) - tr(inverse sum T_i' N_i V_i N_i T_i);
    # for the pixel noise's V_i = pixel_var N_i^-1 that is pixel_var (6 M - rank).
    noise = pixel_var * (6 * len(t) - int(kept.sum()))
    m = systems.robot_map
    root = np.sqrt(np.array([rot_var] * 3 + [trans_var] * 3))
    lever = (m.transpose(0, 2, 1) @ nt) * root[:, None]  # (M, 6, k): V_i = m D m^T, so T' N V N T = lever' lever
    flat = lever.reshape(-1, k)
    unit = float(np.sum((m * (n_info @ m)).sum(axis=1) * root**2)) - float(np.sum(inverse * (flat.T @ flat)))
    size = max(observed - noise, 0.0) / unit if unit > 0 else 0.0
    return rot_var * size, trans_var * size


def bias_in_sigmas(found: PlateScale, tangent: np.ndarray) -> dict:
    """The poses' shifts under the corrected scale in their own sigmas (square root of the trace of the result's
    covariance block, ``tangent`` (12 + k, 12 + k)): {'plate_rotation', 'plate_translation', 'camera_rotation',
    'camera_translation'} (each the shift's norm over that sigma; inf for a held part that moves)."""
    out = {}
    for pose, shift, start in (("plate", found.plate_shift, 0), ("camera", found.camera_shift, 6)):
        for part, first in (("rotation", 0), ("translation", 3)):
            k = start + first
            sigma = math.sqrt(max(float(np.trace(tangent[k : k + 3, k : k + 3])), 0.0))
            size = float(np.linalg.norm(shift[first : first + 3]))
            out[f"{pose}_{part}"] = size / sigma if sigma > 0 else (math.inf if size > 1e-12 else 0.0)
    return out


def plate_scale_diagnostic(found: PlateScale | None, names: tuple[str, str], tangent: np.ndarray) -> list:
    """The 'plate-scale' diagnostic when the rule names the scale; an 'info' note when the motions do not
    determine it; nothing otherwise. ``names``: the camera pose's and the plate pose's names (``Result.unknown_names``);
    ``tangent``: the result's covariance of the poses' tangents (12 + k, 12 + k), for their sigmas.

    Severity 'error' when correcting the scale moves a pose by more than :data:`BIAS_SIGMAS` of its sigma (the
    result is biased beyond its error bars: not to be trusted); 'warning' when the bias stays within them.
    """
    if found is None:
        return []
    percent, sigma_percent = 100.0 * (found.scale - 1.0), 100.0 * found.sigma
    if found.significant:
        camera_mm = 1000.0 * float(np.linalg.norm(found.camera_shift[3:]))
        plate_mm = 1000.0 * float(np.linalg.norm(found.plate_shift[3:]))
        sigmas = [1000.0 * math.sqrt(max(float(np.trace(tangent[k : k + 3, k : k + 3])), 0.0)) for k in (9, 3)]
        bias = max(bias_in_sigmas(found, tangent).values())
        larger = "larger" if found.scale > 1 else "smaller"
        # a factor of 2 or more reads as a factor ("3.7 times"), not as a percentage ("2.7e+02 %")
        if 0.5 < found.scale < 2:
            off = "{abs_percent:.2g} % " + larger + " than declared"
        else:
            off = "{scale:.2g} times as large as declared (not a few percent off: another plate, or another unit?)"
        beyond = bias > BIAS_SIGMAS
        verdict = (
            "{bias:.2g} sigma for the largest: the result should not be trusted until the scale is fixed"
            if beyond
            else "{bias:.2g} sigma for the largest, within their error bars"
        )
        return [
            Diagnostic(
                "plate-scale",
                "error" if beyond else "warning",
                "The chain through the robot poses measures the plate x {scale:.4f} of its declared size (+- "
                "{sigma_percent:.2g} %, {z:.3g} sigma from 1): the plate is "
                + off
                + ", or the robot's translations are x {robot:.4f} of their true size. Check the "
                "plate's declared size (square size / the target file) or the robot's translation unit/scale. With "
                "the scale corrected, {camera} would move by about {camera_mm:.3g} mm (its sigma {camera_sigma_mm:.3g} "
                "mm) and {plate} by {plate_mm:.3g} mm (its sigma {plate_sigma_mm:.3g} mm): " + verdict + ".",
                parameters={
                    "scale": found.scale,
                    "sigma": found.sigma,
                    "sigma_percent": sigma_percent,
                    "z": found.z,
                    "percent": percent,
                    "abs_percent": abs(percent),
                    "robot": 1.0 / found.scale,
                    "camera": names[0],
                    "camera_mm": camera_mm,
                    "plate": names[1],
                    "plate_mm": plate_mm,
                    "camera_sigma_mm": sigmas[0],
                    "plate_sigma_mm": sigmas[1],
                    "bias": bias,
                },
            )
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
