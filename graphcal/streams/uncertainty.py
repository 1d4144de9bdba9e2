"""The covariance of a calibration from streams: errors correlated in time, and the time offset's uncertainty.

Neighbouring camera samples of a stream share most of their errors (the robot's kinematic error varies slowly
along the path; so do lighting and the plate's pose error). The Marginals of the joint fit (X, Z and the clock)
treat the K samples as independent and are then too small by about the number of samples one error spans. Here the
covariance is a **sandwich over the samples in time order** with a long-run covariance of the scores:

    C = H^-1 S H^-1,   H = sum_i J_i' J_i,   S = sum_{i,j} E[g_i g_j'],   g_i = J_i' r_i

with ``r_i`` (6,) the whitened residual of sample ``i`` and ``J_i`` (6, p) its whitened Jacobian with respect to
the p variables of the joint fit (X's and Z's right-perturbation tangents, then the offset [and the drift]). The
clock is a variable of the same fit, so C includes the offset's uncertainty: the marginal of X and Z is taken from
the joint C, and the robot poses' dependence on the offset (``d(base_H_tool)/d(offset)``, the body velocity) is in
the Jacobians.

**The scores' correlation in time** is modelled as white noise plus an AR(1) process (an error that decays over
a correlation time, as a robot error that varies along the path): ``E[g_i g_{i+l}'] = M rho^l`` for lags
``l >= 1``, so ``S / K = G_0 + 2 M rho / (1 - rho)`` (``G_0 = E[g g']``, M symmetric). ``rho`` and the share
``a`` of the correlated part come from a least-squares fit of the scores' autocorrelation (standardised
components, lags 1 .. K/4); ``M`` from the lag covariance matrices weighted by ``rho^l``. The fitted scores sum to
zero, which biases every lag covariance by ``-S / K`` (K / (effective samples) of them): the fit includes that
term. Plain Newey-West (Bartlett) kernels were tried and kept only 50-70 % of the variance of white-plus-AR(1)
series with 15-25 effective samples (a truncated, demeaned sum); prewhitening with a VAR(1) missed more on synthetic
streams (white target noise on top of the correlated error hides the AR coefficient). Scores whose lag-1
autocorrelation is below ``2.5 / sqrt(K)`` are taken as white: ``S = K G_0``, the White estimator, which for
white residuals equals H within sampling noise (no inflation). The long-run factor is capped at K / 4 (at least
four effective samples).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "StreamCovariance",
    "hac_covariance",
    "sample_jacobians",
    "sample_blocks",
    "with_stream_covariance",
    "MAX_BLOCKS",
]

# The AR coefficients tried (per sample): correlation times from 1 to 1000 samples.
_RHOS = 1.0 - np.geomspace(1e-3, 0.63, 120)
# Lag-1 autocorrelation of the standardised scores below this times 1/sqrt(K): white.
_WHITE = 2.5


@dataclass(frozen=True)
class StreamCovariance:
    """The covariance of a joint fit's variables over samples correlated in time, and what it was made of.

    Attributes
    ----------
    covariance : (p, p) float
        Over [X tangent (6), Z tangent (6), offset (s) [, drift (s/s)]]: rad, metres, seconds.
    white : (p, p) float
        The Marginals' (inverse information, independent samples) over the same variables.
    samples : int
        K, the samples in time order.
    rho : float
        The fitted AR(1) coefficient of the scores per sample (0: white).
    correlated : float
        The share of the scores' variance that is correlated in time (0: white).
    factor : float
        The long-run variance factor ``1 + 2 a rho / (1 - rho)`` of the standardised scores (1: white): about the
        number of samples one error spans.
    whitened, jacobians : (K, m) and (K, m, p) float
        What it was computed from (:func:`hac_covariance`), for :meth:`with_rho`.
    """

    covariance: np.ndarray
    white: np.ndarray
    samples: int
    rho: float = 0.0
    correlated: float = 0.0
    factor: float = 1.0
    whitened: np.ndarray = field(default=None, repr=False)
    jacobians: np.ndarray = field(default=None, repr=False)

    def with_rho(self, rho: float) -> StreamCovariance:
        """The same samples' covariance with the scores' AR(1) coefficient ``rho`` given (e.g. a longer recording's
        of the same cell) instead of fitted."""
        return hac_covariance(self.whitened, self.jacobians, rho)

    @property
    def correlation_samples(self) -> float:
        """The correlation length, samples: ``1 / (1 - rho)`` (0 when white)."""
        return 0.0 if self.rho <= 0 else 1.0 / (1.0 - self.rho)

    @property
    def variance_factors(self) -> np.ndarray:
        """(p,) ``diag(covariance) / diag(white)``: how much the time correlation changes each variance."""
        w = np.diag(self.white)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(w > 0, np.diag(self.covariance) / w, 1.0)


def sample_jacobians(term, values) -> tuple[np.ndarray, np.ndarray]:
    """(K, 6) whitened residuals and (K, 6, p) whitened Jacobians of an
    :class:`graphcal.engine.terms.InterpolatedPosesTerm` at ``values``: columns X's tangent (6), Z's (6), the clock
    (1 or 2). X and Z must be free Pose3 variables (stream fits hold nothing)."""
    xv, zv = term.unknowns.values_of(values)
    clock = term.clock(values)
    rows, jacs = [], []
    for i in range(len(term.times)):
        e, jx, jz, jc = term.residual(i, xv, zv, clock, jacobians=True)
        rows.append(e)
        jacs.append(np.hstack([jx, jz, jc]))
    w = 1.0 / term.sigmas
    return np.array(rows) * w, np.array(jacs) * w[None, :, None]


def _lag_covariances(z: np.ndarray, max_lag: int) -> np.ndarray:
    """(max_lag + 1, p, p) ``sum_i z_{i+l} z_i' / K`` for l = 0 .. max_lag."""
    k = len(z)
    return np.array([z[lag:].T @ z[: k - lag] / k for lag in range(max_lag + 1)])


def _fit_ar(c: np.ndarray, k: int, rho: float | None = None) -> tuple[float, float]:
    """(a, rho) of the autocorrelation ``c`` (lags 1 ..) of a zero-sum series of length k: ``c_l ~ a (rho^l -
    2 rho / ((1 - rho) k)) - 1 / k`` (the correlated part and the zero-sum bias), least squares over ``rho`` (or
    ``a`` alone for a given ``rho``)."""
    lags = np.arange(1, len(c) + 1)
    y = c + 1.0 / k
    best = (np.inf, 0.0, 0.0)
    for r in _RHOS if rho is None else [rho]:
        f = r**lags - 2 * r / ((1 - r) * k)
        a = min(max(float(f @ y) / float(f @ f), 0.0), 1.0)
        sse = float(np.sum((y - a * f) ** 2))
        if sse < best[0]:
            best = (sse, a, float(r))
    return best[1], best[2]


#: Fewer samples than this are taken as independent: the correlation's fit needs the lags of a longer series.
_MIN_FITTED = 16


def hac_covariance(whitened: np.ndarray, jacobians: np.ndarray, rho: float | None = None) -> StreamCovariance:
    """The sandwich covariance of a least-squares fit over samples in time order whose errors may be correlated
    (module docstring).

    Parameters
    ----------
    whitened : (K, m) float
        Each sample's whitened residual at the solution, in time order.
    jacobians : (K, m, p) float
        Each sample's whitened Jacobian with respect to the p variables.
    rho : float, optional
        The scores' AR(1) coefficient per sample, when known from a longer recording of the same cell (0 <= rho
        < 1); default: fitted here.

    Returns
    -------
    StreamCovariance
    """
    if rho is not None and not 0.0 <= rho < 1.0:
        from graphcal.errors import InputError

        raise InputError("rho", f"must be in [0, 1), got {rho!r}")
    from graphcal.errors import InputError

    r = np.asarray(whitened, dtype=float)
    j = np.asarray(jacobians, dtype=float)
    k, _, p = j.shape
    if rho is not None and rho > 0 and k < _MIN_FITTED:
        raise InputError("rho", f"needs at least {_MIN_FITTED} samples to act on (the correlation's sum), got {k}")
    try:
        h_inv = np.linalg.inv(np.einsum("kri,krj->ij", j, j))
    except np.linalg.LinAlgError:
        raise InputError("streams", f"the {k} samples do not determine the {p} variables (a singular system)") from None
    dof = r.size / max(r.size - p, 1)  # the residuals' lost degrees of freedom, as the Marginals' sigmas count them
    white = float(np.sum(r**2)) / max(r.size - p, 1) * h_inv
    g = np.einsum("kri,kr->ki", j, r)
    scale = g.std(axis=0)
    scale[scale <= 0] = 1.0
    z = g / scale
    max_lag = max(k // 4, 1)
    lagged = _lag_covariances(z, max_lag)
    total = float(np.trace(lagged[0]))  # 0: residuals exactly zero, nothing to correlate
    c = np.array([np.trace(m) for m in lagged[1:]]) / total if total > 0 else np.zeros(len(lagged) - 1)
    given, a, rho, factor = rho, 0.0, 0.0, 1.0
    s_z = lagged[0]
    if k >= _MIN_FITTED and (c[0] >= _WHITE / np.sqrt(k) if given is None else given > 0):
        a, rho = _fit_ar(c, k, given)
        factor = min(1.0 + 2.0 * a * rho / (1.0 - rho), k / 4.0)
        weights = rho ** np.arange(1, max_lag + 1)
        sym = 0.5 * (lagged[1:] + np.transpose(lagged[1:], (0, 2, 1)))
        tail = min(rho / (1.0 - rho), (factor - 1.0) / (2.0 * max(a, 1e-12)))  # (the cap applied to the tail)
        for _ in range(20):  # the zero-sum bias depends on S itself: a fixed point (contraction ~ factor / K)
            m = np.einsum("l,lij->ij", weights, sym + s_z / k) / float(weights @ weights)
            new = lagged[0] + s_z / k + 2.0 * tail * m
            if np.allclose(new, s_z, rtol=1e-6, atol=1e-12):
                break
            s_z = new
        s_z = new
        vals, vecs = np.linalg.eigh(0.5 * (s_z + s_z.T))
        s_z = (vecs * np.clip(vals, 0.0, None)) @ vecs.T
    s = k * (scale[:, None] * s_z * scale[None, :])
    cov = dof * h_inv @ s @ h_inv
    return StreamCovariance(0.5 * (cov + cov.T), white, k, rho, a, factor, r, j)


#: The blocked cross-check leaves out at most this many blocks (each one calibration).
MAX_BLOCKS = 12


def sample_blocks(covariance: StreamCovariance, max_blocks: int = MAX_BLOCKS) -> list[np.ndarray]:
    """Contiguous blocks of the K samples (indices, time order) for a blocked cross-check, each at least twice the
    correlation length long (:attr:`StreamCovariance.correlation_samples`; errors that far apart are nearly
    independent), at most ``max_blocks``; empty when fewer than 4 such blocks fit."""
    k = covariance.samples
    count = min(max_blocks, int(k // max(2.0 * covariance.correlation_samples, 1.0)))
    return [] if count < 4 else [b for b in np.array_split(np.arange(k), count)]


def with_stream_covariance(result, alignment):
    """The calibration ``result`` of a stream data set's pose pairs with the covariance of its time alignment.

    ``result`` is :func:`graphcal.calibrate` of the aligned pairs (``alignment.base_H_tool``,
    ``alignment.cam_H_target``); its covariance assumes independent pairs and a known offset. The returned result's
    :attr:`~graphcal.result.Result.covariance` is the X and Z block of ``alignment.covariance`` (the HAC sandwich of
    the joint fit: errors correlated in time, the offset's uncertainty), in the result's pose types, with
    ``scale='time-correlated'`` and components ``('pose_noise', 'time_correlation', 'time_offset')``. Everything
    derived from the covariance (HALCON's standard deviations, predictions of a new pair) then follows. A result
    with held parameters is returned unchanged (stream fits hold none).
    """
    from dataclasses import replace

    import gtsam

    from graphcal.engine import PoseUnknown
    from graphcal.pose import PoseType
    from graphcal.quality import covariance_of_variables

    if any(result.held.values()):
        return result
    x_name, z_name = result.unknown_names
    types = dict(zip(result.covariance.names, result.covariance.pose_types))
    unknowns = tuple(PoseUnknown(n, result.poses[n], PoseType.from_code(types[n])) for n in (x_name, z_name))
    values = tuple(gtsam.Pose3(result.poses[n]) for n in (x_name, z_name))
    old = result.covariance
    record = covariance_of_variables(
        unknowns, values, alignment.covariance.covariance[:12, :12], "time-correlated", old.variance_factor,
        old.pixel_sigma, components=("pose_noise", "time_correlation", "time_offset"),
    )  # fmt: skip
    return replace(result, covariance=record)
