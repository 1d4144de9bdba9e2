"""numpy.linalg's LAPACK routines on float64 arrays, without its Python wrappers.

The solve loop factors and solves 12 x 12 systems and batches of 7 x 7 Gram matrices a few dozen times per solve,
the motion analysis and the observability check an inverse and eigenvalues, the closed-form start an SVD, two
determinants and a least-squares solution;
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

__all__ = ["cholesky", "solve", "solve_matrices", "inv", "eigh", "svd", "det", "lstsq"]

_EPS = float(np.finfo(np.float64).eps)


def _not_positive_definite(err, flag):
    raise LinAlgError("Matrix is not positive definite")


def _singular(err, flag):
    raise LinAlgError("Singular matrix")


def _eigenvalues_not_converged(err, flag):
    raise LinAlgError("Eigenvalues did not converge")


def _svd_not_converged(err, flag):
    raise LinAlgError("SVD did not converge")


def _lstsq_not_converged(err, flag):
    raise LinAlgError("SVD did not converge in Linear Least Squares")


def cholesky(a: np.ndarray) -> np.ndarray:
    """``numpy.linalg.cholesky(a)``: the lower factor of each float64 (..., n, n) matrix."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.cholesky(a)
    with np.errstate(call=_not_positive_definite, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.cholesky_lo(a, signature="d->d")


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve(a, b)`` of a float64 (n, n) matrix and (n,) vector; of stacks, (..., n, n) and
    (..., n) (the gufunc broadcasts: numpy's ``solve(a, b[..., None])[..., 0]`` bit for bit, one LAPACK gesv per
    matrix)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    with np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.solve1(a, b, signature="dd->d")


def solve_matrices(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve(a, b)`` of float64 (..., n, n) matrices and (..., n, k) right-hand sides (``b`` of two
    or more dimensions: numpy's stack of matrices)."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    with np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.solve(a, b, signature="dd->d")


def inv(a: np.ndarray) -> np.ndarray:
    """``numpy.linalg.inv(a)`` of each float64 (..., n, n) matrix."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    with np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.inv(a, signature="d->d")


def eigh(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``numpy.linalg.eigh(a)`` (lower triangle) of a float64 symmetric (n, n) matrix: ascending eigenvalues and
    the eigenvectors as columns."""
    if _umath_linalg is None:  # pragma: no cover
        return tuple(np.linalg.eigh(a))  # type: ignore[return-value]
    with np.errstate(call=_eigenvalues_not_converged, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.eigh_lo(a, signature="d->dd")


def svd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``numpy.linalg.svd(a)`` (full matrices) of a float64 (m, n) matrix: ``(u, s, vh)``."""
    if _umath_linalg is None:  # pragma: no cover
        return tuple(np.linalg.svd(a))  # type: ignore[return-value]
    with np.errstate(call=_svd_not_converged, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return _umath_linalg.svd_f(a, signature="d->ddd")


def det(a: np.ndarray) -> float:
    """``numpy.linalg.det(a)`` of a float64 (n, n) matrix."""
    if _umath_linalg is None:  # pragma: no cover
        return float(np.linalg.det(a))
    return _umath_linalg.det(a, signature="d->d")


def lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.lstsq(a, b, rcond=None)[0]`` of a float64 (m, n) matrix (m, n > 0) and an (m,) vector.
    (numpy's own for m <= n differs only in the residuals it returns, which this does not.)"""
    m, n = a.shape
    if _umath_linalg is None or m == 0 or n == 0:  # pragma: no cover
        return np.linalg.lstsq(a, b, rcond=None)[0]
    rcond = _EPS * max(n, m)
    with np.errstate(call=_lstsq_not_converged, invalid="call", over="ignore", divide="ignore", under="ignore"):
        x = _umath_linalg.lstsq(a, b[:, None], rcond, signature="ddd->ddid")[0]
    return x[:, 0].copy()
