"""graphcal._distributions (the incomplete gamma and beta functions in plain Python) against scipy.stats, over the
arguments the statistical tests pass and the edge values a caller can reach.

The bound: 1e-9 relative, for values above 1e-250. The prefactor ``exp(a ln x - x - lgamma(a))`` loses about 1e-16
of ``a ln x`` to cancellation (3e-10 relative at 2e5 degrees of freedom; scipy uses Temme's series there); below
1e-250 scipy's own values lose digits in the subnormal range or underflow to 0, and no test decides anything there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from graphcal._distributions import chi2_isf, chi2_ppf, chi2_sf, f_isf, f_sf

_RTOL = 1e-9
_FLOOR = 1e-250


def _close(ours: float, theirs: float) -> bool:
    if theirs < _FLOOR:
        return ours < _FLOOR * 1e10 and theirs < _FLOOR * 1e10  # both in the far tail
    return abs(ours - theirs) <= _RTOL * abs(theirs)


def test_the_same_values_as_scipy_stats():
    rng = np.random.default_rng(17)
    for _ in range(3000):
        k, d = int(rng.integers(1, 300)), int(rng.integers(1, 20000))
        x, q = float(rng.exponential(rng.choice([0.1, 3.0, 300.0]))), float(rng.uniform(1e-12, 1.0))
        assert _close(f_sf(x, k, d), float(stats.f.sf(x, k, d))), (x, k, d)
        assert _close(chi2_sf(x, k), float(stats.chi2.sf(x, k))), (x, k)
        assert _close(chi2_isf(q, k), float(stats.chi2.isf(q, k))), (q, k)
        assert _close(chi2_ppf(q, k), float(stats.chi2.ppf(q, k))), (q, k)


def test_large_degrees_of_freedom_as_the_budget_meets_them():
    # 1000 images of 100 marks: F tests with 2e5 residual degrees of freedom, chi-square with 1e4.
    for x, dfn, dfd in ((1.0, 6, 200_000), (1.2, 300, 200_000), (0.9, 3000, 200_000), (50.0, 6, 100)):
        assert _close(f_sf(x, dfn, dfd), float(stats.f.sf(x, dfn, dfd))), (x, dfn, dfd)
    for x, k in ((1e4, 10_000), (1.1e4, 10_000), (500.0, 6), (1e-5, 1)):
        assert _close(chi2_sf(x, k), float(stats.chi2.sf(x, k))), (x, k)


def test_edge_values_as_scipy_stats():
    for x in (0.0, -1.0, -0.0, math.inf):
        assert f_sf(x, 3, 10) == float(stats.f.sf(x, 3, 10))
        assert chi2_sf(x, 6) == float(stats.chi2.sf(x, 6))
    assert math.isnan(f_sf(math.nan, 3, 10)) and math.isnan(chi2_sf(math.nan, 6))
    assert _close(chi2_ppf(0.5, 6), float(stats.chi2.ppf(0.5, 6))) and 5.3 < chi2_ppf(0.5, 6) < 5.4  # chi2(6)'s median


def test_closed_forms():
    # Independent of scipy: chi-square(2) has sf exp(-x/2), chi-square(6) exp(-y)(1 + y + y^2/2) with y = x/2, and
    # F(2, 2) has sf 1 / (1 + x).
    for x in (0.01, 1.0, 7.5, 40.0, 900.0):
        y = x / 2
        assert math.isclose(chi2_sf(x, 2), math.exp(-y), rel_tol=1e-13)
        assert math.isclose(chi2_sf(x, 6), math.exp(-y) * (1 + y + y * y / 2), rel_tol=1e-12)
        assert math.isclose(f_sf(x, 2, 2), 1 / (1 + x), rel_tol=1e-13)
        assert math.isclose(chi2_isf(math.exp(-y), 2), x, rel_tol=1e-12)


def test_the_f_quantile_as_scipy_stats():
    # The per-image test's power (graphcal.detectable): quantiles at the test's level and at its power, for the
    # degrees of freedom a few to a thousand images give.
    rng = np.random.default_rng(5)
    for _ in range(600):
        k, d = int(rng.integers(1, 3000)), int(rng.integers(1, 200000))
        q = float(rng.choice([0.01, 0.5, 0.9, 0.999, 1.0 - 1e-6, 1.0 - 1e-10, rng.uniform(1e-8, 1.0)]))
        assert _close(f_isf(q, k, d), float(stats.f.isf(q, k, d))), (q, k, d)
    # Near q = 1 (a review: 1 - f_sf cancelled, 15 % off at 1 - 1e-6): against scipy's lower-tail quantile.
    for q, k, d in ((1.0 - 1e-6, 1, 20000), (1.0 - 1e-12, 1, 2000), (1.0 - 1e-12, 20000, 2000)):
        assert _close(f_isf(q, k, d), float(stats.f.ppf(1.0 - q, k, d))), (q, k, d)
