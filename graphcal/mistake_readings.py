"""Each usual input mistake's reading of the data, fitted: the chain test's candidates (:mod:`graphcal.mistakes`).

Every robot pose inverted (or the other setup, told apart by where the flange-fixed part sits), a free scale on the
robot's translations (a length unit, the plate's dimensions), a rotation convention's :class:`Reading`, the pairing
shifted or reversed, and each image left out in turn (one bad pose, or that image's corners reversed): each an
:class:`~graphcal.explanations.Explanation` whose closure :func:`graphcal.chain_fit.fit_chain` gives, with the
sentences that name the mistake and the key to change (:class:`~graphcal.explanations.ManifestKeys`).

Frames and units: ``base_H_tool`` (M, 4, 4) maps tool coordinates into the robot base, ``cam_H_cal`` (M, 4, 4) the
plate into the camera, both in metres; messages in degrees and millimetres.
"""

from __future__ import annotations

import math

import numpy as np

from graphcal.chain_fit import (
    ROTATION_EPS,
    TRANSLATION_EPS,
    Closure,
    chain_middles,
    closed_form,
    fit_chain,
    invert_each,
    number_words,
    rms,
    rotation_angle_of,
)
from graphcal.explanations import (
    BAD_POSE_ROTATION,
    BAD_POSE_TRANSLATION,
    OUTLIER,
    Explanation,
    ManifestKeys,
    Reading,
    escape,
)

__all__ = ["flipped_reading", "scaled_reading", "convention_reading", "pairing_readings", "bad_pose_reading"]

# Plausible lengths in a robot cell, metres: a unit mix-up puts the wrong side 1000x away from them.
_CELL_LENGTH = 0.5
# The fewest images a fit that leaves images out may keep.
_FEWEST_KEPT = 4
# Up to this many images each is left out in turn; beyond, a tenth of it: those the as-given fit misses most.
_LEAVE_EACH_OUT = 60


def flipped_reading(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None) -> Explanation | None:
    """Every robot pose inverted: the same chain as the other setup. Which of the two it is, the unknowns' sizes
    tell: the part fixed to the flange (moving: the camera, stationary: the plate) sits closer to it than the
    other unknown to the robot's base."""
    closure = fit_chain(chain_middles(setup, invert_each(base_H_tool)), cam_H_cal, give_up=give_up)
    if closure is None:
        return None
    # The flipped fit has x at the camera's place in the chain, z at the plate's; with the setup kept, the flange-
    # fixed part is x (moving) or z (stationary); with the setup changed, the other.
    near_x = float(np.linalg.norm(closure.x[:3, 3]))
    near_z = float(np.linalg.norm(closure.z[:3, 3]))
    hand_kept, hand_other = (near_x, near_z) if setup == "moving" else (near_z, near_x)
    part = "camera" if setup == "moving" else "plate"
    other = "stationary" if setup == "moving" else "moving"
    if hand_kept <= hand_other:
        declared = keys.transform or "base_H_tool"
        actual = "tool_H_base" if declared == "base_H_tool" else "base_H_tool"
        meaning = "the base in the tool frame" if actual == "tool_H_base" else "the tool in the base frame"
        # Arrays handed to the library are base_H_tool by definition: the fix is to invert them.
        fix = (
            f"set robot_poses.transform: {actual}"
            if keys.transform
            else ("invert every robot pose (a data set's manifest: robot_poses.transform: tool_H_base)")
        )
        return Explanation(
            "tool_H_base", "robot_poses.transform",
            f"the robot poses look like {actual} ({meaning}), not {declared}",
            f"{fix} (setup: {other} would fit as well, but with the {'plate' if setup == 'moving' else 'camera'} "
            f"fixed {number_words(1e3 * hand_other)} mm from the flange)",
            closure,
        )  # fmt: skip
    also, key = "", "setup"
    if keys.pose_pairs:
        flipped = "target_H_cam" if (keys.target_transform or "cam_H_target") == "cam_H_target" else "cam_H_target"
        also = f", or target_poses.transform: {flipped} (the pose pairs cannot tell these two apart)"
        key = "setup or target_poses.transform"
    label = {"moving": "a moving camera (eye-in-hand)", "stationary": "a stationary camera (eye-to-hand)"}
    return Explanation(
        "setup", key,
        f"the data look like {label[other]}, not {label[setup]}",
        f"set setup: {other}{also} (inverting every robot pose would fit as well, but with the {part} fixed "
        f"{number_words(1e3 * hand_kept)} mm from the flange)",
        closure,
    )  # fmt: skip


def scaled_reading(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None) -> Explanation | None:
    """A free scale on the robot's translations: a length unit (x1000), or the plate's dimensions (near 1)."""
    closure = fit_chain(chain_middles(setup, base_H_tool), cam_H_cal, scale=True, give_up=give_up)
    if closure is None or not closure.scale > 0:
        return None
    s = closure.scale  # true robot translations = s x as read, in the plate poses' units
    robot = float(np.median(np.linalg.norm(base_H_tool[:, :3, 3], axis=1)))
    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1)))
    plate_side = "target poses'" if keys.pose_pairs else "plate's"
    if abs(math.log10(s)) > 2.9 and abs(abs(math.log10(s)) - 3) < 0.1:
        # m for mm or mm for m: the side whose lengths lie farther from a robot cell's is the wrong one.
        if _distance_from_cell(robot) >= _distance_from_cell(depth):
            actual = "m" if s > 1 else "mm"
            fix = f"set robot_poses.unit: {actual}"
            if keys.transform is None:  # arrays handed to the library, which takes metres: no manifest to edit
                factor = 1000.0 if s > 1 else 0.001
                fix += f" (arrays: multiply base_H_tool's translations by {factor:g}, the library takes metres)"
            return Explanation(
                "robot-unit", "robot_poses.unit",
                f"the robot poses' translations look like {_unit_words(actual)}, not {_unit_words(_other(actual))} "
                f"(read as {keys.robot_unit or _other(actual)}, the tool is {number_words(robot)} m from the base)",
                fix, closure,
            )  # fmt: skip
        actual = "mm" if s > 1 else "m"
        if keys.pose_pairs:
            key, fix = "target_poses.unit", f"set target_poses.unit: {actual}"
        elif keys.plate_unit is not None:
            key, fix = "target.unit", f"set target.unit: {actual} (or give {keys.plate_key} in {keys.plate_unit})"
        elif keys.plate_key == "points_cal":  # arrays handed to the library, which takes metres
            factor = 0.001 if actual == "mm" else 1000.0
            key, fix = keys.plate_key, f"multiply points_cal by {factor:g} (the library takes metres)"
        else:
            key, fix = keys.plate_key, f"check {keys.plate_key}: its lengths look like {_unit_words(actual)}"
        return Explanation(
            "plate-unit", key,
            f"the {plate_side} lengths look like {_unit_words(actual)}, not {_unit_words(_other(actual))} (read "
            f"so, the plate is {number_words(depth)} m from the camera)",
            fix, closure, lengths=1.0 / s,
        )  # fmt: skip
    factor = 1.0 / s  # on the plate's lengths
    if 0.4 < factor < 2.5 and not keys.pose_pairs:  # a wrong square size, or a circle grid's spacing x2
        size = "larger" if factor > 1 else "smaller"
        fix = f"check {keys.plate_key}"
        if keys.plate_length is not None:
            unit = f" {keys.plate_unit}" if keys.plate_unit else ""
            fix = f"set {keys.plate_key}: {keys.plate_length * factor:.3g}{unit} (now {keys.plate_length:.4g}{unit})"
        # PnP's distances scale with the focal length as with the plate's size: a camera file of another lens or
        # zoom closes the chain about as well (exactly in depth). A wrong plate file is the likelier of the two.
        focal = "long" if factor < 1 else "short"
        return Explanation(
            "plate-size", keys.plate_key,
            f"the plate poses' distances and the robot's motion differ by {100 * abs(factor - 1):.1f} % (the chain "
            f"closes with the plate's lengths x {factor:.4g}): the plate is {100 * abs(factor - 1):.1f} % {size} "
            f"than declared, or else the camera file's focal length is {100 * abs(1 / factor - 1):.1f} % too "
            f"{focal}",
            f"{fix}, or measure the printed plate; if the plate is right, check the camera file (fx, fy x "
            f"{factor:.4g} would close it as well: a camera calibrated for another lens, focus or zoom)",
            closure, lengths=1.0 / s,
        )  # fmt: skip
    return Explanation(
        "scale", f"robot_poses.unit / {'target_poses.unit' if keys.pose_pairs else keys.plate_key}",
        f"the {plate_side} distances and the robot's motion differ by a factor {factor:.4g}",
        f"check robot_poses.unit and {'target_poses.unit' if keys.pose_pairs else keys.plate_key}", closure,
    )  # fmt: skip


def convention_reading(setup: str, reading: Reading, cam_H_cal, give_up=None, fit=fit_chain) -> Explanation | None:
    poses = np.asarray(reading.base_H_tool, dtype=float)
    plates = cam_H_cal if reading.cam_H_cal is None else np.asarray(reading.cam_H_cal, dtype=float)
    if poses.shape != cam_H_cal.shape or plates.shape != cam_H_cal.shape or not np.all(np.isfinite(poses)):
        return None
    if not np.all(np.isfinite(plates)):
        return None
    closure = fit(chain_middles(setup, poses), plates, give_up=give_up)
    return Explanation(reading.mistake, reading.key, escape(reading.cause), escape(reading.fix), closure)


def pairing_readings(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None, fit=fit_chain) -> list:
    """The images paired with the robot poses one later, one earlier, or in reverse order."""
    m = len(base_H_tool)
    if m - 1 < _FEWEST_KEPT:
        return []
    middles = chain_middles(setup, base_H_tool)
    fix = f"check {escape(keys.pairing)}"
    shifted = "the pairing looks shifted by one: {image[%d]} fits the robot pose listed for {image[%d]} (and so on)"
    reverse = "the images look paired with the robot poses in reverse order: {image[0]} fits the pose listed for "
    later = fit(middles[1:], cam_H_cal[:-1], give_up=give_up)
    earlier = fit(middles[:-1], cam_H_cal[1:], give_up=give_up)
    reversed_ = fit(middles[::-1], cam_H_cal, give_up=give_up)
    return [
        Explanation("pairing-shifted", keys.pairing, shifted % (0, 1), fix, later, (0, 1)),
        Explanation("pairing-shifted", keys.pairing, shifted % (1, 0), fix, earlier, (0, 1)),
        Explanation("pairing-reversed", keys.pairing, reverse + "{image[1]}", fix, reversed_, (0, m - 1)),
    ]  # fmt: skip


def bad_pose_reading(
    setup: str, base_H_tool, cam_H_cal, given: Closure, give_up=None, turns=None
) -> Explanation | None:
    """Each image left out in turn (ranked by the closed form alone; beyond :data:`_LEAVE_EACH_OUT` images only the
    few the as-given fit misses most), the best refined; it stands out when the chain of the others misses it by
    :data:`OUTLIER` times their own RMS and by :data:`BAD_POSE_ROTATION` or :data:`BAD_POSE_TRANSLATION`."""
    m = len(base_H_tool)
    if m - 1 < _FEWEST_KEPT:
        return None
    middles = chain_middles(setup, base_H_tool)
    candidates = range(m)
    if m > _LEAVE_EACH_OUT:
        misfit = given.image_rotation / max(given.rotation, ROTATION_EPS) + given.image_translation / max(
            given.translation, TRANSLATION_EPS
        )  # fmt: skip
        candidates = np.argsort(-misfit)[: _LEAVE_EACH_OUT // 10]
    best, best_score = None, math.inf
    for k in candidates:
        keep = np.arange(m) != k
        start = closed_form(middles[keep], cam_H_cal[keep], False)
        if start is None:
            continue
        rot, trans = rms(middles[keep], cam_H_cal[keep], *start, 1.0)
        score = math.log(rot + ROTATION_EPS) + math.log(trans + TRANSLATION_EPS)  # the geometric mean's rank
        if score < best_score:
            best, best_score = int(k), score
    if best is None:
        return None
    keep = np.arange(m) != best
    closure = fit_chain(middles[keep], cam_H_cal[keep], give_up=give_up)
    if closure is None:
        return None
    chain = closure.x @ middles[best] @ closure.z
    miss_rot = rotation_angle_of(cam_H_cal[best][:3, :3].T @ chain[:3, :3])
    miss_trans = float(np.linalg.norm(chain[:3, 3] - cam_H_cal[best][:3, 3]))
    outlying = max((miss_rot + ROTATION_EPS) / (closure.rotation + ROTATION_EPS),
                   (miss_trans + TRANSLATION_EPS) / (closure.translation + TRANSLATION_EPS))  # fmt: skip
    stands_out = outlying >= OUTLIER and (miss_rot >= BAD_POSE_ROTATION or miss_trans >= BAD_POSE_TRANSLATION)
    turn = None if turns is None else turns[best]
    if stands_out and turn is not None and _meets(chain, cam_H_cal[best] @ turn, closure):
        return Explanation(
            "reversed-corners", "observations",
            "the corners of {image[0]} look reversed: its plate pose turned 180 deg about the plate's normal fits the "
            f"robot pose (the chain of the others misses it by {number_words(math.degrees(miss_rot))} deg / "
            f"{number_words(1e3 * miss_trans)} mm as detected)",
            "check the detection's corner order (or leave the image and its pose out: {option[drop_outlier_images]} "
            "does)", closure, (best,), True,
        )  # fmt: skip
    return Explanation(
        "bad-pose", "robot_poses.files",
        "the robot pose of {image[0]} does not fit the others (the chain of the others misses its plate pose "
        f"by {number_words(math.degrees(miss_rot))} deg / {number_words(1e3 * miss_trans)} mm)",
        "check that image's pose file, or leave the image out", closure, (best,), stands_out,
    )  # fmt: skip


def _meets(chain: np.ndarray, plate: np.ndarray, closure: Closure) -> bool:
    """The chain through an image meets its plate pose as the others' do: by less than :data:`OUTLIER` times their
    RMS and less than both :data:`BAD_POSE_ROTATION` and :data:`BAD_POSE_TRANSLATION`."""
    rot = rotation_angle_of(plate[:3, :3].T @ chain[:3, :3])
    trans = float(np.linalg.norm(chain[:3, 3] - plate[:3, 3]))
    outlying = max((rot + ROTATION_EPS) / (closure.rotation + ROTATION_EPS),
                   (trans + TRANSLATION_EPS) / (closure.translation + TRANSLATION_EPS))  # fmt: skip
    return outlying < OUTLIER and rot < BAD_POSE_ROTATION and trans < BAD_POSE_TRANSLATION


def _distance_from_cell(length: float) -> float:
    """How many decades a length lies from a robot cell's (0.5 m)."""
    return abs(math.log10(max(length, 1e-12) / _CELL_LENGTH))


def _other(unit: str) -> str:
    return "mm" if unit == "m" else "m"


def _unit_words(unit: str) -> str:
    return {"m": "metres", "mm": "millimetres"}[unit]
