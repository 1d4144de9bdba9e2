"""The exceptions graphcal raises.

Every error graphcal raises on purpose is a :class:`GraphcalError`. Errors about what the caller passed in
are :class:`InputError` (also a ``ValueError``) and name the parameter and what is wrong with it, so that a
message reads ``cam_param: Sx must be > 0, got 0.0``.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "GraphcalError",
    "InputError",
    "FileFormatError",
    "UnsupportedModelError",
    "ProjectionError",
    "NotConvergedError",
    "DegenerateMotionError",
    "InputMistakeError",
    "GraphcalWarning",
]


class GraphcalError(Exception):
    """Base class of every error graphcal raises on purpose."""


class InputError(GraphcalError, ValueError):
    """A parameter's value is wrong: wrong length, NaN, out of range, unknown keyword, ...

    Parameters
    ----------
    parameter : str
        Name of the offending parameter as the caller knows it (``'cam_param'``, ``'m_rel_poses[3]'``).
    problem : str
        What is wrong, in plain words, ideally with the value received.
    """

    def __init__(self, parameter: str, problem: str):
        self.parameter = parameter
        self.problem = problem
        super().__init__(f"{parameter}: {problem}")


class FileFormatError(InputError):
    """A file could not be read: it names the file and, where known, the line (1-based)."""

    def __init__(self, path: Any, problem: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        where = self.path if line is None else f"{self.path}, line {line}"
        super().__init__(where, problem)


class UnsupportedModelError(InputError):
    """A recognised but unsupported model (tilt or line-scan cameras, for instance)."""


class ProjectionError(InputError):
    """Points cannot be projected: behind the camera, or outside the distortion model's valid field."""


class NotConvergedError(GraphcalError, RuntimeError):
    """The optimiser stopped without meeting the stop criterion.

    Attributes
    ----------
    history : list of float
        The error history up to the stop (units as the raising function documents).
    result : object or None
        The last estimate (for the HALCON facade a ``(base_pose, cam_pose, num_errors)`` tuple; for the Pythonic
        API the engine's :class:`graphcal.engine.Solution`).
    """

    def __init__(self, message: str, history: Any = None, result: Any = None):
        self.history = list(history) if history is not None else []
        self.result = result
        super().__init__(message)


class DegenerateMotionError(GraphcalError):
    """The robot motion leaves parameters unobservable that the caller has not held."""


class InputMistakeError(InputError):
    """The data show one of the usual input mistakes (graphcal.mistakes): ``parameter`` is the key to change (a
    manifest key such as ``robot_poses.transform``), ``problem`` the cause and how well the chain closes with it
    changed.

    Attributes
    ----------
    mistake : str
        The mistake's code (:data:`graphcal.mistakes.MISTAKES`).
    images : tuple of int
        The images it names (problem indices; empty when it names none, e.g. a unit).
    """

    def __init__(self, parameter: str, problem: str, mistake: str = "", images: tuple = ()):
        self.mistake = mistake
        self.images = tuple(int(i) for i in images)
        super().__init__(parameter, problem)


class NamedPosesError(InputMistakeError):
    """No start values fit, and the input-pose check names the robot poses that do not (two swapped poses, which
    the chain test's leave-one-out cannot single out): ``images`` are those images.

    Attributes
    ----------
    no_start : str
        Why no start values fit (the closed form's error and the chain test's summary).
    """

    def __init__(self, parameter: str, problem: str, images: tuple, no_start: str):
        self.no_start = no_start
        super().__init__(parameter, problem, "bad-poses", images)


class GraphcalWarning(UserWarning):
    """A result is returned but deserves attention (not converged, a parameter held for observability, ...)."""
