"""Why no start values fit a problem handed to the library as arrays: the usual input mistake that explains it
(:func:`graphcal.mistakes.diagnose`, with the readings arrays allow: the quaternion order,
:mod:`graphcal.array_readings`; an image's reversed corners, :mod:`graphcal.corner_order`), or the robot poses the
input-pose check names (two swapped poses: :mod:`graphcal.bad_poses`), raised as an :class:`InputMistakeError` whose
parameter names the Python argument to fix (``base_H_tool``, ``observations[k]``, ...: what a library user has),
as does the result's ``input-mistake`` diagnostic; else the closed form's
:class:`DegenerateMotionError`, saying that none of the usual mistakes explains it.

Frames and units: ``cam_H_cal`` (M, 4, 4), each image's plate pose (PnP), metres.
"""

from __future__ import annotations

import numpy as np

from graphcal.array_readings import quaternion_readings
from graphcal.corner_order import plate_turns
from graphcal.errors import DegenerateMotionError, GraphcalError, NamedPosesError
from graphcal.mistakes import Diagnosis, Explanation, ManifestKeys, diagnose
from graphcal.problem import HandEyeProblem

__all__ = ["explained", "array_diagnosis"]

# Arrays handed to the library: the plate's lengths are points_cal's, the pairing is the arrays' order; pose pairs
# (PoseObservation): the target poses are the observations' cam_H_cal.
_ARRAY_KEYS = ManifestKeys(plate_key="points_cal", pairing="the order of base_H_tool against observations")
_POSE_PAIR_KEYS = ManifestKeys(plate_key="observations", pairing=_ARRAY_KEYS.pairing, pose_pairs=True)
# The chain test's keys in the Python arguments' words (the manifest key, where the sentence names one, beside it).
_PYTHON_WORDS = {
    "robot_poses.unit": "base_H_tool",
    "robot_poses.transform": "base_H_tool",
    "robot_poses.files": "base_H_tool",
    "robot_poses.unit / points_cal": "base_H_tool / points_cal",
    _ARRAY_KEYS.pairing: "base_H_tool",
    "setup": "setup",
}
# One image's mistakes name that image's array: its robot pose, its marks.
_ONE_IMAGE_WORDS = {"bad-pose": "base_H_tool[{}]", "reversed-corners": "observations[{}]"}


def explained(problem: HandEyeProblem, cam_H_cal: np.ndarray, exc: DegenerateMotionError) -> GraphcalError:
    """Start values that reproduce no plate pose: the usual input mistake that explains it (graphcal.mistakes), or
    the error as it was, saying that none does."""
    diagnosis = array_diagnosis(problem, cam_H_cal)
    if diagnosis.named:
        return diagnosis.error(problem.image_name)
    no_start = f"{exc}; {diagnosis.summary()}"
    return _poses_named(problem, cam_H_cal, no_start) or DegenerateMotionError(no_start)


def array_diagnosis(problem: HandEyeProblem, cam_H_cal: np.ndarray) -> Diagnosis:
    """The chain test of the problem's arrays (graphcal.mistakes.diagnose): the plates' 180 deg turns (reversed
    corners, graphcal.corner_order) and the quaternion orders (graphcal.array_readings) tried with the others; the
    cause it names keyed by the Python argument to change (``base_H_tool``, ``base_H_tool[k]`` for one image's
    robot pose, ``observations[k]`` for its marks, ``points_cal``, ``setup``), in its error and its diagnostic."""
    readings = quaternion_readings(problem.base_H_tool)
    keys = _ARRAY_KEYS if problem.mark_images else _POSE_PAIR_KEYS
    diagnosis = diagnose(problem.setup, problem.base_H_tool, cam_H_cal, readings=readings, keys=keys,
                         turns=plate_turns(problem))  # fmt: skip
    return diagnosis.with_key(_python_key(diagnosis.cause)) if diagnosis.named else diagnosis


def _python_key(cause: Explanation) -> str:
    """The Python argument a library user changes for the chain test's named cause."""
    if cause.mistake in _ONE_IMAGE_WORDS and len(cause.images) == 1:
        return _ONE_IMAGE_WORDS[cause.mistake].format(cause.images[0])
    return _PYTHON_WORDS.get(cause.key, cause.key)


def _poses_named(problem: HandEyeProblem, cam_H_cal: np.ndarray, no_start: str) -> NamedPosesError | None:
    """No start values, no usual mistake named: the robot poses the input-pose check names (two swapped poses,
    which leaving one image out cannot single out), as ``graphcal check`` names them; None when it names none."""
    from graphcal.bad_poses import check_named_poses
    from graphcal.input_check import input_pose_diagnostics

    found = [d for d in input_pose_diagnostics(problem.base_H_tool, cam_H_cal) if d.code == "input-pose-image"]
    named = tuple(sorted({i for d in found for i in d.images}))
    if not named:
        return None
    confirmed = check_named_poses(
        problem.setup, problem.base_H_tool, cam_H_cal, named, pose_pairs=not problem.mark_images
    )
    if confirmed is not None and confirmed.named:
        key = _PYTHON_WORDS.get(confirmed.cause.key, confirmed.cause.key)
        return NamedPosesError(key, confirmed.summary(problem.image_name), named, no_start)
    words = " ".join(d.format(problem.image_name) for d in found)
    return NamedPosesError(
        "base_H_tool", f"no start values fit, and the input-pose check names the robot poses of "
        f"{', '.join(problem.image_name(i) for i in named)}: {words} Check those poses (two swapped?), or leave "
        "their images out.", named, no_start,
    )  # fmt: skip
