"""What the error model's per-image test cannot see, and what it would do to the sigmas.

When the F test of :mod:`graphcal.budget` finds no per-image error (robot accuracy, timing, a plate that moved),
the sigmas are those of pixel noise alone. That is right when the test could have seen such an error; with few
images it cannot: three images leave it 6 degrees of freedom, and an error several times the pixel noise passes
unseen. A trial with three of a real eye-to-hand set's eight images (docs/quality.md): "pixel noise explains the
residuals", the rotation 2.26 deg from the eight-image result against a sigma of 0.70 deg.

So graphcal states the per-image error the test finds half the time (its 50 % power point) and the sigmas the
calibration would have with an error of that size: an error smaller than that may well be there unseen.

* **Shape.** A robot-pose error with the same standard deviation ``s`` (radians) about each axis and ``s L``
  (length unit) along each, ``L`` the median camera-to-plate distance: rotation and translation then move the
  plate's image alike.
* **Size.** The F statistic is ``(excess / d1) / (floor / d2)``. A per-image error adds to the excess a quadratic
  form whose first two moments :func:`discrepancy_moments` gives (linearised); the excess is then
  matched in mean and variance by a scaled chi-square (Satterthwaite), the statistic by a scaled F, and the size
  is the one at which the test (level alpha) finds the error with probability 1/2 (:func:`_half_power_variance`).
  A simulation checks it (tests/test_detectable.py: found in 43 % of 150 calibrations, the band 38-62 %).
* **Effect.** The covariance under the budget (:func:`graphcal.model_choice.budget_variable_covariance`) with that
  error against without it, for the camera pose (X): the ratio of the total rotation and translation sigmas.

A warning (``per-image-unseen``) when the ratio is at least ``UNSEEN_FACTOR`` and the size at least
``UNSEEN_FLOOR_DEG`` (a robot more accurate than that would not matter: low-noise synthetic scenes, whose test sees
errors of a thousandth of a degree); ``per-image-untested`` when the test cannot run at all (fewer degrees of
freedom than unknowns: three images with a refined camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from statistics import NormalDist

import numpy as np

from graphcal import _linalg
from graphcal._distributions import f_isf, f_sf
from graphcal.budget import ImageSystems
from graphcal.diagnostics import Diagnostic
from graphcal.model_choice import Assessment, MarksFit, budget_variable_covariance

__all__ = [
    "UnseenPerImage",
    "unseen_per_image",
    "unseen_diagnostics",
    "discrepancy_moments",
    "UNSEEN_FACTOR",
    "UNSEEN_FLOOR_DEG",
]

#: Warn when an unseen per-image error would make the camera pose's sigmas at least this many times larger.
UNSEEN_FACTOR = 2.0
#: ... and it is at least this large (deg per axis; the translation at the plate distance alike): the best robots'.
UNSEEN_FLOOR_DEG = 0.01


@dataclass(frozen=True)
class UnseenPerImage:
    """The per-image error the per-image test finds half the time, and its effect on the camera pose's sigmas.

    Attributes
    ----------
    testable : bool
        False when the test cannot run (the other fields are then NaN).
    images : int
        The images the test compared.
    rotation : float
        The error's standard deviation about each axis, radians (a robot-pose error, tool frame).
    translation : float
        Along each axis, the poses' length unit (``rotation`` times the camera-to-plate distance).
    rotation_factor, translation_factor : float
        The camera pose's total rotation and translation sigmas with that error over those without it.
    """

    testable: bool
    images: int
    rotation: float = math.nan
    translation: float = math.nan
    rotation_factor: float = math.nan
    translation_factor: float = math.nan

    @property
    def factor(self) -> float:
        """The larger of the two sigma ratios that are defined (NaN when neither is: e.g. the camera pose's rotation
        and translation both held)."""
        finite = [f for f in (self.rotation_factor, self.translation_factor) if math.isfinite(f)]
        return max(finite) if finite else math.nan


def unseen_per_image(fit: MarksFit, assessment: Assessment, plate_distance: float,
                     size_below_floor: bool = True) -> UnseenPerImage | None:  # fmt: skip
    """The per-image error the test of ``assessment`` finds half the time (module docstring); None where the test
    does not apply for another reason than the images' number (noise-free marks, a telecentric camera's own fits).

    Parameters
    ----------
    fit : MarksFit
        The chain fit's linearised marks (whitened units).
    assessment : Assessment
        Its per-image assessment, the component absent (``rot_var = trans_var = 0``).
    plate_distance : float
        The median camera-to-plate distance, the poses' length unit.
    size_below_floor : bool
        False: where the size is below :data:`UNSEEN_FLOOR_DEG` (the test finds an error of the floor's size more
        than half the time: one F tail), its ``rotation`` and ``translation`` are NaN instead of found to 1e-12
        (no diagnostic states them: :func:`unseen_diagnostics`).
    """
    test, systems = assessment.test, fit.systems
    images = len(systems.counts)
    if not systems.full_rank or not math.isfinite(plate_distance):  # (a telecentric camera: more images won't help)
        return None
    d1, d2 = (int(v) for v in test.dof)
    if d1 <= 0 or d2 <= 0:
        return UnseenPerImage(False, images)
    if not math.isfinite(test.statistic):
        return None
    a, b = discrepancy_moments(systems, 1.0, plate_distance**2)
    if not (a > 0.0 and b > 0.0):  # (an error of this shape leaves no trace in the discrepancies)
        return None
    if not size_below_floor:
        # The power at the floor falls as the critical value rises: above 1/2 at a certified upper bound of it, it
        # is above 1/2 at the critical value too (two F tails instead of its quantile's Newton steps and one).
        floor = math.log(math.radians(UNSEEN_FLOOR_DEG) ** 2)
        bound = _critical_bound(test.alpha, d1, d2)
        if bound is not None and _power_excess(a, b, assessment.pixel_var, d1, d2, bound)[1](floor) > 0.0:
            return UnseenPerImage(True, images)
    critical = f_isf(test.alpha, d1, d2)
    if not size_below_floor:
        if _power_excess(a, b, assessment.pixel_var, d1, d2, critical)[1](floor) > 0.0:  # (the power rises with it)
            return UnseenPerImage(True, images)
    rot_var = _half_power_variance(a, b, assessment.pixel_var, d1, d2, test.alpha, critical)
    trans_var = rot_var * plate_distance**2
    if math.degrees(math.sqrt(rot_var)) < UNSEEN_FLOOR_DEG:  # a robot this accurate: its effect is not stated
        return UnseenPerImage(True, images, math.sqrt(rot_var), math.sqrt(trans_var))
    rows = fit.tangent_map[6:12]  # the camera pose (X) block of the outputs: [rotation, translation]
    sigmas = []
    for a_ in (assessment, replace(assessment, rot_var=rot_var, trans_var=trans_var)):
        cov = rows @ budget_variable_covariance(fit, a_) @ rows.T
        diag = np.clip(np.diag(cov), 0.0, None)
        sigmas.append((math.sqrt(diag[:3].sum()), math.sqrt(diag[3:].sum())))
    (rot0, trans0), (rot1, trans1) = sigmas
    return UnseenPerImage(
        True,
        images,
        math.sqrt(rot_var),
        math.sqrt(trans_var),
        rot1 / rot0 if rot0 > 0 else math.nan,
        trans1 / trans0 if trans0 > 0 else math.nan,
    )


# How far above the Wilson-Hilferty approximation of the F test's critical value the bound is tried (the F quantile
# lies above the chi-square one it approximates, by less than this at the tests' degrees of freedom).
_BOUND_MARGIN = 1.1


def _critical_bound(alpha: float, d1: int, d2: int) -> float | None:
    """A value at or above ``f_isf(alpha, d1, d2)``, certified by its tail (``f_sf`` at most ``alpha``: the tail
    falls as x rises), or None where the first try is below it: the Wilson-Hilferty approximation of the
    chi-square(d1) / d1 quantile (the limit of large d2; f_isf's own start) times :data:`_BOUND_MARGIN`."""
    z = -NormalDist().inv_cdf(alpha)
    bound = _BOUND_MARGIN * max((1.0 - 2.0 / (9.0 * d1) + z * math.sqrt(2.0 / (9.0 * d1))) ** 3, 1e-3)
    return bound if f_sf(bound, d1, d2) <= alpha else None


def discrepancy_moments(systems: ImageSystems, rot_var: float, trans_var: float) -> tuple[float, float]:
    """What a per-image robot-pose error of variances ``rot_var`` (rad^2) and ``trans_var`` (length unit^2) per
    axis adds to the chain's excess over the images' own fits (whitened units, linearised): ``(tr W, tr W^2)``,
    ``W`` the error's covariance of the fit's residual discrepancies in whitened coordinates, whose trace is the
    excess's added mean and which with the pixel part gives its variance (module docstring).

    With ``G`` the block-diagonal ``N_i^(1/2) V_i N_i^(1/2)`` and the projector ``I - Q`` off the chain's
    parameters, ``Q = B (B'B)^-1 B'``, ``B_i = N_i^(1/2) T_i``: ``tr W = tr G - tr(Q G)`` and
    ``tr W^2 = tr G^2 - 2 tr(Q G^2) + tr(Q G Q G)``, each from n x n sums over the images (no 6M x 6M matrix).
    """
    robot_map = systems.robot_map  # V_i = M_i diag(rot_var I3, trans_var I3) M_i^T (graphcal.budget.selectors)
    v = (robot_map * np.array([rot_var] * 3 + [trans_var] * 3)) @ robot_map.transpose(0, 2, 1)
    t, n = systems.T, systems.N
    # The three middles N, N V N, N V N V N stacked: reml.summed_sandwich of each in one product per step (its
    # sum_m T_m' W_m T_m as T's stacked rows' transpose times the stacked W_m T_m, one matrix product per middle).
    middles = np.empty((3,) + n.shape)
    middles[0] = n
    nv = np.matmul(n, v)  # N_i V_i: tr(G_i) = tr(N_i V_i), tr(G_i^2) = tr(N_i V_i N_i V_i)
    nvnv = np.matmul(nv, nv)
    np.matmul(nv, n, out=middles[1])
    np.matmul(nvnv, n, out=middles[2])
    k = t.shape[2]
    sums = t.reshape(-1, k).T @ np.matmul(middles, t).reshape(3, -1, k)  # (3, k, k): sum T' N T, T' NVN T, ...
    inverse = _spd_pinv(sums[0])  # (B'B)^-1 = (sum T' N T)^-1
    products = inverse @ sums[1:]  # B'GB = sum T' N V N T, and B'G^2B (over B'B)
    bgb, bggb = products[0], products[1]
    # (ndarray.trace: np.trace's reduction of the diagonal, without its wrapper)
    first = float(np.einsum("mii->", nv)) - float(bgb.trace())
    second = float(np.einsum("mii->", nvnv)) - 2.0 * float(bggb.trace()) + float((bgb @ bgb).trace())
    return first, second


def _spd_pinv(normal: np.ndarray) -> np.ndarray:
    """``pinv(normal, rcond=1e-12, hermitian=True)`` of a symmetric positive semi-definite matrix, by the inverse
    where ``||A||_F ||A^-1||_F`` (at least its condition number) is below 1e12, so that no eigenvalue falls under
    the cut-off and the pseudo-inverse is the inverse (an eigendecomposition saved); else the pseudo-inverse."""
    try:
        inverse = _linalg.inv(normal)
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is not None and _frobenius(normal) * _frobenius(inverse) < 1e12:  # (False for NaN)
        return inverse
    return np.linalg.pinv(normal, rcond=1e-12, hermitian=True)


def _frobenius(a: np.ndarray) -> float:
    """``np.linalg.norm(a)`` of a float array (its steps: the flattened array's dot with itself, the root)."""
    v = a.ravel(order="K")
    return math.sqrt(v.dot(v))


def _power_excess(a: float, b: float, pixel_var: float, d1: int, d2: int, critical: float):
    """(nu_of, excess) of :func:`_half_power_variance`: the Satterthwaite degrees of freedom at an error variance,
    and the power less 1/2 at ``u = ln s^2`` of the F test whose critical value is ``critical``."""
    pd1 = pixel_var * d1

    def nu_of(var: float) -> float:
        mean = pd1 + var * a
        return 2.0 * mean**2 / (2.0 * (pixel_var**2 * d1 + 2.0 * pixel_var * var * a + var**2 * b))

    def excess(u: float) -> float:
        var = math.exp(u)
        return f_sf(critical * pd1 / (pd1 + var * a), nu_of(var), d2) - 0.5

    return nu_of, excess


def _half_power_variance(a: float, b: float, pixel_var: float, d1: int, d2: int, alpha: float,
                         critical: float | None = None) -> float:  # fmt: skip
    """The error variance ``s^2`` (rad^2) at which the F test of level ``alpha`` finds the error half the time.

    The excess is ``pixel_var`` chi-square(d1) plus the error's part, of mean ``s^2 a`` and with ``tr W^2 = s^4 b``:
    matched in mean and variance by ``c chi-square(nu)`` (Satterthwaite), so that the statistic is ``k F(nu, d2)``,
    ``k = mean / (pixel_var d1)``; its power ``P(F(nu, d2) > F_crit / k)`` rises with ``s^2``.
    (Fixed draws of the weighted chi-square from the residual space's eigenvalues gave the same size within 1 % on
    five images, where a few images dominate the weights.)

    The root of power - 1/2 in ``u = ln s^2``: bracketed next to where the statistic's median (Paulson's
    approximation of F(nu, d2)'s) meets the critical value, in steps of the power's rise, then false position to
    1e-12 in the power (about six evaluations of the F tail, each a continued fraction whose length grows as the
    square root of the marks' number); where no bracket is found there, the search from the whole range
    (:func:`_bracketed_root`, the former method). ``critical``: ``f_isf(alpha, d1, d2)`` when the caller has it.
    """
    critical = f_isf(alpha, d1, d2) if critical is None else critical
    pd1 = pixel_var * d1
    nu_of, excess = _power_excess(a, b, pixel_var, d1, d2, critical)

    lo, hi = math.log(1e-6 * pd1 / a), math.log(1e6 * pd1 / a)  # (the whole range searched)
    var = pd1 / a
    for _ in range(4):  # mean / (pixel_var d1) = F_crit / median(F(nu, d2)), nu at that size
        nu = nu_of(var)
        median = ((1.0 - 2.0 / (9.0 * nu)) / (1.0 - 2.0 / (9.0 * d2))) ** 3
        var = max((critical * pd1 / median - pd1) / a, 1e-3 * pd1 / a)
    u = min(max(math.log(var), lo), hi)
    # The power rises from about 0.16 to 0.84 where the statistic's mean moves by its spread: in u, that spread
    # over the error's share of the mean.
    step = 0.5 * math.sqrt(2.0 / nu + 2.0 / d2) * (pd1 + var * a) / (var * a)
    f_u = excess(u)
    step = step if f_u < 0.0 else -step
    for _ in range(8):
        v = min(max(u + step, lo), hi)
        f_v = excess(v)
        if (f_v >= 0.0) != (f_u >= 0.0):
            break
        if v in (lo, hi):
            return _bracketed_root(excess, lo, hi)
        u, f_u, step = v, f_v, 2.0 * step
    else:
        return _bracketed_root(excess, lo, hi)
    (lo_, f_lo), (hi_, f_hi) = sorted(((u, f_u), (v, f_v)))
    return _false_position(excess, lo_, hi_, f_lo, f_hi, 1e-12)


def _bracketed_root(excess, lo: float, hi: float) -> float:
    """The root of ``excess(u)`` (the power at ``s^2 = exp(u)`` less 1/2) on ``[lo, hi]`` (1e-6 to 1e6 times the
    pixel noise's part) to 1e-9 in the power; ``exp(lo)`` where the power is at least 1/2 at any size (the false
    alarms alone), ``exp(hi)`` where it is below at all."""
    f_lo, f_hi = excess(lo), excess(hi)
    if f_lo >= 0.0 or f_hi <= 0.0:  # (found at any size: the false alarms alone; or at none)
        return math.exp(lo if f_lo >= 0.0 else hi)
    return _false_position(excess, lo, hi, f_lo, f_hi, 1e-9)


def _false_position(excess, lo: float, hi: float, f_lo: float, f_hi: float, tolerance: float) -> float:
    """``exp`` of the root of ``excess`` in ``[lo, hi]`` (``f_lo < 0 < f_hi``) by false position with the Illinois
    modification (superlinear), to ``tolerance`` in ``excess`` or 1e-9 in ``u``."""
    side = 0
    for _ in range(60):
        u = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f_u = excess(u)
        if abs(f_u) < tolerance or hi - lo < 1e-9:
            return math.exp(u)
        if f_u > 0.0:
            hi, f_hi = u, f_u
            f_lo = 0.5 * f_lo if side == -1 else f_lo
            side = -1
        else:
            lo, f_lo = u, f_u
            f_hi = 0.5 * f_hi if side == 1 else f_hi
            side = 1
    return math.exp(u)


def unseen_diagnostics(
    unseen: UnseenPerImage | None, camera_pose: str, length_unit_mm: float = 1000.0
) -> list[Diagnostic]:
    """The warning when an unseen per-image error could make ``camera_pose``'s sigmas too small (module
    docstring); ``length_unit_mm``: millimetres per length unit of the poses."""
    if unseen is None:
        return []
    if not unseen.testable:
        return [
            Diagnostic(
                "per-image-untested",
                "warning",
                "With {count} images the error model cannot test for a per-image error (the robot's accuracy, "
                "images and robot poses taken at different moments): its test has no degrees of freedom left. The "
                "sigmas assume pixel noise alone and are too small by any such error: take more images (10 to 20), "
                "or give the robot's accuracy ({option[robot_noise]}).",
                parameters={"count": unseen.images},
            )
        ]
    rot_deg, trans_mm = math.degrees(unseen.rotation), unseen.translation * length_unit_mm
    if not (unseen.factor >= UNSEEN_FACTOR and rot_deg >= UNSEEN_FLOOR_DEG):  # (NaN: nothing to state)
        return []
    return [
        Diagnostic(
            "per-image-unseen",
            "warning",
            "With {count} images the per-image test finds a per-image error of {rot_deg:.2g} deg / {trans_mm:.2g} "
            "mm per axis (as a robot-pose error) only half the time, and one that size would make {pose}'s sigmas "
            "{factor:.1f} times larger. The sigmas assume none: take more images (10 to 20), or give the robot's "
            "accuracy ({option[robot_noise]}).",
            parameters={
                "count": unseen.images,
                "rot_deg": rot_deg,
                "trans_mm": trans_mm,
                "pose": camera_pose,
                "factor": unseen.factor,
                "rotation_factor": unseen.rotation_factor,
                "translation_factor": unseen.translation_factor,
            },
        )
    ]
