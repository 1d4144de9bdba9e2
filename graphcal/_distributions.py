"""The few distribution functions the statistical tests need, in plain Python (no scipy import).

``scipy.stats`` takes about a second of CPU to import on the benchmark's machine, more than a whole calibration of a
small set, and even ``scipy.special`` about 0.2 s (its array-API layer): a fifth of a small set's whole
``graphcal calibrate``. The tests need the chi-square and F distributions' tail probabilities and two chi-square
quantiles, which are the regularized incomplete gamma and beta functions:

* ``Q(a, x)``, the upper regularized incomplete gamma function, by its power series (``x < a + 1``) or its
  continued fraction (modified Lentz), as in Numerical Recipes' ``gammp``/``gammq``, with the prefactor
  ``exp(a ln x - x - lgamma(a))``;
* ``I_x(a, b)``, the regularized incomplete beta function, by its continued fraction (``betacf``), on the side of
  the symmetry ``I_x(a, b) = 1 - I_(1-x)(b, a)`` where it converges fast;
* the quantiles by Newton's method on ``P`` or ``Q`` (whichever is the smaller, for relative accuracy) from the
  Wilson-Hilferty approximation; the F quantile by Newton's method on the log of its tail in ``ln x``, from the
  Wilson-Hilferty chi-square quantile over its degrees of freedom.

Accuracy: within 1e-9 relative of ``scipy.stats`` over the arguments the tests pass (degrees of freedom up to 2e4,
tail probabilities down to 1e-300); the difference comes from the prefactor, whose three terms cancel to about
1e-16 of ``a ln x`` (scipy switches to Temme's asymptotic series for large ``a``). tests/test_distributions.py
compares them with ``scipy.stats``. A decision read off these values (a p-value against 0.01, a statistic against a
quantile) differs from scipy's only for a value within that relative distance of its threshold.
"""

from __future__ import annotations

import math
from statistics import NormalDist

__all__ = ["chi2_sf", "chi2_isf", "chi2_ppf", "f_sf", "f_isf"]

_EPS = 1e-16  # the series' and continued fractions' relative stopping test
_TINY = 1e-300  # Lentz's guard against a zero denominator
_MAX_TERMS = 100_000  # (convergence takes about sqrt(a) terms: 2e4 dof, a few hundred)
# f_isf's Newton iteration stops after a step this small: the error left is about C step^2, C = |g'' / 2 g'| of
# the log tail in ln x (measured 10-30 on the tests' degrees of freedom): within 2e-14 relative of the quantile at
# the per-image test's degrees of freedom, up to 1.1e-11 elsewhere (a review: q = 0.43, d1 = 1, d2 = 4e4; 1.2e-12 at
# alpha 0.01, d1 = 2, d2 = 1e5); tests/test_budget_products.py compares with the iteration to 1e-14 steps within
# 1e-12. One tail evaluation less than converging to the step's own rounding.
_NEWTON_LAST_STEP = 1e-8


def _log_prefactor(a: float, x: float) -> float:
    return a * math.log(x) - x - math.lgamma(a)


def _lower_series(a: float, x: float) -> float:
    """P(a, x) by its series (x < a + 1)."""
    return math.exp(_log_lower_series(a, x))


def _log_lower_series(a: float, x: float) -> float:
    """ln P(a, x) by its series (x < a + 1)."""
    term = total = 1.0 / a
    ap = a
    for _ in range(_MAX_TERMS):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * _EPS:
            break
    return math.log(total) + _log_prefactor(a, x)


def _upper_fraction(a: float, x: float) -> float:
    """Q(a, x) by its continued fraction (x >= a + 1)."""
    return math.exp(_log_upper_fraction(a, x))


def _log_upper_fraction(a: float, x: float) -> float:
    """ln Q(a, x) by its continued fraction (x >= a + 1), modified Lentz (in logs: no underflow far out). (The
    guards as chained comparisons and locals, as in :func:`_beta_fraction`.)"""
    tiny, eps = _TINY, _EPS
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, _MAX_TERMS):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        if -tiny < d < tiny:
            d = tiny
        c = b + an / c
        if -tiny < c < tiny:
            c = tiny
        d = 1.0 / d
        step = d * c
        h *= step
        if -eps < step - 1.0 < eps:
            break
    return _log_prefactor(a, x) + math.log(h)


def _gamma_q(a: float, x: float) -> float:
    """The upper regularized incomplete gamma function Q(a, x) = 1 - P(a, x), a > 0, x >= 0."""
    if x <= 0.0:
        return 1.0
    if math.isinf(x):
        return 0.0
    return 1.0 - _lower_series(a, x) if x < a + 1.0 else _upper_fraction(a, x)


def _gamma_p(a: float, x: float) -> float:
    if x <= 0.0:
        return 0.0
    if math.isinf(x):
        return 1.0
    return _lower_series(a, x) if x < a + 1.0 else 1.0 - _upper_fraction(a, x)


def _beta_fraction(a: float, b: float, x: float) -> float:
    """The continued fraction of I_x(a, b) (Numerical Recipes' betacf), modified Lentz.

    The loop is hot (about twenty terms at the tests' degrees of freedom, a dozen evaluations per calibration):
    it runs without Lentz's guards against a vanishing denominator, the same operations in the same order, and
    only where one does vanish (a division by zero) again with them (:func:`_guarded_beta_fraction`). (A
    denominator of 1e-300 and below that is not zero, where the guard would have replaced it, takes the
    cancellation of two numbers of order one to 300 digits.)
    """
    eps = _EPS
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    try:
        d = 1.0 / (1.0 - qab * x / qap)
        h = d
        for m in range(1, _MAX_TERMS):
            m2 = 2 * m
            aa = m * (b - m) * x / ((qam + m2) * (a + m2))
            d = 1.0 / (1.0 + aa * d)
            c = 1.0 + aa / c
            h *= d * c
            aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
            d = 1.0 / (1.0 + aa * d)
            c = 1.0 + aa / c
            step = d * c
            h *= step
            if -eps < step - 1.0 < eps:
                break
    except ZeroDivisionError:
        return _guarded_beta_fraction(a, b, x)
    return h


def _guarded_beta_fraction(a: float, b: float, x: float) -> float:
    """:func:`_beta_fraction` with Lentz's guards: a denominator within 1e-300 of zero is replaced by 1e-300.
    (The guards are chained comparisons, ``abs(d) < tiny`` without the call, and the constants are locals.)"""
    tiny, eps = _TINY, _EPS
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = tiny if -tiny < d < tiny else d
    d = 1.0 / d
    h = d
    for m in range(1, _MAX_TERMS):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        if -tiny < d < tiny:
            d = tiny
        c = 1.0 + aa / c
        if -tiny < c < tiny:
            c = tiny
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        if -tiny < d < tiny:
            d = tiny
        c = 1.0 + aa / c
        if -tiny < c < tiny:
            c = tiny
        d = 1.0 / d
        step = d * c
        h *= step
        if -eps < step - 1.0 < eps:
            break
    return h


def _beta_i(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), a, b > 0, 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_fraction(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_fraction(b, a, 1.0 - x) / b


def chi2_sf(x: float, df: int) -> float:
    """P(X > x) for X ~ chi-square(df) (``scipy.stats.chi2.sf(x, df)`` within 1e-9 relative)."""
    if math.isnan(x):
        return math.nan
    return 1.0 if x <= 0.0 else _gamma_q(0.5 * df, 0.5 * x)


def f_sf(x: float, dfn: float, dfd: float) -> float:
    """P(X > x) for X ~ F(dfn, dfd) (``scipy.stats.f.sf(x, dfn, dfd)`` within 1e-9 relative; degrees of freedom may
    be real: graphcal.detectable matches a chi-square of real degrees of freedom)."""
    if math.isnan(x):
        return math.nan
    if x <= 0.0:
        return 1.0
    if math.isinf(x):
        return 0.0
    return _beta_i(0.5 * dfd, 0.5 * dfn, dfd / (dfd + dfn * x))


def _log_tail(a: float, y: float, upper: bool) -> float:
    """ln Q(a, y) (``upper``) or ln P(a, y), without underflow where the tail is the small side."""
    if upper:
        return _log_upper_fraction(a, y) if y >= a + 1.0 else math.log1p(-_lower_series(a, y))
    return _log_lower_series(a, y) if y < a + 1.0 else math.log1p(-_upper_fraction(a, y))


def _gamma_quantile(a: float, p: float, upper: bool) -> float:
    """The y with P(a, y) = p (``upper``: Q(a, y) = p), 0 < p < 1, by Newton's method on the logarithm of the
    smaller tail (its relative accuracy is the quantile's; logs: no underflow far out), from the Wilson-Hilferty
    approximation."""
    if upper:
        use_q, target = (True, p) if p < 0.5 else (False, 1.0 - p)
    else:
        use_q, target = (False, p) if p < 0.5 else (True, 1.0 - p)
    z = -NormalDist().inv_cdf(p) if upper else NormalDist().inv_cdf(p)  # (not 1 - p: a tiny p would round to 1)
    k = 2.0 * a  # Wilson-Hilferty for chi-square(k), halved
    y = max(0.5 * k * (1.0 - 2.0 / (9.0 * k) + z * math.sqrt(2.0 / (9.0 * k))) ** 3, 1e-3 * a)
    log_target = math.log(target)
    for _ in range(200):
        log_tail = _log_tail(a, y, use_q)
        log_density = (a - 1.0) * math.log(y) - y - math.lgamma(a)
        slope = math.exp(log_density - log_tail) * (-1.0 if use_q else 1.0)  # d ln(tail) / dy
        new = y - (log_tail - log_target) / slope
        new = 0.5 * y if new <= 0.0 else new
        if abs(new - y) <= 1e-15 * y:
            return new
        y = new
    return y


def chi2_isf(q: float, df: int) -> float:
    """The x with P(X > x) = q, X ~ chi-square(df), 0 < q < 1 (``scipy.stats.chi2.isf(q, df)`` within 1e-9)."""
    return 2.0 * _gamma_quantile(0.5 * df, q, upper=True)


def chi2_ppf(p: float, df: int) -> float:
    """The x with P(X <= x) = p, X ~ chi-square(df), 0 < p < 1 (``scipy.stats.chi2.ppf(p, df)`` within 1e-9)."""
    return 2.0 * _gamma_quantile(0.5 * df, p, upper=False)


def _f_log_density(x: float, dfn: float, dfd: float) -> float:
    """ln of the F(dfn, dfd) density at x > 0."""
    a, b = 0.5 * dfn, 0.5 * dfd
    log_beta = math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)
    return a * math.log(dfn / dfd) + (a - 1.0) * math.log(x) - (a + b) * math.log1p(dfn * x / dfd) - log_beta


def f_isf(q: float, dfn: float, dfd: float) -> float:
    """The x with P(X > x) = q, X ~ F(dfn, dfd), 0 < q < 1 (``scipy.stats.f.isf(q, dfn, dfd)`` within 1e-9;
    degrees of freedom may be real). Above q = 1/2 by the reciprocal, ``1 / f_isf(1 - q, dfd, dfn)``, whose tail is
    the small one: ``1 - f_sf`` would cancel near q = 1."""
    if q > 0.5:
        return 1.0 / f_isf(1.0 - q, dfd, dfn)
    upper = q < 0.5  # Newton on the log of the smaller tail, in u = ln x
    target = math.log(q if upper else 1.0 - q)
    # From the Wilson-Hilferty approximation of the chi-square(dfn) quantile over dfn (the limit of large dfd):
    # Newton converges from it as from the exact quantile, which costs more than the F quantile itself for
    # thousands of degrees of freedom (its series is as long).
    z = -NormalDist().inv_cdf(q)
    wilson_hilferty = (1.0 - 2.0 / (9.0 * dfn) + z * math.sqrt(2.0 / (9.0 * dfn))) ** 3
    u = math.log(max(wilson_hilferty, 1e-3))
    for _ in range(200):
        x = math.exp(u)
        tail = f_sf(x, dfn, dfd)
        tail = tail if upper else 1.0 - tail
        if tail <= 0.0:  # beyond the representable tail: back towards the middle
            u += -1.0 if upper else 1.0
            continue
        # d ln(tail) / du = -+ x f(x) / tail
        slope = math.exp(math.log(x) + _f_log_density(x, dfn, dfd) - math.log(tail)) * (-1.0 if upper else 1.0)
        step = (math.log(tail) - target) / slope
        step = max(min(step, 2.0), -2.0)  # at most a factor e^2 per step, far from the root
        u -= step
        if abs(step) <= _NEWTON_LAST_STEP:  # (converging quadratically: the next step would be below 1e-14)
            break
    return math.exp(u)
