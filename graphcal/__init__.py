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

__version__ = "0.1.0"

from graphcal.calibration import Result, calibrate, start_values  # noqa: E402
from graphcal.camera import (  # noqa: E402
    CameraModel,
    DivisionCamera,
    PinholeCamera,
    PolynomialCamera,
    TelecentricDivisionCamera,
    TelecentricPolynomialCamera,
    camera_from_halcon,
)
from graphcal.datasets import load_dataset as load_dataset  # noqa: E402  (public: the data-set loader)
from graphcal.errors import (  # noqa: E402
    DegenerateMotionError,
    FileFormatError,
    GraphcalError,
    GraphcalWarning,
    InputError,
    NotConvergedError,
    ProjectionError,
    UnsupportedModelError,
)
from graphcal.initialize import complete_start  # noqa: E402
from graphcal.problem import HandEyeProblem, Observation, PoseObservation  # noqa: E402
from graphcal.validation import leave_one_out  # noqa: E402

__all__ = [
    "__version__",
    # problem and solution
    "HandEyeProblem",
    "Observation",
    "PoseObservation",
    "calibrate",
    "leave_one_out",
    "start_values",
    "complete_start",
    "Result",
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
    "FileFormatError",
    "UnsupportedModelError",
    "ProjectionError",
    "NotConvergedError",
    "DegenerateMotionError",
    "GraphcalWarning",
]
