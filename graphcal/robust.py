"""Robust estimation: per-point M-estimator weights (IRLS), flagged marks, images that do not fit.

Per-point weights live inside the per-image factor (each point's residual rows are scaled by sqrt(w) before the
7 x 7 compression), so a bad mark is down-weighted without down-weighting its whole image (gtsam-notes 3d: a robust
noise model on the per-image factor weights the whole image and barely helps). The weights come from iteratively
reweighted least squares: solve, weigh each point by its normalised residual ``u = |r| / sigma``, solve again,
until the weights settle.

Scale ``sigma``: the pixel noise the caller declared, or else a robust estimate from the residual norms,
``median(|r|) / sqrt(2 ln 2)`` (the median of a 2-D Gaussian residual's norm is ``1.1774 sigma``).

Flags (whether or not the estimation is robust): a mark is an outlier when ``u > 3.717`` (the 99.9 % quantile of
the norm of a 2-D standard Gaussian: 1 in 1000 clean marks is flagged); an image does not fit when more than half
of its marks are outliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError

__all__ = [
    "LOSSES",
    "robust_weights",
    "robust_scale",
    "OUTLIER_THRESHOLD",
    "ImageFlag",
    "flag_points",
    "flag_images",
    "outlier_diagnostics",
]

# Default tuning constants (in sigmas of the 2-D residual norm).
LOSSES = {"huber": 1.345, "cauchy": 2.3849}

OUTLIER_THRESHOLD = math.sqrt(-2.0 * math.log(1e-3))  # P(|r| > t) = 1e-3 for a 2-D standard Gaussian: 3.717
IMAGE_OUTLIER_FRACTION = 0.5
MIN_SCALE_PX = 0.01
_RAYLEIGH_MEDIAN = math.sqrt(2.0 * math.log(2.0))


def robust_scale(norms: np.ndarray) -> float:
    """Robust pixel sigma from (K,) residual norms (pixels), at least ``MIN_SCALE_PX``.

    The floor keeps noise-free (synthetic) data from flagging rounding errors as outliers: no detector measures
    marks to better than 0.01 px.
    """
    if len(norms) == 0:
        raise InputError("residuals", "no residuals to estimate a scale from")
    return max(float(np.median(norms) / _RAYLEIGH_MEDIAN), MIN_SCALE_PX)


def robust_weights(u: np.ndarray, loss: str, threshold: float | None = None) -> np.ndarray:
    """IRLS weights ``w = psi(u) / u`` for normalised residual norms ``u`` (any shape).

    Huber: 1 for u <= k, k / u beyond. Cauchy: 1 / (1 + (u / c)^2).
    """
    if loss not in LOSSES:
        raise InputError("robust", f"must be one of {sorted(LOSSES)} or None, got {loss!r}")
    k = LOSSES[loss] if threshold is None else float(threshold)
    if not k > 0:
        raise InputError("robust_threshold", f"must be > 0, got {threshold!r}")
    if loss == "huber":
        return np.where(u <= k, 1.0, k / np.maximum(u, 1e-300))
    return 1.0 / (1.0 + (u / k) ** 2)


@dataclass(frozen=True)
class ImageFlag:
    """An image that does not fit: its index, RMS residual (pixels) and fraction of outlier marks."""

    image: int
    rms_px: float
    outlier_fraction: float


def flag_points(norms_per_image, sigma: float) -> list[np.ndarray]:
    """Per image, the indices of the marks whose residual norm exceeds ``OUTLIER_THRESHOLD * sigma``."""
    return [np.flatnonzero(n > OUTLIER_THRESHOLD * sigma) for n in norms_per_image]


def flag_images(norms_per_image, sigma: float, robust: bool = True) -> list[ImageFlag]:
    """Images more than half of whose marks are outliers.

    Without robust estimation a few bad images pull the whole fit and spread their error over the others, so an
    image is then flagged only if its RMS is also more than 3 times the median image RMS.
    """
    limit = OUTLIER_THRESHOLD * sigma
    fractions = [float(np.count_nonzero(n > limit)) / len(n) if len(n) else math.nan for n in norms_per_image]
    if not any(f > IMAGE_OUTLIER_FRACTION for f in fractions):  # (as a rule: then no image's RMS is needed)
        return []
    rms = np.array([float(np.sqrt(np.mean(n**2))) for n in norms_per_image])
    median = float(np.median(rms))
    flags = []
    for i, fraction in enumerate(fractions):
        if fraction > IMAGE_OUTLIER_FRACTION and (robust or rms[i] > 3.0 * median):
            flags.append(ImageFlag(i, float(rms[i]), fraction))
    return flags


def outlier_diagnostics(
    norms_per_image, outliers_per_image, image_flags, images, sigma: float, robust: bool, declared: bool = False
) -> list[Diagnostic]:
    """What the outlier flags say, as diagnostics.

    Parameters
    ----------
    norms_per_image : sequence of (N_i,) float
        Residual norms (pixels) of the marks of each image (empty for an image without marks).
    outliers_per_image : sequence of int arrays
        Per image (same order), the flagged marks (:func:`flag_points`).
    image_flags : sequence of ImageFlag
        The images that do not fit (:func:`flag_images`), ``image`` being the problem's index.
    images : sequence of int
        The problem's index of each image in ``norms_per_image``.
    sigma : float
        The pixel scale the flags used (declared or robust), pixels.
    robust : bool
        Whether the marks were down-weighted (robust estimation).
    declared : bool
        Whether ``sigma`` is a declared pixel sigma (else the residuals' robust scale).

    Returns
    -------
    list of Diagnostic
        'model-misfit' when most marks are outliers (a model that does not fit, not outliers), else
        'outlier-marks' when clearly more marks are flagged than clean data give; then 'outlier-image' per image.

    Severities: from a plain fit, 'model-misfit' against the residuals' own scale (most marks beyond 3.7 times their
    median's sigma: no noise does that) and 'outlier-image' (most of its marks beyond 3.7 sigma and its RMS above 3
    times the median image's) are errors. Against a declared sigma 'model-misfit' is a warning (the chain's
    residuals hold the per-image error too, which the error budget models: measured, a declared 0.3 px gives it on
    four of the five healthy real sets with marks); under robust estimation both are warnings (a robust fit may
    leave many marks far, and flags an image from the fraction alone: measured, a healthy real set gets
    an 'outlier-image' with ``robust='huber'`` and a 'model-misfit' with ``robust='cauchy'``: docs/quality.md).
    """
    out = []
    n_out = sum(len(p) for p in outliers_per_image)
    total = sum(len(n) for n in norms_per_image)
    # 1 clean mark in 1000 exceeds the threshold: warn only when clearly more do (no crying wolf on good data).
    expected = 1e-3 * total
    if n_out > 0.3 * total:
        rms = math.sqrt(float(np.mean(np.concatenate(list(norms_per_image)) ** 2)))
        out.append(
            Diagnostic(
                "model-misfit",
                "warning" if declared or robust else "error",
                "The reprojection RMS ({rms:.3g} px) is {ratio:.3g} times what a pixel sigma of {sigma:.3g} px "
                "explains, in most images: not a few outliers but a model that does not fit the data (inaccurate "
                "robot poses: try {option[robot_noise]}; wrong intrinsics; a wrong setup or pose direction), or "
                "gross outliers that pull the whole fit (try {option[robust]}).",
                parameters={"rms": rms, "ratio": rms / (math.sqrt(2) * sigma), "sigma": sigma},
            )
        )
    elif n_out > expected + 4.0 * math.sqrt(expected) + 2.0:
        counts = [(images[i], len(p)) for i, p in enumerate(outliers_per_image) if len(p)]
        where = ", ".join(f"{{image[{k}]}}: {c}" for k, (_, c) in enumerate(counts))
        verb = "down-weighted" if robust else "left in the fit (use {option[robust]} to down-weight them)"
        out.append(
            Diagnostic(
                "outlier-marks",
                "warning",
                "{count} marks have residuals above 3.7 sigma ({sigma:.3g} px) and were "
                + verb
                + "; per image: "
                + where
                + ".",
                images=tuple(i for i, _ in counts),
                parameters={"count": n_out, "sigma": sigma, "per_image": [c for _, c in counts]},
            )
        )
    for flag in image_flags:
        out.append(
            Diagnostic(
                "outlier-image",
                "warning" if robust else "error",
                "Image {image[0]} does not fit the others: RMS {rms:.3g} px, {percent:.0f} % outlier marks (a robot "
                "pose paired with the wrong image, or a mis-detected plate?); {option[drop_outlier_images]} leaves "
                "it out.",
                images=(flag.image,),
                parameters={"rms": flag.rms_px, "percent": 100 * flag.outlier_fraction},
            )
        )
    return out
