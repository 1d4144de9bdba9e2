"""Distortion kernels: the Brown-Conrady map and its Newton inverse, HALCON's division and polynomial models.

Each kernel works on whole columns of image-plane coordinates with hand-written in-place arithmetic (no per-point
Python, no einsum): ``project_with_jacobian`` is the solver's inner loop. Coordinates are in the image plane's
length unit (HALCON: metres on the sensor; OpenCV: normalised x/z, y/z). The formulas, the valid fields and the
Newton tolerance are in docs/camera-models.md (sections 2-4).

A distortion ``(u, v) -> (ud, vd)`` returns ``ud, vd, d, valid``: ``d`` is None or the four (N,) arrays
``(a, b, c, e)`` of ``d(ud, vd)/d(u, v) = [[a, b], [c, e]]`` (arrays the caller may overwrite; ``b`` may be
``c``), ``valid`` is None when every point is inside the valid field, else an (N,) bool mask. Points outside get
finite placeholder values, never NaN.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "NEWTON_TOLERANCE",
    "NEWTON_MAX_ITERATIONS",
    "FOLD_MARGIN",
    "brown_into",
    "brown",
    "fold_radius",
    "brown_inverse",
    "identity_distortion",
    "division_valid",
    "division_distort",
    "division_undistort",
    "polynomial_fold",
    "polynomial_valid",
    "polynomial_distort",
    "polynomial_undistort",
]

#: Newton iterations (polynomial projection, OpenCV back-projection) stop when the last step is at most this
#: fraction of the image-plane half-diagonal (the distance of the farthest image corner from the principal
#: point, in image-plane units). For a 1000-pixel image that is about 1e-9 pixel.
NEWTON_TOLERANCE = 1e-12
#: Points whose Newton iteration has not met the tolerance after this many steps are outside the valid field.
NEWTON_MAX_ITERATIONS = 30
#: Fraction of the fold radius up to which the polynomial models count as valid: at the fold the Jacobian is
#: singular and beyond it the mapping is no longer one-to-one.
FOLD_MARGIN = 0.999


# =============================================================================================== Brown-Conrady


def brown_into(x, y, k1, k2, k3, a, b, buf):
    """The Brown-Conrady map ``F(x, y)`` and its symmetric Jacobian ``[[j11, j12], [j12, j22]]``, into buffers.

    ``F_x = x R + a (r^2 + 2 x^2) + 2 b x y`` and ``F_y = y R + 2 a x y + b (r^2 + 2 y^2)`` with
    ``R = 1 + k1 r^2 + k2 r^4 + k3 r^6``. HALCON's polynomial model (distorted -> undistorted) is ``F`` with
    ``(a, b) = (P1, P2)``; OpenCV's distortion (undistorted -> distorted) is ``F`` with ``(a, b) = (p2, p1)``.
    All arithmetic writes into ``buf``: this is the inner loop of the polynomial projection, and fresh
    temporaries cost more than the arithmetic.

    Parameters
    ----------
    x, y : (N,) ndarray of float
        Points of the plane the map starts from (HALCON: distorted image plane [length unit]; OpenCV: normalised
        undistorted coordinates x/z, y/z).
    k1, k2, k3, a, b : float
        Radial coefficients (1/unit^2, 1/unit^4, 1/unit^6) and decentring coefficients (1/unit).
    buf : (9, N) ndarray of float
        Scratch block; rows 0..4 receive the results.

    Returns
    -------
    fx, fy, j11, j12, j22 : (N,) ndarray of float
        ``F(x, y)`` and the Jacobian entries (views of ``buf``'s rows 0..4).
    """
    fx, fy, j11, j12, j22, r2, rad, d2, t = buf
    np.multiply(x, x, out=j11)  # x^2, until j11 is formed
    np.multiply(y, y, out=j22)  # y^2
    np.multiply(x, y, out=j12)  # x y
    np.add(j11, j22, out=r2)
    # R = 1 + r2 (k1 + r2 (k2 + r2 k3)),  2 dR/d(r^2) = 2 k1 + r2 (4 k2 + 6 k3 r2)
    np.multiply(r2, k3, out=rad)
    rad += k2
    rad *= r2
    rad += k1
    rad *= r2
    rad += 1.0
    np.multiply(r2, 6.0 * k3, out=d2)
    d2 += 4.0 * k2
    d2 *= r2
    d2 += 2.0 * k1
    np.multiply(x, rad, out=fx)
    np.multiply(y, rad, out=fy)
    if a or b:
        np.multiply(j11, 2.0, out=t)
        t += r2
        t *= a
        fx += t  # a (r^2 + 2 x^2)
        np.multiply(j12, 2.0 * b, out=t)
        fx += t  # 2 b x y
        np.multiply(j22, 2.0, out=t)
        t += r2
        t *= b
        fy += t  # b (r^2 + 2 y^2)
        np.multiply(j12, 2.0 * a, out=t)
        fy += t  # 2 a x y
    # j11 = R + 2 R' x^2 + 6 a x + 2 b y,  j22 = R + 2 R' y^2 + 2 a x + 6 b y,  j12 = 2 R' x y + 2 (a y + b x)
    j11 *= d2
    j11 += rad
    j22 *= d2
    j22 += rad
    j12 *= d2
    if a or b:
        np.multiply(x, 6.0 * a, out=t)
        j11 += t
        np.multiply(y, 2.0 * b, out=t)
        j11 += t
        np.multiply(x, 2.0 * a, out=t)
        j22 += t
        np.multiply(y, 6.0 * b, out=t)
        j22 += t
        np.multiply(y, 2.0 * a, out=t)
        j12 += t
        np.multiply(x, 2.0 * b, out=t)
        j12 += t
    return fx, fy, j11, j12, j22


def brown(x, y, k1, k2, k3, a, b):
    """:func:`brown_into` with a fresh buffer.

    Parameters
    ----------
    x, y : (N,) ndarray of float
        As :func:`brown_into`.
    k1, k2, k3, a, b : float
        As :func:`brown_into`.

    Returns
    -------
    fx, fy, j11, j12, j22 : (N,) ndarray of float
        ``F(x, y)`` and its Jacobian entries.
    """
    return brown_into(x, y, k1, k2, k3, a, b, np.empty((9, x.size)))


# (A camera refined or differenced over its other parameters keeps its radial coefficients: its fold is the same.)
@functools.lru_cache(maxsize=256)
def fold_radius(k1: float, k2: float, k3: float) -> float:
    """Smallest radius ``r > 0`` where the radial map ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` stops increasing.

    Parameters
    ----------
    k1, k2, k3 : float
        Radial coefficients [1/unit^2, 1/unit^4, 1/unit^6].

    Returns
    -------
    float
        The smallest positive root ``rho = r^2`` of ``1 + 3 k1 rho + 5 k2 rho^2 + 7 k3 rho^3``, as a radius
        ``sqrt(rho)`` [unit]; ``inf`` if the map increases for ever.
    """
    roots = np.roots([7.0 * k3, 5.0 * k2, 3.0 * k1, 1.0]) if (k1 or k2 or k3) else np.array([])
    rho = [r.real for r in np.atleast_1d(roots) if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)) and r.real > 0]
    return math.sqrt(min(rho)) if rho else math.inf


def brown_inverse(tx, ty, coeffs, tol: float, start_limit: float):
    """Solve ``F(x, y) = (tx, ty)`` for (x, y) by Newton's method, vectorised over all points.

    Parameters
    ----------
    tx, ty : (N,) ndarray of float
        Targets (the plane the map ends in, same unit as x, y of :func:`brown_into`).
    coeffs : tuple
        ``(k1, k2, k3, a, b)`` of :func:`brown`.
    tol : float
        A point has converged when its last Newton step is at most ``tol`` in both coordinates (absolute,
        same unit as tx); at most NEWTON_MAX_ITERATIONS steps.
    start_limit : float
        The start value (see the code), pulled in to at most this radius (inside the fold) so that the
        iteration starts on the invertible side of the map.

    Returns
    -------
    x, y, j11, j12, j22, converged
        The solution, the Jacobian of F at it and whether each point met the tolerance. The Jacobian is the one
        of the last Newton evaluation, at most ``tol`` away from the solution (a relative error of about
        NEWTON_TOLERANCE). Points that did not converge get finite placeholders (the target, identity Jacobian).
    """
    k1, k2, k3, a, b = coeffs
    n = tx.size
    # Start at the radial-only fixed-point step t / R(|t|^2) (saves about one Newton step), or at t itself
    # where R is small or negative (strong distortion).
    r2 = tx * tx
    r2 += ty * ty
    rad = r2 * k3
    rad += k2
    rad *= r2
    rad += k1
    rad *= r2
    rad += 1.0
    rad[rad < 0.5] = 1.0
    x = tx / rad
    y = ty / rad
    if math.isfinite(start_limit):
        r2 = x * x + y * y
        lim2 = start_limit * start_limit
        far = r2 > lim2
        if far.any():
            scale = np.sqrt(lim2 / r2[far])
            x[far] *= scale
            y[far] *= scale
    buf = np.empty((9, n))
    j11, j12, j22 = buf[2], buf[3], buf[4]  # the Jacobian of the last evaluation of every point
    converged = np.zeros(n, dtype=bool)
    active = None  # None: all points; else the indices still iterating
    xa, ya, txa, tya = x, y, tx, ty
    with np.errstate(all="ignore"):
        for it in range(NEWTON_MAX_ITERATIONS):
            fx, fy, b11, b12, b22 = brown_into(xa, ya, k1, k2, k3, a, b, buf)
            if active is not None:
                j11[active] = b11
                j12[active] = b12
                j22[active] = b22
            _, _, _, _, _, det, dx, dy, tmp = buf
            ex = np.subtract(txa, fx, out=fx)
            ey = np.subtract(tya, fy, out=fy)
            np.multiply(b11, b22, out=det)
            np.multiply(b12, b12, out=tmp)
            det -= tmp
            np.multiply(b22, ex, out=dx)
            np.multiply(b12, ey, out=tmp)
            dx -= tmp
            dx /= det
            np.multiply(b11, ey, out=dy)
            np.multiply(b12, ex, out=tmp)
            dy -= tmp
            dy /= det
            xa += dx
            ya += dy
            np.abs(dx, out=dx)
            np.abs(dy, out=dy)
            np.maximum(dx, dy, out=dx)
            ok = dx <= tol  # False for NaN
            if active is None:
                converged = ok
                if ok.all():
                    break
                if it >= 2 and (ok.mean() > 0.5 or it >= 5):
                    # Most points are done: iterate on the stragglers only (x, y already hold every point).
                    active = np.flatnonzero(~ok)
                    xa, ya, txa, tya = x[active], y[active], tx[active], ty[active]
                    j11, j12, j22 = j11.copy(), j12.copy(), j22.copy()
                    buf = np.empty((9, active.size))
            else:
                x[active] = xa
                y[active] = ya
                if ok.all():
                    converged[active] = True
                    break
                converged[active[ok]] = True
                keep = ~ok
                active = active[keep]
                xa, ya, txa, tya = xa[keep], ya[keep], txa[keep], tya[keep]
                buf = np.empty((9, active.size))
        if not converged.all():
            converged &= np.isfinite(x) & np.isfinite(y)
            bad = ~converged
            x[bad] = tx[bad]
            y[bad] = ty[bad]
            j11[bad] = 1.0
            j12[bad] = 0.0
            j22[bad] = 1.0
    return x, y, j11, j12, j22, converged


def identity_distortion(u, v, jac: bool):
    """No distortion: ``(u, v, d, None)`` with ``d`` the identity Jacobian, or None without ``jac``.

    Parameters
    ----------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    jac : bool
        Also return the Jacobian.

    Returns
    -------
    ud, vd, d, valid
        ``u``, ``v`` themselves, ``(ones, zeros, zeros, ones)`` or None, and None (all valid).
    """
    if not jac:
        return u, v, None, None
    zero = np.zeros_like(u)
    return u, v, (np.ones_like(u), zero, zero, np.ones_like(u)), None


# =============================================================================================== division model
def division_valid(u, v, kappa: float):
    """Which undistorted image-plane points the division model can distort: ``1 - 4 kappa r^2 > 0``.

    Parameters
    ----------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    kappa : float
        Division coefficient [1 / length unit^2].

    Returns
    -------
    (N,) ndarray of bool or None
        None when every point is valid (always for kappa <= 0).
    """
    if kappa <= 0.0:
        return None
    ok = 1.0 - 4.0 * kappa * (u * u + v * v) > 0.0
    return None if ok.all() else ok


def division_distort(u, v, kappa: float, jac: bool):
    """HALCON's division model, undistorted -> distorted: ``ud = 2 u / (1 + sqrt(1 - 4 kappa r^2))``.

    Parameters
    ----------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    kappa : float
        Division coefficient [1 / length unit^2]; negative = barrel.
    jac : bool
        Also return ``d(ud, vd)/d(u, v)``.

    Returns
    -------
    ud, vd, d, valid
        As the module's docstring says; points outside the valid field get the placeholder ``sqrt(...) = 1``.
    """
    k = kappa
    if k == 0.0:
        return identity_distortion(u, v, jac)
    r2 = u * u
    t = v * v
    r2 += t
    disc = np.multiply(r2, -4.0 * k, out=r2)
    disc += 1.0
    ok = None
    if k > 0.0:
        okm = disc > 0.0
        if not okm.all():
            ok = okm
            disc[~okm] = 1.0  # finite placeholder outside the valid field
    s = np.sqrt(disc, out=disc)
    g = s + 1.0
    np.divide(2.0, g, out=g)  # g(r^2) = 2 / (1 + sqrt(1 - 4 k r^2))
    ud = g * u
    vd = g * v
    if not jac:
        return ud, vd, None, ok
    # 2 dg/d(r^2) = 2 k g^2 / s
    gp2 = np.multiply(g, g, out=t)
    gp2 *= 2.0 * k
    gp2 /= s
    uv = u * v
    uv *= gp2
    a = np.multiply(u, u, out=s)
    a *= gp2
    a += g
    e = v * v
    e *= gp2
    e += g
    return ud, vd, (a, uv, uv, e), ok


def division_undistort(ud, vd, kappa: float):
    """HALCON's division model, distorted -> undistorted: ``u = ud / (1 + kappa rd^2)``.

    Parameters
    ----------
    ud, vd : (N,) ndarray of float
        Distorted image-plane coordinates [length unit].
    kappa : float
        Division coefficient [1 / length unit^2].

    Returns
    -------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates (placeholder 0-distortion values where not valid).
    valid : (N,) ndarray of bool or None
        ``|kappa| rd^2 < 1``; None when every point is valid.
    """
    k = kappa
    if k == 0.0:
        return ud, vd, None
    kr2 = k * (ud * ud + vd * vd)
    # |kappa| r_d^2 < 1: for kappa < 0, 1 + kappa r^2 > 0; for kappa > 0, the distorted point lies on the
    # branch that the closed-form projection returns (beyond it, projecting back gives another pixel).
    okm = np.abs(kr2) < 1.0
    ok = None if okm.all() else okm
    if ok is not None:
        kr2 = np.where(okm, kr2, 0.0)
    w = 1.0 / (1.0 + kr2)
    return ud * w, vd * w, ok


# =============================================================================================== polynomial model
def polynomial_fold(k1: float, k2: float, k3: float) -> tuple[float, float]:
    """The fold of HALCON's polynomial model, on both image planes.

    Parameters
    ----------
    k1, k2, k3 : float
        Radial coefficients [1/unit^2, 1/unit^4, 1/unit^6] of the distorted -> undistorted map.

    Returns
    -------
    fold_d : float
        Distorted-plane radius of the fold (:func:`fold_radius`) [unit]; inf if there is none.
    fold_u : float
        Undistorted-plane radius of ``FOLD_MARGIN`` times the fold [unit]; inf if there is none.
    """
    fold = fold_radius(k1, k2, k3)
    if not math.isfinite(fold):
        return fold, math.inf
    rd = FOLD_MARGIN * fold
    rho = rd * rd
    return fold, rd * (1.0 + rho * (k1 + rho * (k2 + rho * k3)))


def polynomial_valid(u, v, fold_u: float):
    """Which undistorted image-plane points lie inside the polynomial model's field (the cheap radial test).

    Parameters
    ----------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    fold_u : float
        The undistorted radius limit of :func:`polynomial_fold` [length unit].

    Returns
    -------
    (N,) ndarray of bool or None
        ``u^2 + v^2 < fold_u^2``; None when every point is valid.
    """
    if not math.isfinite(fold_u):
        return None
    ok = u * u + v * v < fold_u * fold_u
    return None if ok.all() else ok


def polynomial_distort(u, v, coeffs: tuple, fold_d: float, tol: float, jac: bool):
    """HALCON's polynomial model, undistorted -> distorted, by the Newton inverse of the Brown-Conrady map.

    Parameters
    ----------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    coeffs : tuple of float
        ``(K1, K2, K3, P1, P2)`` [1/unit^2, 1/unit^4, 1/unit^6, 1/unit, 1/unit].
    fold_d : float
        Distorted-plane fold radius of :func:`polynomial_fold` [length unit].
    tol : float
        Newton tolerance [length unit] (NEWTON_TOLERANCE times the image-plane half-diagonal).
    jac : bool
        Also return ``d(ud, vd)/d(u, v)`` (the inverse of the map's Jacobian).

    Returns
    -------
    ud, vd, d, valid
        As the module's docstring says: valid where Newton converged inside ``FOLD_MARGIN`` of the fold with a
        positive Jacobian determinant.
    """
    if not any(coeffs):
        return identity_distortion(u, v, jac)
    ud, vd, j11, j12, j22, conv = brown_inverse(u, v, coeffs, tol, FOLD_MARGIN * fold_d)
    okm = conv
    if math.isfinite(fold_d):
        okm = okm & (ud * ud + vd * vd < (FOLD_MARGIN * fold_d) ** 2)
    det = j11 * j22 - j12 * j12
    okm = okm & (det > 0.0)
    ok = None if okm.all() else okm
    if not jac:
        return ud, vd, None, ok
    if ok is not None:
        # Finite placeholder Jacobians outside the valid field.
        j11 = np.where(okm, j11, 1.0)
        j12 = np.where(okm, j12, 0.0)
        j22 = np.where(okm, j22, 1.0)
        det = np.where(okm, det, 1.0)
    # d(distorted)/d(undistorted) = inverse of the Jacobian of the distorted -> undistorted map.
    idet = np.divide(1.0, det, out=det)
    a = np.multiply(j22, idet, out=j22)
    b = np.multiply(j12, idet, out=j12)
    np.negative(b, out=b)
    e = np.multiply(j11, idet, out=j11)
    return ud, vd, (a, b, b, e), ok


def polynomial_undistort(ud, vd, coeffs: tuple, fold_d: float):
    """HALCON's polynomial model, distorted -> undistorted (the Brown-Conrady map itself).

    Parameters
    ----------
    ud, vd : (N,) ndarray of float
        Distorted image-plane coordinates [length unit].
    coeffs : tuple of float
        ``(K1, K2, K3, P1, P2)``.
    fold_d : float
        Distorted-plane fold radius of :func:`polynomial_fold` [length unit].

    Returns
    -------
    u, v : (N,) ndarray of float
        Undistorted image-plane coordinates.
    valid : (N,) ndarray of bool or None
        Inside ``FOLD_MARGIN`` of the fold with a positive Jacobian determinant; None when every point is.
    """
    if not any(coeffs):
        return ud, vd, None
    u, v, j11, j12, j22 = brown(ud, vd, *coeffs)
    okm = j11 * j22 - j12 * j12 > 0.0
    if math.isfinite(fold_d):
        okm &= ud * ud + vd * vd < (FOLD_MARGIN * fold_d) ** 2
    ok = None if okm.all() else okm
    return u, v, ok
