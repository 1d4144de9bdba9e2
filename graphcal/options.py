"""The types of :func:`graphcal.calibrate`'s options: a wrong type is an InputError naming the option.

``calibrate(problem, pixel_sigma="1")`` must say ``pixel_sigma: must be a number, got '1'``, not fail deep
inside with a ``TypeError``; an option that would do nothing (``robust_threshold`` without ``robust``; ``robust``
or ``drop_outlier_images`` on pose pairs, which have no marks) is refused rather than silently ignored. The values'
meaning (pose names, parameter names, model names) is checked where they are used.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from graphcal.errors import InputError

__all__ = ["check_options", "check_pose_pair_options", "check_mark_options"]


def _is_real(value: Any) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


def _positive(name: str, value: Any, what: str = "a number") -> float:
    if not _is_real(value):
        raise InputError(name, f"must be {what} > 0, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InputError(name, f"must be a finite number > 0, got {value!r}")
    return v


def _flag(name: str, value: Any) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(name, f"must be True or False, got {value!r}")


def _mapping(name: str, value: Any, what: str) -> None:
    if value is not None and not isinstance(value, Mapping):
        raise InputError(name, f"must be a dict ({what}) or None, got {type(value).__name__} {value!r}")


def _pair(name: str, value: Any, what: str) -> None:
    if value is None:
        return
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputError(name, f"must be two numbers ({what}), got {value!r}")
    for k, (v, label) in enumerate(zip(value, ("rotation_sigma (rad)", "translation_sigma (m)"))):
        if not _is_real(v) or not (math.isfinite(float(v)) and float(v) > 0):
            raise InputError(f"{name}[{k}]", f"{label} must be a finite number > 0, got {v!r}")


#: The largest robot pose noise taken as such (rad, m): 5.7 deg and 2 cm per component are far beyond any robot arm's
#: accuracy (0.01-1 mm); larger values are degrees or millimetres in the option's units, and leave the robot poses'
#: variables too loose for the solver (a synthetic 12-image scene: 3 cm solves, 5 cm is a singular system).
ROBOT_NOISE_LIMITS = (0.1, 0.02)


def _plausible_robot_noise(robot_noise: Any) -> None:
    for k, (value, limit, unit, other) in enumerate(
        zip(robot_noise or (), ROBOT_NOISE_LIMITS, ("rad", "m"), ("degrees", "millimetres"))
    ):
        if float(value) > limit:
            raise InputError(
                f"robot_noise[{k}]",
                f"{float(value):g} {unit} is no robot's pose accuracy (at most {limit:g} {unit} is taken; robot arms "
                f"reach 0.01-1 mm and 0.001-0.05 deg): robot_noise is (rotation rad, translation m), {other} given?",
            )


def _words(name: str, value: Any) -> None:
    """A sequence of strings (a single string is one word)."""
    if isinstance(value, str):
        return
    if isinstance(value, (bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise InputError(name, f"must be a list of names, got {value!r}")
    bad = [w for w in value if not isinstance(w, str)]
    if bad:
        raise InputError(name, f"must be a list of names (strings), got {bad[0]!r} in {value!r}")


def check_options(
    *,
    start: Any,
    hold: Any,
    hold_pose_types: Any,
    optimizer: Any,
    max_iterations: Any,
    relative_tolerance: Any,
    pixel_sigma: Any,
    robust: Any,
    robust_threshold: Any,
    drop_outlier_images: Any,
    pose_sigmas: Any,
    robot_noise: Any,
    estimate_robot_noise: Any,
    extensions: Any,
    refine_intrinsics: Any,
    intrinsics_sigmas: Any,
    model: Any,
) -> None:
    """Check the types of :func:`graphcal.calibrate`'s options (its docstring gives their meaning and units).

    Raises
    ------
    InputError
        Naming the option: a value of the wrong type, a number that is not finite or not > 0 where it must be,
        ``robust_threshold`` without ``robust``.
    """
    _mapping("start", start, "start values by pose name")
    _mapping("hold", hold, "parameters to hold by pose name")
    for name, words in (hold or {}).items():
        _words(f"hold[{name!r}]", words)
    _mapping("hold_pose_types", hold_pose_types, "HALCON pose type codes by pose name")
    for name, value in (("optimizer", optimizer), ("model", model)):
        if not isinstance(value, str):
            raise InputError(name, f"must be a string, got {value!r}")
    if isinstance(max_iterations, (bool, np.bool_)) or not isinstance(max_iterations, (numbers.Integral, np.integer)):
        raise InputError("max_iterations", f"must be an integer, got {max_iterations!r}")
    if max_iterations < 1:
        raise InputError("max_iterations", f"must be >= 1, got {max_iterations}")
    if not _is_real(relative_tolerance) or not 0 <= float(relative_tolerance) < 1:
        raise InputError("relative_tolerance", f"must be a number in [0, 1), got {relative_tolerance!r}")
    if pixel_sigma is not None:
        _positive("pixel_sigma", pixel_sigma, "a number of pixels")
    if robust is not None and not isinstance(robust, str):
        raise InputError("robust", f"must be 'huber', 'cauchy' or None, got {robust!r}")
    if robust_threshold is not None:
        _positive("robust_threshold", robust_threshold, "a number of sigmas")
        if robust is None:
            raise InputError(
                "robust_threshold", "is given without robust ('huber' or 'cauchy'; --robust on the command line)"
            )
    _flag("drop_outlier_images", drop_outlier_images)
    _flag("estimate_robot_noise", estimate_robot_noise)
    _pair("pose_sigmas", pose_sigmas, "rotation rad, translation m")
    _pair("robot_noise", robot_noise, "rotation rad, translation m")
    _plausible_robot_noise(robot_noise)
    if isinstance(extensions, (str, bytes, Mapping)) or not hasattr(extensions, "__iter__"):
        raise InputError("extensions", f"must be a list of extensions, got {extensions!r}")
    for k, ext in enumerate(extensions):
        if not callable(getattr(ext, "build", None)) or not isinstance(getattr(ext, "name", None), str):
            raise InputError(f"extensions[{k}]", f"must be an extension (a name and build(graph)), got {ext!r}")
    _distinct_extension_names(extensions)
    if not isinstance(refine_intrinsics, (bool, np.bool_)):
        _words("refine_intrinsics", refine_intrinsics)
    _mapping("intrinsics_sigmas", intrinsics_sigmas, "standard deviations by camera parameter")
    for name, sigma in (intrinsics_sigmas or {}).items():
        _positive(f"intrinsics_sigmas[{name!r}]", sigma)


#: Names an extension cannot take: the results' own poses (an extension's result is found by its name).
_RESERVED_NAMES = ("cam_H_tool", "base_H_cal", "cam_H_base", "tool_H_cal")


def _distinct_extension_names(extensions: Any) -> None:
    """Each extension's name once, and none of the hand-eye poses' names: ``result.extensions`` keys its results
    by name, so a second extension of the same name would lose the first one's result in silence."""
    seen: dict[str, int] = {}
    for k, ext in enumerate(extensions):
        if ext.name in _RESERVED_NAMES:
            raise InputError(f"extensions[{k}]", f"is named {ext.name!r}, the name of a hand-eye pose; choose another")
        if ext.name in seen:
            raise InputError(
                f"extensions[{k}]",
                f"is named {ext.name!r} like extensions[{seen[ext.name]}]: each extension needs its own name "
                "(result.extensions keys their results by name)",
            )
        seen[ext.name] = k


def check_pose_pair_options(
    robust: Any, drop_outlier_images: bool, pixel_sigma: Any = None, model: Any = "auto"
) -> None:
    """Refuse the options that act on marks for a problem without any (pose pairs only).

    A robust loss down-weights marks, ``drop_outlier_images`` drops images whose marks do not fit, ``pixel_sigma``
    is the marks' noise and a ``model`` other than 'auto' models it; a pose pair has no marks, and ignoring the
    options in silence would let the user believe an outlier was handled or a noise declared.
    """
    hint = (
        "pose pairs have no marks; their residuals are in the result (pose_residuals) and a pair that does not fit "
        "is removed from the data set"
    )
    if robust is not None:
        raise InputError("robust", f"down-weights marks (--robust on the command line): {hint}")
    if drop_outlier_images:
        raise InputError("drop_outlier_images", f"drops images by their marks (--drop-outlier-images): {hint}")
    if pixel_sigma is not None:
        raise InputError(
            "pixel_sigma",
            "is the marks' noise in pixels (--pixel-sigma), and pose pairs have no marks: their noise is "
            "pose_sigmas (rad, m), or estimated from the pairs",
        )
    if model != "auto":
        raise InputError("model", f"{model!r} needs images with marks; pose pairs have one model: their pose noise")


def check_mark_options(pose_sigmas: Any, has_pose_observations: bool) -> None:
    """Refuse ``pose_sigmas`` for a problem without measured target poses: they are those poses' noise, and images
    with marks have a pixel noise instead (``pixel_sigma``); ignored in silence it would seem declared."""
    if pose_sigmas is not None and not has_pose_observations:
        raise InputError(
            "pose_sigmas",
            "is the noise of measured target poses (--pose-sigmas), and this problem has none: its images' marks "
            "have a pixel noise instead (pixel_sigma, or estimated)",
        )
