"""The refined camera of a calibration and how far it moved from the camera it was given.

When a calibration refines the camera's parameters (``refine_intrinsics=``, or the error models ``intrinsics`` and
``intrinsics+per-image`` that :func:`graphcal.calibrate` chooses on its own), the calibrated poses hold with the
refined camera, not with the given one. This module builds that camera (:func:`refined_camera`), lists each refined
parameter's change (:func:`camera_changes`) and says which changes are far beyond what a camera calibration's error
would be (:func:`camera_file_mismatch`), the rule of docs/quality.md, "A camera file that does not describe the
camera":

* a focal length (``fx``, ``fy``, ``focus``, ``magnification``) that moved by more than
  :data:`FOCAL_PERCENT` % and by more than :data:`SIGMAS` of its refined standard deviation;
* a principal-point coordinate (``cx``, ``cy``, pixels) that moved by more than :data:`PRINCIPAL_PIXELS` px and by
  more than :data:`SIGMAS` of its standard deviation;
* any parameter that came with a prior sigma (``intrinsics_sigmas=``, a camera calibration's own sigmas) and moved by
  more than :data:`PRIOR_SIGMAS` of it.

Units are each parameter's own: pixels for ``fx fy cx cy``, metres for ``focus``, none for OpenCV's distortion
coefficients and the magnification, HALCON's (1/m^2, ...; metres on the image plane) for its distortion
coefficients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from graphcal.cameras import PinholeCamera

__all__ = [
    "FOCAL_PERCENT",
    "PRINCIPAL_PIXELS",
    "SIGMAS",
    "PRIOR_SIGMAS",
    "ParameterChange",
    "refined_camera",
    "camera_changes",
    "camera_file_mismatch",
    "describe_changes",
    "describe_mismatch",
    "MISMATCH",
    "mismatch_diagnostic",
]

#: The diagnostic's code (docs/quality.md, "A camera file that does not describe the camera").
MISMATCH = "camera-file-mismatch"
_LIBRARY_SOURCE = "The camera given"
_LIBRARY_REFINED = (
    "(result.camera; graphcal.io.camera_exports.write_refined_camera(folder, result.camera, header) writes it as "
    "HALCON and OpenCV files)"
)

#: A focal length that changed by more than this many percent (and by more than SIGMAS) is not the camera's.
FOCAL_PERCENT = 2.0
#: A principal point that moved by more than this many pixels (and by more than SIGMAS) is not the camera's.
PRINCIPAL_PIXELS = 20.0
#: ... and the change must be this many of its own refined standard deviations: the images prove it.
SIGMAS = 5.0
#: A parameter given with a prior sigma that moved by more than this many of them contradicts its calibration.
PRIOR_SIGMAS = 10.0

_FOCAL = ("fx", "fy", "focus", "magnification")
_PRINCIPAL = ("cx", "cy")
_PIXELS = ("fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class ParameterChange:
    """One refined camera parameter: given and refined value, in the parameter's own unit.

    Attributes
    ----------
    name : str
        The parameter (``fx``, ``cx``, ``k1``, ... for a pinhole camera; ``focus``, ``kappa``, ... for HALCON's).
    unit : str
        ``'px'``, ``'m'``, HALCON's distortion units (``'1/m^2'``, ...) or ``''`` (unitless: OpenCV's distortion
        coefficients, a magnification).
    given, refined, sigma : float
        The camera file's value, the refined value and its standard deviation (the result's covariance).
    prior_sigma : float or None
        The sigma the camera came with (``intrinsics_sigmas=``), if any.
    far : bool
        The change is far beyond a camera calibration's error (the module's rule).
    """

    name: str
    unit: str
    given: float
    refined: float
    sigma: float
    prior_sigma: float | None = None
    far: bool = False

    @property
    def change(self) -> float:
        """refined - given, the parameter's unit."""
        return self.refined - self.given

    @property
    def change_percent(self) -> float | None:
        """The change in percent of the given value (None when the given value is 0)."""
        return None if self.given == 0 else 100.0 * self.change / abs(self.given)

    @property
    def change_sigmas(self) -> float | None:
        """The change in refined standard deviations (None when the sigma is 0 or not finite)."""
        ok = math.isfinite(self.sigma) and self.sigma > 0
        return self.change / self.sigma if ok else None

    def as_dict(self) -> dict:
        """JSON values: name, unit, given, refined, sigma, prior_sigma, change, change_sigmas, change_percent, far."""
        return {
            "name": self.name,
            "unit": self.unit,
            "given": self.given,
            "refined": self.refined,
            "sigma": self.sigma if math.isfinite(self.sigma) else None,
            "prior_sigma": self.prior_sigma,
            "change": self.change,
            "change_sigmas": self.change_sigmas,
            "change_percent": self.change_percent,
            "far": self.far,
        }

    def words(self) -> str:
        """``fx 695.9 -> 601.9 px (-13.5 %, +- 2)``: focus in mm, the percent for focal lengths only."""
        scale, unit = (1000.0, "mm") if self.unit == "m" else (1.0, self.unit)
        unit = f" {unit}" if unit else ""
        pct = self.change_percent if self.name in _FOCAL else None  # a percentage of a pixel position says nothing
        parts = ([f"{pct:+.3g} %"] if pct is not None else []) + [f"+- {scale * self.sigma:.2g}"]
        return f"{self.name} {scale * self.given:.6g} -> {scale * self.refined:.6g}{unit} ({', '.join(parts)})"


# HALCON's distortion coefficients act on image-plane metres (the problem's length unit); OpenCV's are unitless.
_HALCON_UNITS = {"kappa": "1/m^2", "k1": "1/m^2", "k2": "1/m^4", "k3": "1/m^6", "p1": "1/m", "p2": "1/m"}


def _unit(name: str, halcon: bool) -> str:
    if name in _PIXELS:
        return "px"
    if name == "focus":
        return "m"
    return _HALCON_UNITS.get(name, "") if halcon else ""


def _far(name: str, given: float, change: float, sigma: float, prior: float | None) -> bool:
    if prior is not None and abs(change) > PRIOR_SIGMAS * prior:
        return True
    proven = math.isfinite(sigma) and abs(change) > SIGMAS * sigma
    if name in _FOCAL and given != 0:
        return proven and 100.0 * abs(change / given) > FOCAL_PERCENT
    if name in _PRINCIPAL:
        return proven and abs(change) > PRINCIPAL_PIXELS
    return False


def camera_changes(result) -> list[ParameterChange]:
    """Each refined parameter's change, in the order the calibration refined them; empty when none was refined.

    Parameters
    ----------
    result : graphcal.Result
        ``result.refined_intrinsics`` holds the given (start) and refined values and their sigmas.
    """
    refined = result.refined_intrinsics
    if refined is None:
        return []
    changes = []
    camera = getattr(result, "camera", None)
    halcon = camera is not None and not isinstance(camera, PinholeCamera)
    for name in refined.names:
        given, value = float(refined.start[name]) + 0.0, float(refined.refined[name]) + 0.0  # + 0.0: no '-0
        sigma = float(refined.standard_deviations.get(name, math.nan))
        prior = refined.prior_sigmas.get(name)
        prior = None if prior is None else float(prior)
        far = _far(name, given, value - given, sigma, prior)
        changes.append(ParameterChange(name, _unit(name, halcon), given, value, sigma, prior, far))
    return changes


def camera_file_mismatch(changes: list[ParameterChange]) -> list[ParameterChange]:
    """The changes far beyond a camera calibration's error (the module's rule), in the calibration's order."""
    return [c for c in changes if c.far]


def _size(change: ParameterChange) -> float:
    z = change.change_sigmas
    return abs(z) if z is not None else 0.0


def describe_changes(changes: list[ParameterChange], count: int = 5) -> str:
    """The changes in words, ``count`` at most: the far ones first, then the focal lengths and the principal point
    (in the calibration's order), then the distortion coefficients by their change in sigmas."""
    far = [c for c in changes if c.far]
    main = [c for c in changes if not c.far and c.name in _FOCAL + _PRINCIPAL]
    rest = sorted((c for c in changes if not c.far and c.name not in _FOCAL + _PRINCIPAL), key=_size, reverse=True)
    ordered = far + main + rest
    text = ", ".join(c.words() for c in ordered[:count])
    if len(ordered) > count:
        text += f" (and {len(ordered) - count} more in result.json)"
    return text


def describe_mismatch(far: list[ParameterChange]) -> str:
    """``fx 13.5 % off, fy 13.5 % off`` (a principal point in pixels, a prior-sigma breach in sigmas)."""
    parts = []
    for c in far:
        if c.name in _PRINCIPAL:
            parts.append(f"{c.name} {abs(c.change):.3g} px off")
        elif c.change_percent is not None and c.name in _FOCAL:
            parts.append(f"{c.name} {abs(c.change_percent):.3g} % off")
        elif c.prior_sigma:  # only the prior rule names other parameters
            parts.append(f"{c.name} off by {abs(c.change) / c.prior_sigma:.3g} of its given sigmas")
        else:
            parts.append(f"{c.name} off")
    return ", ".join(parts)


def refined_camera(result):
    """The camera the result's poses hold with when it refined the camera (``result.camera``); None otherwise."""
    return None if result.refined_intrinsics is None else result.camera


def mismatch_diagnostic(result, source: str = _LIBRARY_SOURCE, written: str | None = None):
    """'camera-file-mismatch' (a warning): the refined camera moved far beyond a camera calibration's error from the
    camera given (:func:`camera_file_mismatch`); None otherwise.

    ``source`` names the camera given (a sentence's start: ``'The camera file (camera.xml)'``), ``written`` the file
    the refined camera was written to (the command line); None: the library's words (``result.camera`` and how to
    write it). The calibrated poses hold with the refined camera only.
    """
    from graphcal.diagnostics import Diagnostic

    far = camera_file_mismatch(camera_changes(result))
    if not far:
        return None
    where = _LIBRARY_REFINED if written is None else "written to {file}"
    return Diagnostic(
        MISMATCH,
        "warning",
        "{source} does not describe this camera ({changes}): recalibrate the camera or use the refined one "
        f"{where}; the calibrated poses hold with the refined camera only.",
        parameters={
            "source": source,
            "changes": describe_mismatch(far),
            "file": "result.camera" if written is None else written,
            "parameters": [c.name for c in far],
        },
    )
