"""Check robot poses and plate poses before calibrating (HALCON's ``check_hand_eye_calibration_input_poses``).

For every pair of images ``i < j`` the relative camera-side motion ``A = inv(cam_H_cal_i) cam_H_cal_j`` and the
relative robot motion ``B = inv(base_H_tool_i) base_H_tool_j`` must be the same rigid motion seen from two frames
(conjugate, up to inversion: for both setups), so their screw angles ``theta`` and pitches ``d`` (translation along
the screw axis) agree. As HALCON's procedure does (halcon-conventions.md, section 5.4), the dual-quaternion scalars
``cos(theta/2)`` and ``(d/2) sin(theta/2)`` are compared with tolerances propagated from the given rotation and
translation tolerances (factor k = 3), and the rotation axes of the robot motions are checked for enough rotation
and enough tilt between axes (articulated robots) or none (SCARA robots): :mod:`graphcal.rotation_axes`.

Tolerances given explicitly are HALCON's semantics exactly (every pair beyond k tolerances is listed). Without them
(the default) the tolerances are the noise the data show (:func:`data_tolerances`): robust sigmas of the pairs'
screw-angle and pitch differences, between a floor (:data:`MIN_ROTATION_NOISE`, :data:`MIN_TRANSLATION_NOISE`) and
HALCON's typical tolerances; an image is then named when more than half of its pairs are beyond
:data:`IMAGE_SIGMAS` ('input-pose-image', its pairs in that finding), a pair of images not named is listed beyond
:data:`PAIR_SIGMAS`, and most images named are one finding ('input-poses-disagree': a systematic error). Either way
images off in most of their pairs are named. All pairs are computed at once (numpy): a few array operations per
pair.

Up to :data:`ALL_PAIRS_LIMIT` poses every pair is compared (HALCON's procedure); more poses (a stream of pose pairs
has thousands) are each compared with :data:`PARTNERS` others, at index distances spread evenly over the whole set
(:func:`pair_indices`), so the cost grows linearly with the poses and each pose is still judged against motions
of every size across the recording.
docs/quality.md ("The input check") states the rule and what it measured on the real data sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError
from graphcal.initialize import plate_poses
from graphcal.pose import as_transforms
from graphcal.problem import HandEyeProblem
from graphcal.rotation_axes import axis_diagnostics

__all__ = [
    "HALCON_ROTATION_TOLERANCE",
    "HALCON_TRANSLATION_TOLERANCE",
    "PAIR_SIGMAS",
    "IMAGE_SIGMAS",
    "MIN_ROTATION_NOISE",
    "MIN_TRANSLATION_NOISE",
    "HALCON_CODES",
    "ALL_PAIRS_LIMIT",
    "PARTNERS",
    "PoseTolerances",
    "pair_indices",
    "data_tolerances",
    "input_pose_diagnostics",
    "check_input_poses",
    "check_problem",
    "screw_parameters",
    "screw_motions",
]

#: HALCON's typical tolerances (its documentation's call): rotation in radians, translation in metres.
HALCON_ROTATION_TOLERANCE = 0.05
HALCON_TRANSLATION_TOLERANCE = 0.005
#: Default tolerances: a pair is inconsistent when it differs by more than this many robust sigmas of the data.
PAIR_SIGMAS = 10.0
#: ... and an image is named when more than half of its pairs differ by more than this many.
IMAGE_SIGMAS = 4.0
#: The smallest noise the default tolerances assume (radians, metres): a tenth of HALCON's typical tolerances
#: (0.29 deg, 0.5 mm), so that differences a good robot and a good plate detection leave are never inconsistent,
#: however clean the rest of the data are.
MIN_ROTATION_NOISE = HALCON_ROTATION_TOLERANCE / 10.0
MIN_TRANSLATION_NOISE = HALCON_TRANSLATION_TOLERANCE / 10.0

#: The codes of the warnings HALCON's procedure gives (the others are graphcal's: the images it names).
HALCON_CODES = frozenset(
    {
        "input-pose-pair",
        "input-poses-not-rotated",
        "input-poses-few-rotated",
        "input-robot-not-scara",
        "input-robot-maybe-scara",
        "input-poses-not-tilted",
        "input-poses-few-tilted",
    }
)

#: Up to this many poses every pair of them is compared; beyond, each pose with :data:`PARTNERS` others.
ALL_PAIRS_LIMIT = 121
#: Beyond :data:`ALL_PAIRS_LIMIT` poses, the number of poses each pose is compared with (even).
PARTNERS = 120

_K = 3.0  # HALCON's factor on the tolerances
_HALF_NORMAL_MEDIAN = 0.6744897501960817  # the median of |x| for x ~ N(0, 1)


@dataclass(frozen=True)
class PoseTolerances:
    """The tolerances a check used, and how many of them make a pair or an image inconsistent.

    Attributes
    ----------
    rotation : float
        Rotation tolerance, radians: HALCON's RotationTolerance, or the data's rotation noise (a robust sigma).
    translation : float
        Translation tolerance, metres: HALCON's TranslationTolerance, or the data's translation noise.
    source : {'given', 'data'}
        Passed by the caller (HALCON's semantics), or the noise the data show (:func:`data_tolerances`), between
        the floor (:data:`MIN_ROTATION_NOISE`, :data:`MIN_TRANSLATION_NOISE`) and HALCON's typical tolerances.
    rotation_noise, translation_noise : float or None
        The data's robust noise (radians, metres) before the floor and the ceiling; None for given tolerances.
    """

    rotation: float
    translation: float
    source: str
    rotation_noise: float | None = None
    translation_noise: float | None = None

    @property
    def pair_limit(self) -> float:
        """A pair is inconsistent beyond this many tolerances: HALCON's k = 3, or :data:`PAIR_SIGMAS`."""
        return _K if self.source == "given" else PAIR_SIGMAS

    @property
    def image_limit(self) -> float:
        """An image is named when more than half of its pairs are beyond this many: k = 3, or :data:`IMAGE_SIGMAS`."""
        return _K if self.source == "given" else IMAGE_SIGMAS


@dataclass(frozen=True)
class _Pairs:
    """The pairs ``i[p] < j[p]`` of poses compared, the screw angles (rad) and pitches (m) of both relative motions."""

    i: np.ndarray
    j: np.ndarray
    theta_cam: np.ndarray
    theta_robot: np.ndarray
    pitch_cam: np.ndarray
    pitch_robot: np.ndarray
    axis_robot: np.ndarray
    lever: np.ndarray  # RMS of both motions' translations perpendicular to their screw axes (m)
    partners: np.ndarray  # (M, D) per pose, the indices of its pairs (the number of pairs where it has fewer)

    @property
    def count(self) -> int:
        """The number of pairs compared."""
        return len(self.i)

    @property
    def per_image(self) -> np.ndarray:
        """(M,) int: how many pairs each pose is in."""
        return np.count_nonzero(self.partners < self.count, axis=1)

    @property
    def mean_angle(self) -> np.ndarray:
        return 0.5 * (self.theta_cam + self.theta_robot)

    @property
    def mean_pitch(self) -> np.ndarray:
        return 0.5 * (np.abs(self.pitch_cam) + np.abs(self.pitch_robot))

    def scalar_differences(self) -> tuple[np.ndarray, np.ndarray]:
        """|difference| of the dual-quaternion scalars ``cos(theta/2)`` and ``|(d/2) sin(theta/2)|``, per pair."""
        dq0 = np.abs(np.cos(self.theta_cam / 2.0) - np.cos(self.theta_robot / 2.0))
        q4_cam = np.abs(0.5 * self.pitch_cam * np.sin(self.theta_cam / 2.0))
        q4_robot = np.abs(0.5 * self.pitch_robot * np.sin(self.theta_robot / 2.0))
        return dq0, np.abs(q4_cam - q4_robot)


def screw_motions(h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Screw angles (rad, in [0, pi]), pitches (translation along the axis, length unit) and unit axes of (N, 4, 4).

    Returns arrays of shapes (N,), (N,) and (N, 3). Without rotation the axis is the translation's direction (any
    axis, +z, without translation either), so the pitch is then the length of the translation.
    """
    h = np.asarray(h, dtype=float)
    r, t = h[:, :3, :3], h[:, :3, 3]
    c = (np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0
    w = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)
    s = 0.5 * np.linalg.norm(w, axis=1)
    theta = np.arctan2(s, c)
    axis = np.zeros_like(t)
    axis[:, 2] = 1.0
    turned = s > 1e-9
    axis[turned] = w[turned] / (2.0 * s[turned, None])
    still = ~turned & (c > 0)
    lengths = np.linalg.norm(t, axis=1)
    moved = still & (lengths > 0)
    axis[moved] = t[moved] / lengths[moved, None]
    half_turn = ~turned & ~(c > 0)  # 180 deg: the axis is the eigenvector of R + R^T with the largest eigenvalue
    if half_turn.any():
        _, vecs = np.linalg.eigh(r[half_turn] + np.swapaxes(r[half_turn], 1, 2))
        axis[half_turn] = vecs[:, :, -1]
    return theta, np.einsum("ni,ni->n", axis, t), axis


def screw_parameters(h: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Screw angle (rad, in [0, pi]), pitch (translation along the axis, length unit) and unit axis of a (4, 4)."""
    theta, pitch, axis = screw_motions(np.asarray(h, dtype=float)[None])
    return float(theta[0]), float(pitch[0]), axis[0]


def pair_indices(m: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of poses the check compares, ``(i, j)`` with ``i < j``, ordered by ``i`` then ``j``: (P,) int each.

    Up to :data:`ALL_PAIRS_LIMIT` poses, every pair (``P = m (m - 1) / 2``). Beyond, pose ``k`` is paired with
    poses ``k +- s (mod m)`` for :data:`PARTNERS` / 2 strides ``s`` spread evenly from 1 to ``(m - 1) // 2``: every
    pose is in exactly :data:`PARTNERS` pairs (``P = m PARTNERS / 2``), with close and far poses alike.
    """
    if m <= ALL_PAIRS_LIMIT:
        return np.triu_indices(m, 1)
    # Rounded values at least 1 apart stay distinct; s <= (m - 1) / 2 < m / 2 gives no pair twice.
    strides = np.round(np.linspace(1, (m - 1) // 2, PARTNERS // 2)).astype(int)
    a = np.repeat(np.arange(m), len(strides))
    b = (a + np.tile(strides, m)) % m
    i, j = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((j, i))
    return i[order], j[order]


def _partner_table(i: np.ndarray, j: np.ndarray, m: int) -> np.ndarray:
    """(M, D) per pose the indices of its pairs, ascending, padded with P (the pair count) where it has fewer."""
    ends = np.concatenate([i, j])
    ids = np.concatenate([np.arange(len(i)), np.arange(len(i))])
    order = np.lexsort((ids, ends))
    ends, ids = ends[order], ids[order]
    counts = np.bincount(ends, minlength=m)
    width = int(counts.max()) if len(counts) else 0
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    table = np.full((m, width), len(i), dtype=int)
    table[ends, np.arange(len(ends)) - starts[ends]] = ids
    return table


def _pairs(robot_poses: np.ndarray, plates: np.ndarray) -> _Pairs:
    """The screws of the camera-side and robot motion of the pairs :func:`pair_indices` gives (the relative
    motions HALCON's procedure uses)."""
    m = len(robot_poses)
    i, j = pair_indices(m)
    cam = np.linalg.solve(plates[i], plates[j])
    moved = np.linalg.solve(robot_poses[i], robot_poses[j])
    theta_cam, pitch_cam, _ = screw_motions(cam)
    theta_robot, pitch_robot, axis_robot = screw_motions(moved)
    perp2 = [
        np.maximum(0.0, np.einsum("ni,ni->n", h[:, :3, 3], h[:, :3, 3]) - d**2)
        for h, d in ((cam, pitch_cam), (moved, pitch_robot))
    ]
    lever = np.sqrt(0.5 * (perp2[0] + perp2[1]))
    table = _partner_table(i, j, m)
    return _Pairs(i, j, theta_cam, theta_robot, pitch_cam, pitch_robot, axis_robot, lever, table)


def _pitch_spread(pairs: _Pairs, rotation: float, translation: float, lever: bool) -> np.ndarray:
    """The propagated sigma of the pitch scalar ``(d/2) sin(theta/2)`` per pair, for angle and pitch sigmas.

    HALCON's propagation: ``sqrt(0.25 sin^2(theta_m/2) translation^2 + 0.0625 d_m^2 cos^2(theta_m/2) rotation^2)``.
    With ``lever`` also the pitch's sensitivity to the direction of the screw axis, which HALCON's leaves out: a
    rotation error tilts the axis by about ``0.5 rotation / sin(theta/2)``, which moves the pitch by that times the
    translation perpendicular to the axis, ``+ 0.0625 lever^2 rotation^2``; it dominates for small rotations with
    long translations (a real set of small rotations 0.6 m apart showed it: docs/quality.md).
    """
    theta_m, d_m = pairs.mean_angle, pairs.mean_pitch
    var = (
        0.25 * np.sin(theta_m / 2.0) ** 2 * translation**2 + 0.0625 * d_m**2 * np.cos(theta_m / 2.0) ** 2 * rotation**2
    )
    if lever:
        var = var + 0.0625 * pairs.lever**2 * rotation**2
    return np.sqrt(var)


def _beyond(pairs: _Pairs, tolerances: PoseTolerances, limit: float) -> np.ndarray:
    """Per pair: a dual-quaternion scalar differs by more than ``limit`` times its propagated tolerance. (P,) bool.

    HALCON's test is ``limit = k = 3`` with the given tolerances; tolerances from the data propagate the axis term
    too (:func:`_pitch_spread`).
    """
    tol_r = limit * 0.5 * np.sin(pairs.mean_angle / 2.0) * tolerances.rotation
    lever = tolerances.source == "data"
    tol_t = limit * _pitch_spread(pairs, tolerances.rotation, tolerances.translation, lever)
    dq0, dq4 = pairs.scalar_differences()
    return (dq0 > tol_r) | (dq4 > tol_t)


def _per_image_median(values: np.ndarray, pairs: _Pairs, m: int) -> float:
    """The median over images of each image's median over its pairs (NaN values left out; NaN if none).

    A wrong pose spoils every pair of its image but few pairs of each other image, so this stays near the clean
    pairs' median while fewer than half the images are wrong (the median of all pairs would not: a wrong image
    among six spoils a third of them). Vectorised: each image's values sorted (NaN last), the middle one or two.
    """
    table = np.sort(np.append(np.asarray(values, dtype=float), np.nan)[pairs.partners], axis=1)
    n = np.count_nonzero(np.isfinite(table), axis=1)
    has = n > 0
    if not has.any():
        return math.nan
    rows, n = np.flatnonzero(has), n[has]
    medians = 0.5 * (table[rows, (n - 1) // 2] + table[rows, n // 2])
    return float(np.median(medians))


def _robust_noise(pairs: _Pairs, m: int) -> tuple[float, float]:
    """The data's noise (rad, m): robust sigmas of the screw-angle and pitch differences.

    The rotation noise is the robust scale of ``|cos(ta/2) - cos(tb/2)| / (0.5 sin(theta_m/2))`` (the angle
    difference); the translation noise is the ``sigma_t`` for which the pitch scalar's differences, divided by
    their propagated sigma (:func:`_pitch_spread`, with the axis term), have a robust scale of 1. Robust scale:
    the median over images of each image's median (:func:`_per_image_median`) over the half-normal's 0.674.
    Pairs that hardly rotate (< 0.5 deg) have no angle to compare and are left out.
    """
    dq0, dq4 = pairs.scalar_differences()
    turned = pairs.mean_angle > math.radians(0.5)
    half_sin = np.where(turned, 0.5 * np.sin(pairs.mean_angle / 2.0), 1.0)
    sigma_r = _per_image_median(np.where(turned, dq0 / half_sin, np.nan), pairs, m) / _HALF_NORMAL_MEDIAN
    if not math.isfinite(sigma_r):
        return 0.0, 0.0
    dq4 = np.where(turned, dq4, np.nan)

    def scale(sigma_t: float) -> float:
        spread = _pitch_spread(pairs, sigma_r, sigma_t, lever=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            return _per_image_median(np.where(spread > 0, dq4 / spread, np.nan), pairs, m) / _HALF_NORMAL_MEDIAN

    lo, hi = 1e-9, 1e3
    if not scale(lo) > 1.0:  # the rotation's share explains the pitch differences already
        return sigma_r, 0.0
    if scale(hi) > 1.0:
        return sigma_r, hi
    for _ in range(50):  # bisection on a log scale: the scale falls as sigma_t grows
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if scale(mid) > 1.0 else (lo, mid)
    return sigma_r, math.sqrt(lo * hi)


def data_tolerances(base_H_tool, cam_H_cal) -> PoseTolerances:
    """The default tolerances of the check: the noise the data show.

    ``clip(noise, floor, ceiling)`` for rotation and translation: ``noise`` the data's robust noise (radians,
    metres; ``_robust_noise``), the floor :data:`MIN_ROTATION_NOISE` / :data:`MIN_TRANSLATION_NOISE`, the ceiling
    HALCON's typical tolerances (0.05 rad, 5 mm). A pair is then inconsistent beyond :data:`PAIR_SIGMAS` of them,
    an image named when more than half of its pairs are beyond :data:`IMAGE_SIGMAS`. The ceiling keeps a
    systematic error (a wrong unit or rotation convention spoils every pair, and the noise estimate with them)
    from hiding itself.

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        Robot poses, metres.
    cam_H_cal : (M, 4, 4) float
        Plate poses in the camera frame, metres.
    """
    robot_poses, plates = _checked_poses(base_H_tool, cam_H_cal)
    return _data_tolerances(_pairs(robot_poses, plates), len(robot_poses))


def _data_tolerances(pairs: _Pairs, m: int) -> PoseTolerances:
    sigma_r, sigma_t = _robust_noise(pairs, m)
    rotation = min(max(sigma_r, MIN_ROTATION_NOISE), HALCON_ROTATION_TOLERANCE)
    translation = min(max(sigma_t, MIN_TRANSLATION_NOISE), HALCON_TRANSLATION_TOLERANCE)
    return PoseTolerances(rotation, translation, "data", sigma_r, sigma_t)


def _checked_poses(base_H_tool, cam_H_cal) -> tuple[np.ndarray, np.ndarray]:
    robot_poses = as_transforms(base_H_tool, "base_H_tool")
    plates = as_transforms(cam_H_cal, "cam_H_cal")
    if len(robot_poses) != len(plates):
        raise InputError("cam_H_cal", f"has {len(plates)} poses but base_H_tool has {len(robot_poses)}")
    if len(robot_poses) < 2:
        raise InputError("base_H_tool", f"needs at least 2 poses, got {len(robot_poses)}")
    return robot_poses, plates


def _checked_tolerance(name: str, value):
    if value is None:
        return None
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise InputError(name, f"must be a finite number >= 0 (or None: from the data's noise), got {value!r}")
    return float(value)


def input_pose_diagnostics(
    base_H_tool,
    cam_H_cal,
    rotation_tolerance: float | None = None,
    translation_tolerance: float | None = None,
    robot: str = "articulated",
    images=None,
) -> list[Diagnostic]:
    """What is inconsistent or badly distributed in the input poses, as diagnostics; empty when all is well.

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        Robot poses, the tool in the base frame (as the controller reports them), for both setups; metres.
    cam_H_cal : (M, 4, 4) float
        Plate poses in the camera frame (from the marks, e.g. PnP); metres.
    rotation_tolerance : float, optional
        Expected rotation accuracy of the poses, radians (HALCON's typical 0.05). None (default): from the data's
        noise, :func:`data_tolerances`; the rotation axes are then judged with HALCON's 0.05.
    translation_tolerance : float, optional
        Expected translation accuracy, metres (HALCON's typical 0.005). None (default): from the data's noise.
    robot : {'articulated', 'scara'}
        The kind of robot: a SCARA robot rotates about one axis only.
    images : sequence of int, optional
        The number of each pose's image (default 0 .. M-1), which the diagnostics' ``images`` refer to.

    Returns
    -------
    list of Diagnostic
        Codes 'input-pose-image' (per image whose robot pose disagrees with most of its pairs), 'input-pose-pair'
        (per inconsistent pair, images (i, j)), 'input-poses-not-rotated', 'input-poses-few-rotated',
        'input-robot-not-scara', 'input-robot-maybe-scara', 'input-poses-not-tilted', 'input-poses-few-tilted';
        all 'warning'. Differences in deg and mm.
    """
    robot_poses, plates = _checked_poses(base_H_tool, cam_H_cal)
    rotation_tolerance = _checked_tolerance("rotation_tolerance", rotation_tolerance)
    translation_tolerance = _checked_tolerance("translation_tolerance", translation_tolerance)
    if robot not in ("articulated", "scara"):
        raise InputError("robot", f"must be 'articulated' or 'scara', got {robot!r}")
    m = len(robot_poses)
    numbers = list(range(m)) if images is None else [int(i) for i in images]
    if len(numbers) != m:
        raise InputError("images", f"has {len(numbers)} numbers for {m} poses")
    pairs = _pairs(robot_poses, plates)
    tolerances = _tolerances(pairs, m, rotation_tolerance, translation_tolerance)
    bad = _beyond(pairs, tolerances, tolerances.pair_limit)
    named = _named_images(pairs, _beyond(pairs, tolerances, tolerances.image_limit), m)
    if tolerances.source == "data":  # a named image's finding stands for its pairs
        bad &= ~(np.isin(pairs.i, named) | np.isin(pairs.j, named))
    axis_tolerance = HALCON_ROTATION_TOLERANCE if rotation_tolerance is None else rotation_tolerance
    axes = pairs.axis_robot[pairs.theta_robot > _K * axis_tolerance]
    return (
        _image_diagnostics(pairs, named, m, numbers, tolerances)
        + _pair_diagnostics(pairs, bad, numbers)
        + axis_diagnostics(axes, pairs.count, _K * axis_tolerance, robot)
    )


def _tolerances(pairs: _Pairs, m: int, rotation: float | None, translation: float | None) -> PoseTolerances:
    """The given tolerances (HALCON's semantics), or the data's noise when neither is given.

    One given alone: the other is the data's noise times ``PAIR_SIGMAS / k``, so that HALCON's test (factor k) flags
    it at :data:`PAIR_SIGMAS` robust sigmas.
    """
    if rotation is not None and translation is not None:
        return PoseTolerances(rotation, translation, "given")
    data = _data_tolerances(pairs, m)
    if rotation is None and translation is None:
        return data
    scale = PAIR_SIGMAS / _K
    return PoseTolerances(
        data.rotation * scale if rotation is None else rotation,
        data.translation * scale if translation is None else translation,
        "given",
        data.rotation_noise,
        data.translation_noise,
    )


def _differences(pairs: _Pairs, index) -> tuple[np.ndarray, np.ndarray]:
    """Screw-angle differences (deg) and pitch differences (mm) of the pairs ``index``."""
    dtheta = np.degrees(np.abs(pairs.theta_cam[index] - pairs.theta_robot[index]))
    dd = 1000.0 * np.abs(np.abs(pairs.pitch_cam[index]) - np.abs(pairs.pitch_robot[index]))
    return dtheta, dd


def _pair_diagnostics(pairs: _Pairs, bad: np.ndarray, numbers: list[int]) -> list[Diagnostic]:
    index = np.flatnonzero(bad)
    dtheta, dd = _differences(pairs, index)
    return [
        Diagnostic(
            "input-pose-pair",
            "warning",
            "Inconsistent pose pair ({image[0]},{image[1]}): the robot moved by a different rotation or screw "
            "translation than the camera saw (screw angles differ by {rotation_deg:.3g} deg, translations along the "
            "screw axis by {translation_mm:.3g} mm): check that robot pose and image {image[0]} and {image[1]} "
            "belong together (a pair cannot tell which of the two is off; an image off in most of its pairs is named "
            "alone) and that the robot poses are base_H_tool.",
            images=(numbers[pairs.i[p]], numbers[pairs.j[p]]),
            parameters={"rotation_deg": float(r), "translation_mm": float(t)},
        )
        for p, r, t in zip(index, dtheta, dd)
    ]


def _named_images(pairs: _Pairs, off: np.ndarray, m: int) -> np.ndarray:
    """The images off in more than half of their pairs compared (and in at least two): their indices, ascending."""
    counts = np.bincount(pairs.i[off], minlength=m) + np.bincount(pairs.j[off], minlength=m)
    return np.flatnonzero((counts > pairs.per_image / 2.0) & (counts >= 2))


def _image_diagnostics(
    pairs: _Pairs, named: np.ndarray, m: int, numbers: list[int], tolerances: PoseTolerances
) -> list[Diagnostic]:
    """An 'input-pose-image' per named image; 'input-poses-disagree' instead when they are most of the images."""
    if len(named) == 0:
        return []
    if tolerances.source == "data":
        noise = (
            "{limit:.3g} robust sigmas of the data's noise ({tolerance_deg:.3g} deg, {tolerance_mm:.3g} mm"
            + _clipped_words(tolerances)
            + ")"
        )
    else:
        noise = "{limit:.3g} times the tolerances ({tolerance_deg:.3g} deg, {tolerance_mm:.3g} mm)"
    common = {
        "tolerance_deg": math.degrees(tolerances.rotation),
        "tolerance_mm": 1000.0 * tolerances.translation,
        "tolerances": tolerances.source,
        "limit": tolerances.image_limit,
    }
    if len(named) > m / 2.0:
        dtheta, dd = _differences(pairs, slice(None))
        return [
            Diagnostic(
                "input-poses-disagree",
                "warning",
                "The robot poses and what the camera saw disagree for {count} of the {total} images "
                "(median differences of the pose pairs {rotation_deg:.3g} deg in screw angle, {translation_mm:.3g} "
                "mm along the screw axis; more than half of each image's pairs differ by more than " + noise + "): "
                "not one wrong pose but most of them. Check that the robot poses are base_H_tool, their length unit "
                "and rotation convention, and the setup.",
                images=tuple(numbers[k] for k in named),
                parameters={
                    "count": len(named),
                    "total": m,
                    "rotation_deg": float(np.median(dtheta)),
                    "translation_mm": float(np.median(dd)),
                    **common,
                },
            )
        ]
    out = []
    for k in named:
        dtheta, dd = _differences(pairs, (pairs.i == k) | (pairs.j == k))
        out.append(
            Diagnostic(
                "input-pose-image",
                "warning",
                "The robot pose of image {image[0]} disagrees with what the camera saw: its pose pairs "
                "with the other images differ by a median {rotation_deg:.3g} deg in screw angle and "
                "{translation_mm:.3g} mm along the screw axis, more than half of them by more than " + noise + ". This "
                "robot pose is wrong, or it belongs to another image.",
                images=(numbers[k],),
                parameters={
                    "rotation_deg": float(np.median(dtheta)),
                    "translation_mm": float(np.median(dd)),
                    "pairs": int(pairs.per_image[k]),
                    **common,
                },
            )
        )
    return out


def _clipped_words(tolerances: PoseTolerances) -> str:
    """What of the data's noise is a bound rather than the data's own (the floor, or HALCON's typical tolerance as
    the ceiling), for the messages: '' when both are the data's."""
    kinds = []
    for value, raw, floor in (
        (tolerances.rotation, tolerances.rotation_noise, MIN_ROTATION_NOISE),
        (tolerances.translation, tolerances.translation_noise, MIN_TRANSLATION_NOISE),
    ):
        kinds.append(None if raw is None or value == raw else ("floor" if value == floor else "ceiling"))
    words = {
        "floor": "a floor, the data's own noise is smaller",
        "ceiling": "HALCON's typical tolerance as a ceiling, the data's own noise is larger",
    }
    if kinds[0] == kinds[1]:
        if kinds[0] is None:
            return ""
        both = {"floor": "both floors, the data's own noise is smaller",
                "ceiling": "HALCON's typical tolerances as a ceiling, the data's own noise is larger"}  # fmt: skip
        return ": " + both[kinds[0]]
    parts = [f"the {n} {words[k]}" for n, k in zip(("rotation", "translation"), kinds) if k is not None]
    return ": " + "; ".join(parts)


def check_input_poses(
    base_H_tool,
    cam_H_cal,
    rotation_tolerance: float | None = None,
    translation_tolerance: float | None = None,
    robot: str = "articulated",
) -> list[str]:
    """:func:`input_pose_diagnostics` as sentences (HALCON's procedure returns its warnings as text).

    Images are numbered by their position in the lists given; lengths in metres, the tolerances as there (None:
    from the data's noise).
    """
    diagnostics = input_pose_diagnostics(base_H_tool, cam_H_cal, rotation_tolerance, translation_tolerance, robot)
    return [d.message for d in diagnostics]


def check_problem(
    problem: HandEyeProblem,
    rotation_tolerance: float | None = None,
    translation_tolerance: float | None = None,
    robot: str = "articulated",
) -> list[Diagnostic]:
    """:func:`input_pose_diagnostics` of a problem: its robot poses against its plate poses (metres); the
    diagnostics' images are the problem's.

    The plate poses are those :func:`graphcal.initialize.plate_poses` gives: PnP of an image's marks, or a pose
    observation's measured plate pose.
    """
    return input_pose_diagnostics(
        problem.base_H_tool, plate_poses(problem), rotation_tolerance, translation_tolerance, robot
    )
