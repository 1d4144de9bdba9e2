"""numpy.linalg's LAPACK routines on float64 arrays, without its Python wrappers.

The solve loop factors and solves 12 x 12 systems and batches of 7 x 7 Gram matrices a few dozen times per solve;
numpy.linalg's wrappers (type dispatch, checks, wrapping) cost more than LAPACK there. These call the same gufuncs
under the same floating-point error handling, so the results are numpy's bit for bit, and a failure raises the
same ``numpy.linalg.LinAlgError``. Inputs must be float64 arrays (the engine's always are).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.linalg import LinAlgError

_umath_linalg: Any
try:  # (numpy's private module of the gufuncs; numpy.linalg itself where a numpy release moves it)
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover
    _umath_linalg = None

__all__ = ["cholesky", "solve"]


def _not_positive_definite(err, flag):
    raise LinAlgError("Matrix is not positive definite")


def _singular(err, flag):
    raise LinAlgError("Singular matrix")


def cholesky(a: np.ndarray) -> np.ndarray:
    """``numpy.linalg.cholesky(a)``: the lower factor of each float64 (..., n, n) matrix."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.cholesky(a)
    with np.errstate(call=_not_positive_definite, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.cholesky_lo(a, signature="d->d")


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve(a, b)`` of a float64 (n, n) matrix and (n,) vector."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    with np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.solve1(a, b, signature="dd->d")
