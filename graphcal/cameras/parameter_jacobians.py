"""Analytic Jacobians of the projected pixels with respect to a camera's own parameters (its intrinsics).

What refining the camera in the solve needs (:mod:`graphcal.engine.terms.intrinsics_marks`): per point,
``d pixel / d parameter`` for the parameters refined, in pixels per the parameter's unit. The formulas are derived
from the projection code of :mod:`graphcal.cameras.halcon_models` and :mod:`graphcal.cameras.pinhole` and listed
in docs/camera-models.md, section 5:

- HALCON's models, ``pixel = diag(1/sx, 1/sy) (ud, vd) + (cx, cy)`` with ``(ud, vd) = D(u, v)`` the distortion of
  the undistorted image-plane point ``(u, v) = scale (x/z, y/z)`` (perspective, scale = focus) or
  ``scale (x, y)`` (telecentric, scale = magnification):
  ``d pixel/d scale = diag(1/sx, 1/sy) J_D (u, v) / scale``, ``d pixel/d sx = (-ud / sx^2, 0)``,
  ``d pixel/d cx = (1, 0)``; the division model's closed form ``(ud, vd) = g (u, v)``,
  ``g = 2 / (1 + s)``, ``s = sqrt(1 - 4 kappa r^2)`` gives ``dg/d kappa = g^2 r^2 / s``; the polynomial model
  is defined distorted -> undistorted, ``F((ud, vd); c) = (u, v)``, so by the implicit function theorem
  ``d(ud, vd)/dc = -J_F^-1 dF/dc = -J_D dF/dc`` at the distorted point.
- OpenCV's pinhole model, ``pixel = (fx x'', fy y'') + (cx, cy)`` with ``(x'', y'') = F(x', y')`` the
  Brown-Conrady map of the normalised point: ``d pixel/d fx = (x'', 0)``, ``d pixel/d k1 = (fx x' r^2, fy y' r^2)``,
  ``d pixel/d p1 = (2 fx x' y', fy (r^2 + 2 y'^2))``, ``d pixel/d p2 = (fx (r^2 + 2 x'^2), 2 fy x' y')``.

Layout: the functions return ``(k, 2, K)`` planes (parameter, pixel coordinate, point), the solver's batch layout
(:meth:`graphcal.cameras.CameraModel.parameter_jacobian_planes`). Points that cannot be projected (behind the
camera, outside the distortion's valid field) get finite meaningless values, as ``project(check=False)`` does.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "HALCON_PARAMETERS",
    "PINHOLE_PARAMETERS",
    "division_kappa_derivative",
    "polynomial_coefficient_derivative",
    "halcon_parameter_jacobian",
    "pinhole_parameter_jacobian",
]

#: The parameters with an analytic derivative, per model family (the scale is 'focus' or 'magnification').
HALCON_PARAMETERS = {
    "division": frozenset({"focus", "magnification", "kappa", "sx", "sy", "cx", "cy"}),
    "polynomial": frozenset({"focus", "magnification", "k1", "k2", "k3", "p1", "p2", "sx", "sy", "cx", "cy"}),
}
PINHOLE_PARAMETERS = frozenset({"fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2"})


def division_kappa_derivative(u, v, kappa: float):
    """``d(ud, vd) / d kappa`` of HALCON's division model at undistorted image-plane points.

    Parameters
    ----------
    u, v : (K,) ndarray of float
        Undistorted image-plane coordinates [length unit].
    kappa : float
        Division coefficient [1 / length unit^2].

    Returns
    -------
    dud, dvd : (K,) ndarray of float
        ``(u, v) g^2 r^2 / s`` [length unit^3] (``g = 2 / (1 + s)``, ``s = sqrt(1 - 4 kappa r^2)``: the closed form
        :func:`graphcal.cameras.distortion.division_distort` projects with); outside the valid field the same
        placeholder ``s = 1`` as the projection.
    """
    r2 = u * u + v * v
    disc = 1.0 - 4.0 * kappa * r2
    if kappa > 0.0:
        disc[disc <= 0.0] = 1.0  # the projection's placeholder outside the valid field
    s = np.sqrt(disc)
    g = 2.0 / (1.0 + s)
    w = g * g * r2 / s
    return u * w, v * w


def polynomial_coefficient_derivative(name: str, ud, vd, d):
    """``d(ud, vd) / d coefficient`` of HALCON's polynomial model (distorted -> undistorted ``F``), implicitly.

    Parameters
    ----------
    name : {'k1', 'k2', 'k3', 'p1', 'p2'}
        The coefficient.
    ud, vd : (K,) ndarray of float
        Distorted image-plane coordinates [length unit] (the projection's Newton solution).
    d : tuple of four (K,) ndarray
        ``(a, b, c, e)`` of ``J_D = d(ud, vd)/d(u, v) = J_F^-1`` at those points (the projection's).

    Returns
    -------
    dud, dvd : (K,) ndarray of float
        ``-J_D dF/dc`` [length unit per coefficient unit].
    """
    a, b, c, e = d
    r2 = ud * ud + vd * vd
    if name in ("k1", "k2", "k3"):
        w = r2 if name == "k1" else r2 * r2 if name == "k2" else r2 * r2 * r2
        fu, fv = ud * w, vd * w
    elif name == "p1":  # F_u += P1 (r^2 + 2 ud^2), F_v += 2 P1 ud vd
        fu, fv = r2 + 2.0 * ud * ud, 2.0 * ud * vd
    else:  # p2: F_u += 2 P2 ud vd, F_v += P2 (r^2 + 2 vd^2)
        fu, fv = 2.0 * ud * vd, r2 + 2.0 * vd * vd
    return -(a * fu + b * fv), -(c * fu + e * fv)


def halcon_parameter_jacobian(camera, x, y, z, names) -> np.ndarray | None:
    """``d pixel / d parameter`` of a HALCON area-scan camera (:mod:`graphcal.cameras.halcon_models`).

    Parameters
    ----------
    camera : DivisionCamera, PolynomialCamera, TelecentricDivisionCamera or TelecentricPolynomialCamera
    x, y, z : (K,) ndarray of float
        Camera-frame coordinates [length unit] (may be strided views).
    names : sequence of str
        Parameter names of ``camera.parameters()``.

    Returns
    -------
    (k, 2, K) ndarray of float or None
        ``out[l, j, i] = d pixel_j(point i) / d names[l]`` [pixel per the parameter's unit]; None if a name has no
        analytic form here (the caller then differences ``with_parameters``).
    """
    family = "division" if hasattr(camera, "kappa") else "polynomial"
    scale_name = camera._scale_name
    allowed = HALCON_PARAMETERS[family] - {"focus", "magnification"} | {scale_name}
    if any(n not in allowed for n in names):
        return None
    u, v, iz, _ = camera._plane(x, y, z)
    ud, vd, d, _ = camera._distort(u, v, True)
    a, b, c, e = d
    isx, isy = camera._isx, camera._isy
    out = np.zeros((len(names), 2, u.size))
    for row, name in enumerate(names):
        px, py = out[row]
        if name == scale_name:
            # d(u, v)/d scale = (x/z, y/z) (perspective) or (x, y) (telecentric)
            du, dv = (x, y) if iz is None else (x * iz, y * iz)
            np.multiply(a * du + b * dv, isx, out=px)
            np.multiply(c * du + e * dv, isy, out=py)
        elif name == "cx":
            px[:] = 1.0
        elif name == "cy":
            py[:] = 1.0
        elif name == "sx":
            np.multiply(ud, -isx * isx, out=px)
        elif name == "sy":
            np.multiply(vd, -isy * isy, out=py)
        else:
            if family == "division":
                dud, dvd = division_kappa_derivative(u, v, camera.kappa)
            else:
                dud, dvd = polynomial_coefficient_derivative(name, ud, vd, d)
            np.multiply(dud, isx, out=px)
            np.multiply(dvd, isy, out=py)
    return out


def pinhole_parameter_jacobian(camera, x, y, z, names) -> np.ndarray | None:
    """``d pixel / d parameter`` of OpenCV's pinhole camera (:class:`graphcal.cameras.PinholeCamera`).

    Parameters
    ----------
    camera : PinholeCamera
    x, y, z : (K,) ndarray of float
        Camera-frame coordinates (any length unit; may be strided views).
    names : sequence of str
        Names among ``fx, fy, cx, cy, k1, k2, k3, p1, p2``.

    Returns
    -------
    (k, 2, K) ndarray of float or None
        As :func:`halcon_parameter_jacobian`, pixels per the parameter's unit (fx, fy, cx, cy in pixels, the
        distortion coefficients unitless); None for any other name.
    """
    if any(n not in PINHOLE_PARAMETERS for n in names):
        return None
    zok = z > 0.0
    iz = 1.0 / (z if np.logical_and.reduce(zok) else np.where(zok, z, 1.0))  # (the projection's placeholder behind)
    xn = x * iz
    yn = y * iz
    r2 = xn * xn + yn * yn
    xy2 = 2.0 * xn * yn
    fx, fy = camera.fx, camera.fy
    k1, k2, k3, p1, p2 = camera.k1, camera.k2, camera.k3, camera.p1, camera.p2
    # Terms two parameters share, each formed once (the same operations in the same order as each would form it:
    # the same bits): the radial factor, r^2 + 2 x'^2, r^2 + 2 y'^2, r^4.
    shared: dict = {}

    def term(key: str) -> np.ndarray:
        if key not in shared:
            if key == "radial":
                shared[key] = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            elif key == "rx":
                shared[key] = r2 + 2.0 * xn * xn
            elif key == "ry":
                shared[key] = r2 + 2.0 * yn * yn
            else:  # r4
                shared[key] = r2 * r2
        return shared[key]

    # (Without distortion x'' = x', y'' = y': the radial factor is 1 and the tangential terms 0, exactly.)
    undistorted = not (k1 or k2 or k3 or p1 or p2)
    out = np.empty((len(names), 2, xn.size))
    for row, name in enumerate(names):
        px, py = out[row]
        if name == "fx":  # x'' = x' R + 2 p1 x' y' + p2 (r^2 + 2 x'^2)
            if undistorted:
                px[:] = xn
            else:
                np.multiply(xn, term("radial"), out=px)
                px += p1 * xy2 + p2 * term("rx")
            py.fill(0.0)
        elif name == "fy":  # y'' = y' R + p1 (r^2 + 2 y'^2) + 2 p2 x' y'
            px.fill(0.0)
            if undistorted:
                py[:] = yn
            else:
                np.multiply(yn, term("radial"), out=py)
                py += p1 * term("ry") + p2 * xy2
        elif name == "cx":
            px.fill(1.0)
            py.fill(0.0)
        elif name == "cy":
            px.fill(0.0)
            py.fill(1.0)
        elif name in ("k1", "k2", "k3"):
            w = r2 if name == "k1" else term("r4") if name == "k2" else term("r4") * r2
            np.multiply(xn, fx * w, out=px)
            np.multiply(yn, fy * w, out=py)
        elif name == "p1":
            np.multiply(xy2, fx, out=px)
            np.multiply(term("ry"), fy, out=py)
        else:  # p2
            np.multiply(term("rx"), fx, out=px)
            np.multiply(xy2, fy, out=py)
    return out
