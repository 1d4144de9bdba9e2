"""Which parameters the data can determine, and what to do about the ones it cannot.

Two known structural degeneracies of the chain ``cam_H_cal_i = X A_i Z`` are handled before the optimisation:

* **Single-axis robot motion** (SCARA and planar robots: every relative motion ``inv(A_i) A_j`` rotates about one
  axis). A translation of the plate pose ``Z`` along that axis (in ``Z``'s parent frame: the base for a moving
  camera, the tool for a stationary one) is absorbed by a translation of ``X``: it is unobservable. It is held at
  its start value (give the true value in the start pose), with a :class:`GraphcalWarning` naming the parameter:
  a coordinate of ``Z``'s translation when the axis is a coordinate axis (``baseTz`` when the axis is base z),
  otherwise the component along the axis.
* **Telecentric cameras** cannot see depth along the optical axis: ``X``'s translation along camera z (``camTz``)
  is held the same way.

Anything else that leaves the information matrix singular raises :class:`DegenerateMotionError` naming the
directions, before any optimisation (pure translations: the three translations of ``Z`` are free unless held).

The information matrix is examined in scaled units: translations are divided by a length scale, the median
camera-to-plate distance, so that a 1 mm error and a 1 mrad error at 1 m compare (docs/quality.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graphcal import _linalg
from graphcal.diagnostics import Diagnostic
from graphcal.engine.unknowns import PARAMETER_NAMES, AxisHeldPoseUnknown, PoseUnknown, Unknown
from graphcal.errors import DegenerateMotionError

__all__ = [
    "MotionAnalysis",
    "analyse_motion",
    "hold_unobservable",
    "check_observable",
    "SIGNIFICANT_ROTATION_DEG",
    "SINGLE_AXIS_SPREAD_DEG",
    "UNOBSERVABLE_RATIO",
    "WEAK_RATIO",
]

# A relative motion whose rotation is smaller than this does not define a reliable rotation axis.
SIGNIFICANT_ROTATION_DEG = 5.0
# Significant rotation axes whose RMS angle to their mean is below this: single-axis motion. Robot pose noise of
# 0.1 (0.2) deg gives about 0.5 (1.1) deg on SCARA data; an articulated robot's poses give tens of degrees.
SINGLE_AXIS_SPREAD_DEG = 2.0
# A direction whose scaled information is below this fraction of the largest eigenvalue is unobservable.
UNOBSERVABLE_RATIO = 1e-10
# ... and below this, weakly observable: a warning names it (healthy data: above 1e-5).
WEAK_RATIO = 1e-7
# Relative motions are taken against this many reference images (linear cost in the number of images).
_REFERENCES = 8
# Axes this close to a coordinate axis are treated as that axis (so the held parameter is a tuple value).
_COORDINATE_AXIS_DEG = 0.5
# The flat entries of a rotation whose differences are twice sin(angle) times its axis (r21 - r12, r02 - r20,
# r10 - r01), as index arrays (a list is converted on every call).
_AXIS_PLUS = np.array([7, 2, 3])
_AXIS_MINUS = np.array([5, 6, 1])


@dataclass(frozen=True)
class MotionAnalysis:
    """What the robot motion allows.

    Attributes
    ----------
    kind : {'general', 'single_axis', 'translation_only'}
    axis : (3,) float or None
        For 'single_axis': the common rotation axis, unit vector in the plate pose's parent frame.
    max_rotation_deg : float
        Largest rotation between two robot poses.
    axis_spread_deg : float
        RMS angle between the significant rotation axes and their mean (0 for 'translation_only').
    """

    kind: str
    axis: np.ndarray | None
    max_rotation_deg: float
    axis_spread_deg: float


def analyse_motion(middles: np.ndarray) -> MotionAnalysis:
    """Classify the robot motion from the chain constants ``A_i`` (M, 4, 4).

    The relative motions ``inv(A_r) A_j`` map the plate pose's parent frame into itself; their rotation axes are
    in that frame. They are taken against up to ``_REFERENCES`` reference images spread over the sequence (all
    pairs would cost M^2: 50 s at 1000 images), which sees every motion that the robot makes relative to them.
    """
    m = len(middles)
    # (the references: np.unique(np.linspace(0, m - 1, k).round()), from the list of k values)
    k = min(m, _REFERENCES)
    refs = sorted({round(i * (m - 1) / (k - 1)) for i in range(k)}) if k > 1 else [0] * k
    inv = _linalg.inv(middles[refs])  # (numpy.linalg's LAPACK calls without their wrappers: the same bits)
    rel = np.matmul(inv[:, None, :3, :3], middles[None, :, :3, :3]).reshape(-1, 9)
    # (the flat entries: w = (r21 - r12, r02 - r20, r10 - r01), the trace r00 + r11 + r22, as np.trace adds them)
    w = rel[:, _AXIS_PLUS] - rel[:, _AXIS_MINUS]
    sin = 0.5 * np.sqrt((w * w).sum(axis=1))  # (np.linalg.norm's arithmetic)
    cos = (rel[:, 0] + rel[:, 4] + rel[:, 8] - 1.0) / 2.0
    angle = np.arctan2(sin, cos)
    max_angle = float(angle.max()) if len(angle) else 0.0
    significant = np.degrees(angle) >= SIGNIFICANT_ROTATION_DEG
    rel = rel.reshape(-1, 3, 3)
    if not significant.any():
        return MotionAnalysis("translation_only", None, float(np.degrees(max_angle)), 0.0)
    regular = significant & (sin > 1e-9)
    a = w[regular] / (2.0 * sin[regular, None])
    half_turns = significant & ~regular
    if half_turns.any():  # 180 degrees: the axis from the symmetric part
        axes = [a] + [np.linalg.eigh(r + r.T)[1][:, -1][None] for r in rel[half_turns]]
        a = np.concatenate(axes)
    # Sign-insensitive mean axis: the principal eigenvector of sum(a a^T).
    _, v = _linalg.eigh(a.T @ a)
    mean = v[:, -1]
    # (|cos| >= 0: clipping at 1 is np.clip's; the mean as its sum / size)
    off = np.arccos(np.minimum(np.abs(a @ mean), 1.0)) ** 2
    spread = float(np.degrees(np.sqrt(off.sum() / off.size)))
    kind = "single_axis" if spread <= SINGLE_AXIS_SPREAD_DEG else "general"
    return MotionAnalysis(kind, mean if kind == "single_axis" else None, float(np.degrees(max_angle)), spread)


def _hold_along(unknown: Unknown, axis: np.ndarray, role: str) -> tuple[Unknown, str | None]:
    """``unknown`` with its translation along ``axis`` (parent frame) held; and a description of what was held."""
    axis = axis / np.linalg.norm(axis)
    k = int(np.argmax(np.abs(axis)))
    aligned = np.degrees(np.arccos(min(1.0, abs(axis[k])))) <= _COORDINATE_AXIS_DEG
    keyword = f"{role}{('Tx', 'Ty', 'Tz')[k]}"
    if isinstance(unknown, PoseUnknown) and unknown.pose_type.order_of_transform == "Rp+T" and aligned:
        if k in unknown.held:
            return unknown, None
        if unknown.kind == "pose3" or unknown.kind == "reduced":
            held = PoseUnknown(
                unknown.name, unknown.start, unknown.pose_type, unknown.held | {k}, start_params=unknown.start_params
            )
            value = unknown.start_params[k]
            return (
                held,
                f"{unknown.name}.{PARAMETER_NAMES[k]} (HALCON {keyword}) held at its start value {value:.6g} (the "
                "poses' length unit)",
            )
    if isinstance(unknown, PoseUnknown) and unknown.kind == "pose3":
        along = AxisHeldPoseUnknown(unknown.name, unknown.start, unknown.pose_type, axis)
        component = float(axis @ unknown.start[:3, 3])
        return along, (
            f"the translation of {unknown.name} along ({axis[0]:.4f}, {axis[1]:.4f}, {axis[2]:.4f}) of its parent "
            f"frame held at its start value {component:.6g} (the poses' length unit)"
        )
    raise DegenerateMotionError(
        f"the translation of {unknown.name} along ({axis[0]:.4f}, {axis[1]:.4f}, {axis[2]:.4f}) is unobservable, "
        "and it cannot be held together with the parameters already held: hold it yourself (a translation "
        "parameter of an 'Rp+T' pose type along that axis) or free the other held parameters"
    )


def hold_unobservable(
    middles: np.ndarray, camera, x: Unknown, z: Unknown
) -> tuple[Unknown, Unknown, list[Diagnostic], MotionAnalysis]:
    """Hold what single-axis motion or a telecentric camera leaves unobservable.

    Parameters
    ----------
    middles : (M, 4, 4) float
    camera : CameraModel or None
        None when there are no marks (pose observations only).
    x, z : PoseUnknown
        Camera pose X and plate pose Z.

    Returns
    -------
    x, z : the unknowns, possibly with a parameter held
    diagnostics : list of Diagnostic
        One per parameter held (codes 'held-single-axis', 'held-telecentric-depth').
    motion : MotionAnalysis
    """
    motion = analyse_motion(middles)
    diagnostics = []
    if motion.axis is not None:  # single-axis motion
        z, held = _hold_along(z, motion.axis, "base")
        if held:
            diagnostics.append(
                Diagnostic(
                    "held-single-axis",
                    "warning",
                    "All robot rotations are about one axis (their axes agree within {spread_deg:.2f} deg): the "
                    "plate's offset along that axis is not observable; {held}. Put its true value in the start pose, "
                    "or add robot poses tilted about another axis.",
                    parameters={"spread_deg": motion.axis_spread_deg, "held": held, "axis": motion.axis.tolist()},
                )
            )
    if camera is not None and camera.is_telecentric:
        x, held = _hold_along(x, np.array([0.0, 0.0, 1.0]), "cam")
        if held:
            diagnostics.append(
                Diagnostic(
                    "held-telecentric-depth",
                    "warning",
                    "A telecentric camera does not see depth along its optical axis: {held}. Put its true value in "
                    "the start pose if you need it.",
                    parameters={"held": held},
                )
            )
    return x, z, diagnostics, motion


def check_observable(information: np.ndarray, x, z, length_scale: float) -> list[Diagnostic]:
    """Raise DegenerateMotionError if the scaled information matrix has an (almost) null direction.

    Returns a diagnostic ('weak-direction') for each weakly observable direction (scaled information below
    ``WEAK_RATIO`` of the largest): the result is then valid but uncertain along them, and depends on the start
    values there.

    Parameters
    ----------
    information : (n, n) float
        J^T J over the free variables, X first.
    x, z : unknowns
    length_scale : float
        Translations are divided by it (the median camera-to-plate distance).
    """
    scales, free = [], []
    for unknown in (x, z):
        if unknown.kind == "constant":
            continue
        scales.append(unknown.variable_scales(length_scale))
        free.append(unknown)
    if not scales:
        return []
    d = np.concatenate(scales)
    scaled = information * (d[:, None] * d)  # variable = d * dimensionless variable (np.outer's products)
    lam, vec = _linalg.eigh(scaled)
    if lam[-1] <= 0:
        raise DegenerateMotionError("the data carry no information about the unknown poses")
    eigenvalues = lam.tolist()  # (ascending; the comparisons below in Python floats, as numpy's)

    def describe(k) -> str:
        labels = [label for unknown in free for label in _variable_labels(unknown)]  # (only a weak direction's)
        v = vec[:, k]
        top = np.argsort(-np.abs(v))[:3]
        return " + ".join(f"{v[i]:+.2f} {labels[i]}" for i in top if abs(v[i]) > 0.1)

    null = [k for k, v in enumerate(eigenvalues) if v < UNOBSERVABLE_RATIO * eigenvalues[-1]]
    if len(null) == 0:
        weak = [k for k, v in enumerate(eigenvalues) if v < WEAK_RATIO * eigenvalues[-1]]
        return [
            Diagnostic(
                "weak-direction",
                "warning",
                "A direction of the unknowns is only weakly determined by the data (scaled information {ratio:.2g} "
                "of the strongest): {direction}. Its estimate is uncertain (see the covariance) and leans on the "
                "start values: rotate the robot about more varied axes.",
                parameters={"ratio": float(lam[k] / lam[-1]), "direction": describe(k)},
            )
            for k in weak
        ]
    parts = [describe(k) for k in null]
    raise DegenerateMotionError(
        f"{len(null)} direction(s) of the unknowns are not observable from this robot motion "
        f"(scaled information below {UNOBSERVABLE_RATIO:g} of the largest): " + "; ".join(parts) + ". "
        "Rotate the robot about at least two different axes between images, or hold the parameters named "
        "(pure translations: hold the plate pose's three translations)."
    )


def _variable_labels(unknown) -> list[str]:
    if isinstance(unknown, AxisHeldPoseUnknown):
        return [f"{unknown.name}.w{i}" for i in "xyz"] + [f"{unknown.name}.t_perp{i}" for i in (1, 2)]
    if unknown.kind == "pose3":  # gtsam tangent: rotation, then translation in the pose's own (body) frame
        return [f"{unknown.name}.rot_{a}" for a in "xyz"] + [f"{unknown.name}.body_t{a}" for a in "xyz"]
    return [f"{unknown.name}.{PARAMETER_NAMES[i]}" for i in unknown.free]
