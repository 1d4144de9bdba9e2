"""graphcal: robot hand-eye calibration as a factor graph on gtsam.

Frames are named in variables: ``cam_H_tool`` maps tool coordinates into the camera frame
(``p_cam = cam_H_tool @ p_tool``). Lengths are metres and angles radians, except inside HALCON pose tuples
(degrees) and in labelled reports. See docs/conventions.md.

The Pythonic API::

    problem = HandEyeProblem("moving", camera, observations, base_H_tool)
    result = calibrate(problem)          # closed-form start values, then Levenberg-Marquardt
    result.cam_H_tool, result.base_H_cal

HALCON's operators by their names live in :mod:`graphcal.halcon`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from graphcal._lazy import lazy_names
from graphcal._version import __version__

# The public names and the modules that define them, imported on first use (PEP 562): `graphcal --help`,
# `--version` and `convert` then load neither the solver (gtsam) nor scipy (docs/architecture.md, "Imports follow
# the work").
_LAZY = {
    "calibrate": "graphcal.calibration",
    "start_values": "graphcal.calibration",
    "CameraModel": "graphcal.cameras",
    "DivisionCamera": "graphcal.cameras",
    "PinholeCamera": "graphcal.cameras",
    "PolynomialCamera": "graphcal.cameras",
    "TelecentricDivisionCamera": "graphcal.cameras",
    "TelecentricPolynomialCamera": "graphcal.cameras",
    "camera_from_halcon": "graphcal.cameras",
    "load_dataset": "graphcal.datasets",
    "Diagnostic": "graphcal.diagnostics",
    "refinable_parameters": "graphcal.engine",
    "DegenerateMotionError": "graphcal.errors",
    "FileFormatError": "graphcal.errors",
    "GraphcalError": "graphcal.errors",
    "GraphcalWarning": "graphcal.errors",
    "InputError": "graphcal.errors",
    "InputMistakeError": "graphcal.errors",
    "NotConvergedError": "graphcal.errors",
    "ProjectionError": "graphcal.errors",
    "UnsupportedModelError": "graphcal.errors",
    "complete_start": "graphcal.initialize",
    "suggest_poses": "graphcal.planning",
    "HandEyeProblem": "graphcal.problem",
    "Observation": "graphcal.problem",
    "PoseObservation": "graphcal.problem",
    "RobotChain": "graphcal.problem",
    "IterationStats": "graphcal.result",
    "RefinedIntrinsics": "graphcal.result",
    "Result": "graphcal.result",
    "RobotNoise": "graphcal.result",
    "leave_one_out": "graphcal.validation",
}

if TYPE_CHECKING:  # what type checkers and IDEs see: the eager imports
    from graphcal.calibration import calibrate, start_values
    from graphcal.cameras import (
        CameraModel,
        DivisionCamera,
        PinholeCamera,
        PolynomialCamera,
        TelecentricDivisionCamera,
        TelecentricPolynomialCamera,
        camera_from_halcon,
    )
    from graphcal.datasets import load_dataset
    from graphcal.diagnostics import Diagnostic
    from graphcal.engine import refinable_parameters
    from graphcal.errors import (
        DegenerateMotionError,
        FileFormatError,
        GraphcalError,
        GraphcalWarning,
        InputError,
        InputMistakeError,
        NotConvergedError,
        ProjectionError,
        UnsupportedModelError,
    )
    from graphcal.initialize import complete_start
    from graphcal.planning import suggest_poses
    from graphcal.problem import HandEyeProblem, Observation, PoseObservation, RobotChain
    from graphcal.result import IterationStats, RefinedIntrinsics, Result, RobotNoise
    from graphcal.validation import leave_one_out


__getattr__, __dir__ = lazy_names("graphcal", globals(), _LAZY)


__all__ = [
    "__version__",
    # problem and solution
    "HandEyeProblem",
    "Observation",
    "PoseObservation",
    "calibrate",
    "leave_one_out",
    "suggest_poses",
    "refinable_parameters",
    "load_dataset",
    "start_values",
    "complete_start",
    "Result",
    "IterationStats",
    "RobotNoise",
    "RefinedIntrinsics",
    "Diagnostic",
    "RobotChain",
    # cameras
    "CameraModel",
    "DivisionCamera",
    "PolynomialCamera",
    "TelecentricDivisionCamera",
    "TelecentricPolynomialCamera",
    "PinholeCamera",
    "camera_from_halcon",
    # errors
    "GraphcalError",
    "InputError",
    "InputMistakeError",
    "FileFormatError",
    "UnsupportedModelError",
    "ProjectionError",
    "NotConvergedError",
    "DegenerateMotionError",
    "GraphcalWarning",
]
