"""HALCON's legacy ``hand_eye_calibration`` operator, with the seed's semantics.

A translation layer only: the tuples become a chain ``cam_H_cal_i = CamPose * MRelPose_i * BasePose`` (the same
product order for both setups: the caller's MRelPoses already are tool_H_base for a moving camera and base_H_tool
for a stationary one), one marks term of the engine, solved by :func:`graphcal.engine.solve`.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Sequence

import numpy as np

from graphcal.cameras import camera_from_halcon
from graphcal.engine import MarksTerm, PoseUnknown, SolveInput, StopRule, solve
from graphcal.errors import GraphcalWarning, InputError, NotConvergedError
from graphcal.pose import PoseType, check_halcon_pose, check_halcon_poses, halcon_pose_to_matrix

__all__ = ["hand_eye_calibration", "TO_ESTIMATE_KEYWORDS", "NumErrors"]

# 'base...' are BasePose's six parameters, 'cam...' CamPose's, each in the pose tuple's order.
TO_ESTIMATE_KEYWORDS = (
    "baseTx",
    "baseTy",
    "baseTz",
    "baseRa",
    "baseRb",
    "baseRg",
    "camTx",
    "camTy",
    "camTz",
    "camRa",
    "camRb",
    "camRg",
)

# Tight enough that zero-noise data converge to 1e-8 m / 1e-8 rad (docs/halcon.md).
_RELATIVE_TOLERANCE = 1e-12


def hand_eye_calibration(
    nx,
    ny,
    nz,
    nrow,
    ncol,
    m_points_of_image,
    m_rel_poses,
    base_start_pose,
    cam_start_pose,
    cam_param,
    to_estimate="all",
    stop_criterion="CountIterations",
    max_iterations=15,
    min_error=0.0005,
):
    """Perform a hand-eye calibration (HALCON's legacy operator).

    Parameters
    ----------
    nx, ny, nz : sequence of float
        Plate points in the plate frame, all images concatenated (the caller's length unit).
    nrow, ncol : sequence of float
        Their marks in the images, pixels (row, column), same order.
    m_points_of_image : sequence of int
        Number of points of each image; sums to the length of the point tuples.
    m_rel_poses : sequence of float
        One 7-value pose per image: moving camera the pose of the base in tool coordinates (tool_H_base),
        stationary camera the pose of the tool in base coordinates (base_H_tool).
    base_start_pose : sequence of 7
        Start pose of the plate in the base frame (moving) or in the tool frame (stationary).
    cam_start_pose : sequence of 7
        Start pose of the tool (moving) or of the base (stationary) in the camera frame.
    cam_param : sequence
        Interior camera parameters (legacy 8/12-value tuple or the named form).
    to_estimate : str or sequence of str
        'all' or any of 'baseTx' ... 'camRg' (the parameters of the start poses' own representation types);
        the others keep their start values exactly.
    stop_criterion : {'CountIterations', 'MinError'}
    max_iterations : int
    min_error : float
        'MinError' threshold on the error, caller's length unit.
        As in HALCON, each of the control parameters (``to_estimate`` ... ``min_error``) may also be given as a
        tuple of one value (``['CountIterations']``, ``[20]``).

    Returns
    -------
    base_final_pose, cam_final_pose : list of 7
        In the start poses' representation types.
    num_errors : NumErrors (a read-only sequence of float, equal to the list of its values)
        The error at the start values, then one value per iteration: the RMS distance of the transformed plate
        points from the lines of sight of their marks, caller's length unit. 'CountIterations' gives
        max_iterations + 1 entries (after convergence the converged value, repeated but not stored).

    Raises
    ------
    InputError
        Inconsistent tuple lengths, non-finite values, fewer than 3 images, unknown keywords, bad poses.
    ProjectionError
        Plate points behind the camera at the start values.
    NotConvergedError
        'MinError' not reached; ``.history`` holds num_errors and ``.result`` (base_pose, cam_pose, num_errors).
    """
    stop_criterion = _one_value(stop_criterion, "stop_criterion")
    max_iterations = _one_value(max_iterations, "max_iterations")
    min_error = _one_value(min_error, "min_error")
    points, pixels = _observations(nx, ny, nz, nrow, ncol, m_points_of_image)
    rel = check_halcon_poses(m_rel_poses, "m_rel_poses")
    if len(rel) != len(points):
        raise InputError("m_rel_poses", f"holds {len(rel)} poses but m_points_of_image lists {len(points)} images")
    middles = np.array([halcon_pose_to_matrix(p) for p in rel])
    base_pose = check_halcon_pose(base_start_pose, "base_start_pose")
    cam_pose = check_halcon_pose(cam_start_pose, "cam_start_pose")
    camera = camera_from_halcon(cam_param, "cam_param")
    estimated = _to_estimate(to_estimate)
    stop = _stop_rule(stop_criterion, max_iterations, min_error)

    def unknown(name: str, pose: np.ndarray, prefix: str) -> PoseUnknown:
        held = frozenset(k for k in range(6) if TO_ESTIMATE_KEYWORDS[k + prefix] not in estimated)
        pose_type = PoseType.from_code(pose[6])
        return PoseUnknown(name, halcon_pose_to_matrix(pose), pose_type, held, start_params=pose[:6])

    cam = unknown("cam_start_pose", cam_pose, 6)
    base = unknown("base_start_pose", base_pose, 0)

    def poses(solution):
        return (
            [float(v) for v in solution.z_params] + [int(base_pose[6])],
            [float(v) for v in solution.x_params] + [int(cam_pose[6])],
        )

    try:
        solution = solve(SolveInput((cam, base), [MarksTerm(camera, middles, points, pixels)], stop))
    except NotConvergedError as exc:
        base_final, cam_final = poses(exc.result)
        raise NotConvergedError(
            str(exc) + _inverted_hint(camera, points, pixels, middles),
            history=exc.history,
            result=(base_final, cam_final, list(exc.history)),
        ) from None
    base_final, cam_final = poses(solution)
    history = [float(e) for e in solution.history_sight]
    # 'CountIterations': max_iterations + 1 entries, the converged value repeated (not stored: max_iterations
    # may be 10**8 for a solve that converges in 3 iterations).
    num_errors = NumErrors(history, stop.max_iterations + 1 if stop.mode == "count_iterations" else len(history))
    for message in solution.warnings:
        warnings.warn(f"hand_eye_calibration: {message}", GraphcalWarning, stacklevel=2)
    if stop.mode == "count_iterations" and not solution.converged:
        warnings.warn(
            f"hand_eye_calibration: not converged after {max_iterations} iterations (NumErrors {num_errors[-1]:.6g} "
            "in the points' length unit); "
            "the poses are returned as they are" + _inverted_hint(camera, points, pixels, middles),
            GraphcalWarning,
            stacklevel=2,
        )
    elif num_errors[-1] > _FAR * _plate_size(points):
        hint = _inverted_hint(camera, points, pixels, middles)
        if hint:
            warnings.warn(f"hand_eye_calibration: NumErrors {num_errors[-1]:.6g}{hint}", GraphcalWarning, stacklevel=2)
    return base_final, cam_final, num_errors


# A final error above this fraction of the plate's size is no calibration's noise: the direction test runs.
_FAR = 0.05


def _plate_size(points: list) -> float:
    """The largest extent of the first image's plate points along an axis (the caller's length unit)."""
    return float(np.max(np.ptp(points[0], axis=0)))


def _inverted_hint(camera, points: list, pixels: list, middles: np.ndarray) -> str:
    """'' or a sentence naming MRelPoses given in the inverse direction (the seed's own warning: a moving camera's
    poses are the robot's tool-in-base poses inverted), when the chain closes with every pose inverted and not as
    given (:func:`graphcal.mistakes.diagnose` on the plate poses PnP finds in the images). Only the direction is
    tested: the unit readings assume metres, and the operator takes any length unit."""
    from graphcal.errors import GraphcalError
    from graphcal.initialize import plate_poses
    from graphcal.mistakes import diagnose
    from graphcal.problem import HandEyeProblem, Observation

    if camera.is_telecentric:  # (no plate pose from one image without a depth)
        return ""
    try:  # (the chain X M Z is a stationary camera's, M = base_H_tool: the mistake's words fit both setups)
        problem = HandEyeProblem("stationary", camera, [Observation(p, q) for p, q in zip(points, pixels)], middles)
        diagnosis = diagnose("stationary", middles, plate_poses(problem), named_only=True)
    except (GraphcalError, np.linalg.LinAlgError):
        return ""
    if not diagnosis.named or diagnosis.cause.mistake not in ("tool_H_base", "setup"):
        return ""
    return (
        ". MRelPoses look inverted: the chain closes with every pose inverted and not as given. A moving camera "
        "takes the pose of the robot base in tool coordinates (the robot's tool-in-base pose inverted: "
        "pose_invert), a stationary camera the pose of the tool in base coordinates"
    )


class NumErrors(Sequence):
    """HALCON's NumErrors: the error at the start values, then one per iteration, caller's length unit.

    A read-only sequence of floats (``len``, indexing, slicing, iteration; ``list(num_errors)`` makes a list)
    that compares equal to a list of the same values. Under 'CountIterations' it has ``max_iterations + 1``
    entries; the entries after convergence repeat the converged value and are not stored, so its memory follows
    the iterations done, not ``max_iterations``.

    Parameters
    ----------
    values : sequence of float
        The errors of the iterations done (at least one: the start).
    length : int
        The number of entries (>= len(values)); the last value fills the rest.
    """

    def __init__(self, values: Sequence[float], length: int):
        self._values = tuple(float(v) for v in values)
        self._length = max(int(length), len(self._values))

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, index):  # noqa: ANN001 - int or slice, as a list
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(self._length))]
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"NumErrors indices must be integers or slices, not {type(index).__name__}")
        k = int(index) + (self._length if index < 0 else 0)
        if not 0 <= k < self._length:
            raise IndexError("NumErrors index out of range")
        return self._values[min(k, len(self._values) - 1)]

    def __iter__(self):
        yield from self._values
        for _ in range(self._length - len(self._values)):
            yield self._values[-1]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, NumErrors):
            return len(self) == len(other) and self._values[-1] == other._values[-1] and list(self) == list(other)
        if isinstance(other, (list, tuple)):
            return len(other) == self._length and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # (mutable-looking, compared by value, as a list)

    def __repr__(self) -> str:
        if self._length <= 20:
            return repr(list(self))
        shown = ", ".join(repr(v) for v in self._values)
        return f"NumErrors([{shown}, ... {self._length - len(self._values)} more {self._values[-1]!r}])"


def _one_value(value, name: str):
    """A control parameter as HALCON takes it: a value, or a tuple of one value (``[20]``, ``['MinError']``)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) != 1:
            raise InputError(name, f"must be one value (or a tuple of one), got {len(value)} values {value!r}")
        (value,) = value
    return value


def _observations(nx, ny, nz, nrow, ncol, m_points_of_image):
    cols = {}
    for name, value in (("nx", nx), ("ny", ny), ("nz", nz), ("nrow", nrow), ("ncol", ncol)):
        cols[name] = _real_tuple(value, name)
    lengths = {name: len(v) for name, v in cols.items()}
    if len(set(lengths.values())) != 1:
        raise InputError("nx, ny, nz, nrow, ncol", f"must have equal lengths, got {lengths}")
    counts = _count_tuple(m_points_of_image)
    total = lengths["nx"]
    if sum(counts) != total:
        raise InputError("m_points_of_image", f"sums to {sum(counts)} but the point tuples hold {total} values")
    if len(counts) < 3:
        raise InputError("m_points_of_image", f"a hand-eye calibration needs at least 3 images, got {len(counts)}")
    xyz = np.stack([cols["nx"], cols["ny"], cols["nz"]], axis=1)
    # HALCON's marks are (row, column); the engine's pixels are (x = column, y = row).
    xy = np.stack([cols["ncol"], cols["nrow"]], axis=1)
    bounds = np.cumsum([0] + counts)
    points = [xyz[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    pixels = [xy[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return points, pixels


def _real_tuple(value, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise InputError(name, f"must be a tuple of numbers, got a string {value!r}")
    if isinstance(value, numbers.Real):
        value = [value]
    try:
        items = list(value)
    except TypeError:
        raise InputError(name, f"must be a tuple of numbers, got {value!r}") from None
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, (numbers.Real, np.floating, np.integer)):
            raise InputError(name, f"value {i} must be a number, got {v!r}")
    arr = np.asarray(items, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(name, f"value {int(np.argmax(~np.isfinite(arr)))} is not finite")
    return arr


def _count_tuple(value) -> list[int]:
    arr = _real_tuple(value, "m_points_of_image")
    if len(arr) == 0:
        raise InputError("m_points_of_image", "is empty")
    if np.any(arr != np.round(arr)) or np.any(arr < 4):
        raise InputError("m_points_of_image", f"each image needs an integer count >= 4, got {arr.tolist()}")
    return [int(v) for v in arr]


def _to_estimate(to_estimate) -> set[str]:
    if isinstance(to_estimate, np.ndarray):
        to_estimate = to_estimate.tolist()
    if not isinstance(to_estimate, (str, list, tuple)):
        raise InputError(
            "to_estimate", f"must be 'all' or a list of {TO_ESTIMATE_KEYWORDS[0]} ... {TO_ESTIMATE_KEYWORDS[-1]}, "
            f"got {to_estimate!r}"
        )  # fmt: skip
    words = [to_estimate] if isinstance(to_estimate, str) else list(to_estimate)
    bad = [w for w in words if not isinstance(w, str)]
    if bad:
        raise InputError("to_estimate", f"must hold keywords (strings), got {bad[0]!r}")
    if not words:
        raise InputError("to_estimate", "is empty: name 'all' or some of " + ", ".join(TO_ESTIMATE_KEYWORDS))
    chosen: set[str] = set()
    for w in words:
        if w == "all":
            chosen.update(TO_ESTIMATE_KEYWORDS)
        elif w in TO_ESTIMATE_KEYWORDS:
            chosen.add(w)
        else:
            raise InputError("to_estimate", f"unknown keyword {w!r}; use 'all' or " + ", ".join(TO_ESTIMATE_KEYWORDS))
    return chosen


def _stop_rule(stop_criterion, max_iterations, min_error) -> StopRule:
    if isinstance(max_iterations, (bool, np.bool_)) or not isinstance(max_iterations, (numbers.Integral, np.integer)):
        raise InputError("max_iterations", f"must be an integer, got {max_iterations!r}")
    if isinstance(min_error, (bool, np.bool_)) or not isinstance(min_error, (numbers.Real, np.floating)):
        raise InputError("min_error", f"must be a number, got {min_error!r}")
    if not math.isfinite(min_error):
        raise InputError("min_error", f"must be finite, got {min_error!r}")
    if stop_criterion == "CountIterations":
        if max_iterations < 0:
            raise InputError("max_iterations", f"must be >= 0, got {max_iterations}")
        return StopRule("count_iterations", int(max_iterations), relative_tolerance=_RELATIVE_TOLERANCE)
    if stop_criterion == "MinError":
        if max_iterations < 1:
            raise InputError("max_iterations", f"must be >= 1, got {max_iterations}")
        return StopRule("min_error", int(max_iterations), float(min_error), relative_tolerance=_RELATIVE_TOLERANCE)
    raise InputError("stop_criterion", f"must be 'CountIterations' or 'MinError', got {stop_criterion!r}")
