"""Which usual input mistake explains data whose pose chain does not close.

The chain ``cam_H_cal_i = X A_i Z`` ties every image's plate pose (PnP of its marks, or a measured target pose) to
its robot pose. When it does not close, or closes badly, the cause is rarely noise: it is one of a few mistakes in
the inputs, and each has a reading of the data under which the chain closes again. :func:`diagnose` fits the chain
under each reading and names the one that closes it, with the manifest key to change:

=====================  ==================================================  ==========================================
mistake                the data re-read as                                 key
=====================  ==================================================  ==========================================
pose direction         every robot pose inverted                           ``robot_poses.transform``
setup                  the other setup: the same chain as inverted poses,  ``setup``
                       told apart by where the flange-fixed part sits
length unit            a free scale on the robot's translations, near      ``robot_poses.unit`` or ``target.unit``
                       1000 or 1/1000
plate dimensions       that scale, near 1 (a 26.2 mm square declared       the target's lengths (``target.square``,
                       25 mm gives 25/26.2); a camera file's focal length  ``mark_dist``, ``spacing`` ...), or else
                       off scales PnP's distances alike: named second      the camera file's focal length
rotation convention    the raw numbers under another convention            the pose format's
                       (:class:`Reading`, built by the data-set layer)
pairing                shifted by one either way, reversed                 the pairing (``indices``, ``images``, ...)
one bad pose           each image left out in turn                         that image's pose file
reversed corners       that image's plate pose turned 180 deg about its    the detection's corner order
                       normal (:mod:`graphcal.corner_order`)
all poses equal        tested directly: every robot pose the same          ``robot_poses.files``
=====================  ==================================================  ==========================================

Each reading is fitted the same way (:mod:`graphcal.chain_fit`): rotations by OpenCV's SHAH closed form (AX = ZB),
translations (and the scale) by linear least squares, then a least-squares refinement of the rotation and
translation residuals, each weighted by its own RMS. The closure of a reading is the RMS over its images of the
rotation angle (rad) and the translation distance (m) between ``X A_i Z`` and the plate pose, each corrected for the
parameters fitted (``sqrt(3 sum / (3 M - p / 2))``). A reading is named only when

* as given, the chain closes badly: rotation RMS above :data:`ROTATION_FLOOR` or translation RMS above
  :data:`TRANSLATION_FLOOR` (below both, nothing is tested);
* it closes one of the two at least :data:`RATIO` times better than as given, one that closed badly as given (above
  its floor: a gain below it is noise, such as the microns any scale leaves on 3 images), and the other no more
  than :data:`GUARD` times worse;
* it does not close the rotations alone (:meth:`Explanation.rotations_only`: translations left above
  :data:`UNEXPLAINED_TRANSLATION`, less than :data:`TRANSLATION_GAIN` times better), nor, a scale that is no unit,
  the translations alone (:meth:`Explanation.translations_only`: rotations left above
  :data:`UNEXPLAINED_ROTATION`, which a rotation convention explains, not a length);
* one bad pose, in addition: the chain of the other images misses the left-out one by :data:`OUTLIER` times their
  own RMS, and by :data:`BAD_POSE_ROTATION` or :data:`BAD_POSE_TRANSLATION` (a gross mistake);
* every other reading that passes is at least :data:`LEAD` times weaker (by the geometric mean of its two ratios):
  otherwise both are reported and neither is named.

Frames and units: ``base_H_tool`` (M, 4, 4) maps tool coordinates into the robot base, ``cam_H_cal`` (M, 4, 4) the
plate into the camera, both in metres; closures in radians and metres, messages in degrees and millimetres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from graphcal.chain_fit import (
    ROTATION_EPS,
    TRANSLATION_EPS,
    Closure,
    chain_middles,
    closed_form,
    fit_as_given,
    fit_chain,
    fit_unless_rotations_above,
    invert_each,
    number_words,
    rms,
    rotation_angle_of,
)
from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError, InputMistakeError

__all__ = [
    "ROTATION_FLOOR",
    "TRANSLATION_FLOOR",
    "RATIO",
    "UNEXPLAINED_TRANSLATION",
    "TRANSLATION_GAIN",
    "UNEXPLAINED_ROTATION",
    "GUARD",
    "LEAD",
    "OUTLIER",
    "BAD_POSE_ROTATION",
    "BAD_POSE_TRANSLATION",
    "HOPELESS",
    "MISTAKES",
    "Closure",
    "Reading",
    "ManifestKeys",
    "Explanation",
    "Diagnosis",
    "diagnose",
]

#: As given, a chain that closes better than both floors (RMS over the images) is not searched for mistakes.
ROTATION_FLOOR = math.radians(0.05)
TRANSLATION_FLOOR = 0.5e-3
#: A reading is named when it closes the rotation or the translation RMS this many times better than as given ...
RATIO = 4.0
#: ... the other no more than this many times worse ...
GUARD = 1.5
#: ... and every other reading that passes is this many times weaker (geometric mean of its two ratios).
LEAD = 2.0
#: A reading that closes the rotations but leaves translations above this (m) ... (Explanation.rotations_only)
UNEXPLAINED_TRANSLATION = 10e-3
#: ... no more than this many times better than as given explains the rotations only.
TRANSLATION_GAIN = 2.0
#: A scale that is no unit (plate size, a factor outside the ranges) leaving rotations above this (rad) explains the
#: translations only (Explanation.translations_only): the real sets close to 4.2 deg at most (camodocal's), a
#: rotation convention mistake leaves 10-25 deg.
UNEXPLAINED_ROTATION = math.radians(10.0)
#: One bad pose: the chain of the other images misses the left-out one by this many times their own RMS, and by
#: at least one of these (rad, m): a gross mistake (another image's pose, a typo); an image off by less is the
#: error budget's to find (graphcal.budget's screening).
OUTLIER = 10.0
BAD_POSE_ROTATION = math.radians(3.0)
BAD_POSE_TRANSLATION = 0.03
#: A reading's fit that after the first round of its refinement closes this many times worse than GUARD x the
#: as-given chain, by that round's measure (rotation RMS at the plate's distance and translation RMS, added in
#: squares: what the round minimises), is refined no further: a reading that can pass closes within GUARD of the
#: as-given chain in both, so within GUARD by that measure at the round's minimum (the factor is the margin for a
#: round that stops short of it). docs/benchmarks.md, "The job around calibrate()".
HOPELESS = 10.0

#: The mistakes :func:`diagnose` can name, by code (readings add their own, e.g. ``'angles-radians'``).
MISTAKES = {
    "tool_H_base": "the robot poses are the other direction (tool_H_base for base_H_tool, or the reverse)",
    "setup": "the setup is the other one (moving for stationary, or the reverse)",
    "robot-unit": "the robot poses' length unit (m for mm, or the reverse)",
    "plate-unit": "the plate's (or the target poses') length unit",
    "plate-size": "the plate's dimensions (a square size or mark distance off by a few per cent)",
    "scale": "a scale between the plate poses and the robot's motion that is no unit",
    "pairing-shifted": "the images paired with the robot poses shifted by one",
    "pairing-reversed": "the images paired with the robot poses in reverse order",
    "bad-pose": "one robot pose that does not belong to its image",
    "reversed-corners": "one image's marks detected in reversed order (its plate pose turned 180 deg)",
    "poses-equal": "every robot pose the same",
}

# How each reading re-read the data, for the note that names the closest one.
_READINGS = {
    "tool_H_base": "every robot pose inverted",
    "setup": "the other setup",
    "robot-unit": "a scale on the lengths",
    "plate-unit": "a scale on the lengths",
    "plate-size": "a scale on the lengths",
    "scale": "a scale on the lengths",
    "angles-radians": "the angles as radians",
    "euler-order": "another Euler order",
    "quaternion-order": "the other quaternion order",
    "pairing-shifted": "the pairing shifted by one",
    "pairing-reversed": "the pairing reversed",
    "bad-pose": "one image left out",
    "reversed-corners": "one image left out",
}
# Robot poses closer than this to the first one (rad, m) are the same pose.
_SAME_POSE = 1e-6
# Plausible lengths in a robot cell, metres: a unit mix-up puts the wrong side 1000x away from them.
_CELL_LENGTH = 0.5
# The fewest images a fit that leaves images out may keep.
_FEWEST_KEPT = 4
# Up to this many images each is left out in turn; beyond, a tenth of it: those the as-given fit misses most.
_LEAVE_EACH_OUT = 60


@dataclass(frozen=True)
class Reading:
    """The robot poses read under another convention than the inputs declare (radians for degrees, the other
    quaternion order, another Euler order): the data-set layer builds them from the raw numbers.

    Attributes
    ----------
    mistake : str
        Its code, e.g. ``'angles-radians'``.
    key : str
        What to change (a manifest key, or the files' field).
    cause : str
        What the data look like, e.g. ``'the quaternions look like wxyz (scalar first), not xyzw'``.
    fix : str
        What to do, e.g. ``'set robot_poses.quaternion_order: wxyz'``.
    base_H_tool : (M, 4, 4) float
        The robot poses under this reading, metres, one per image of the data it is tested against.
    cam_H_cal : (M, 4, 4) float or None
        The plate poses under this reading (a measured target pose read another way, e.g. its quaternions in the
        other order), metres; None: the plate poses as given.
    """

    mistake: str
    key: str
    cause: str
    fix: str
    base_H_tool: np.ndarray
    cam_H_cal: np.ndarray | None = None

    def subset(self, images: Sequence[int]) -> Reading:
        """The reading of the images listed only."""
        plates = None if self.cam_H_cal is None else np.asarray(self.cam_H_cal)[list(images)]
        return replace(self, base_H_tool=np.asarray(self.base_H_tool)[list(images)], cam_H_cal=plates)


@dataclass(frozen=True)
class ManifestKeys:
    """How the messages name the inputs: the manifest's keys and what they declare now.

    The defaults suit arrays handed to the library (``base_H_tool``, a plate); the data-set layer
    (:func:`graphcal.datasets.readings.manifest_keys`) fills in the manifest's own.

    Attributes
    ----------
    transform : {'base_H_tool', 'tool_H_base'} or None
        What ``robot_poses.transform`` declares; None: robot poses handed over as ``base_H_tool`` arrays.
    robot_unit : str or None
        What ``robot_poses.unit`` declares.
    plate_key : str
        The target's length key (``target.square``, ``target.mark_dist``, ``target.file`` ...).
    plate_length : float or None
        Its value as declared, in ``plate_unit``.
    plate_unit : str or None
        What ``target.unit`` declares (None when a file gives the lengths).
    pairing : str
        The keys that pair images and robot poses.
    pose_pairs : bool
        The plate poses are measured target poses (``target_poses``), not PnP of marks.
    target_transform, target_unit : str or None
        What ``target_poses.transform`` and ``target_poses.unit`` declare (pose pairs).
    """

    transform: str | None = None
    robot_unit: str | None = None
    plate_key: str = "the target's lengths"
    plate_length: float | None = None
    plate_unit: str | None = None
    pairing: str = "the pairing (indices, images, robot_poses.files)"
    pose_pairs: bool = False
    target_transform: str | None = None
    target_unit: str | None = None


@dataclass(frozen=True)
class Explanation:
    """One reading of the data that was tested, and how well the chain closes under it.

    Attributes
    ----------
    mistake : str
        Its code (:data:`MISTAKES`, or a :class:`Reading`'s).
    key : str
        What to change.
    cause, fix : str
        Sentences; templates of :class:`graphcal.Diagnostic` (``{image[k]}`` names ``images[k]``).
    closure : Closure or None
        None when the reading could not be fitted.
    images : tuple of int
        The images the sentences name (the bad pose; a pair of the shifted pairing).
    lengths : float
        What turns the fit's lengths into true ones for the message (the plate's scale: the plate poses'
        translations are off by it); the ratios compare the fit's own.
    stands_out : bool
        False for a left-out image that the chain of the others misses by less than :data:`OUTLIER` times their
        RMS, or by less than both :data:`BAD_POSE_ROTATION` and :data:`BAD_POSE_TRANSLATION`: then it is not named,
        however much better the others close.
    """

    mistake: str
    key: str
    cause: str
    fix: str
    closure: Closure | None
    images: tuple = ()
    stands_out: bool = True
    lengths: float = 1.0

    def ratios(self, given: Closure) -> tuple[float, float]:
        """(rotation, translation): how many times better than ``given`` the chain closes; (0, 0) unfitted."""
        return (0.0, 0.0) if self.closure is None else self.closure.ratios(given)

    def passes(self, given: Closure) -> bool:
        """One RMS :data:`RATIO` times better than as given and above its floor as given (:data:`ROTATION_FLOOR`,
        :data:`TRANSLATION_FLOOR`), the other at most :data:`GUARD` times worse, and not :meth:`rotations_only`."""
        rot, trans = self.ratios(given)
        # The RMS it closes RATIO times better must have closed badly as given (above its floor): a gain below the
        # floor is noise (3 images close the translations to microns under any scale).
        gain = (rot >= RATIO and given.rotation > ROTATION_FLOOR) or (
            trans >= RATIO and given.translation > TRANSLATION_FLOOR
        )
        return (
            self.stands_out
            and gain
            and min(rot, trans) >= 1.0 / GUARD
            and not self.rotations_only(given)
            and not self.translations_only()
        )

    def rotations_only(self, given: Closure) -> bool:
        """The reading closes the rotations (:data:`RATIO` times better) but leaves translations that close badly
        (above :data:`UNEXPLAINED_TRANSLATION`) less than :data:`TRANSLATION_GAIN` times better. A reading that
        changes the rotations (another setup, inverted poses, another convention, another pairing) changes the
        chain's translations through them: one that is the mistake closes both. A rotation convention of the
        robot poses (a quaternion order) can mimic the other setup in the rotations alone."""
        if self.closure is None:
            return False
        rot, trans = self.ratios(given)
        return rot >= RATIO and trans < TRANSLATION_GAIN and self.closure.translation > UNEXPLAINED_TRANSLATION

    def translations_only(self) -> bool:
        """A scale that is no unit (the plate's size, or a factor outside every range tried) leaving rotations that
        do not close (above :data:`UNEXPLAINED_ROTATION`): no length changes a rotation, so the scale only shrinks
        the robot's motion to hide a rotation mistake (another Euler order closes the translations too)."""
        return (
            self.mistake in ("plate-size", "scale")
            and self.closure is not None
            and self.closure.rotation > UNEXPLAINED_ROTATION
        )

    def strength(self, given: Closure) -> float:
        """The geometric mean of the two ratios."""
        rot, trans = self.ratios(given)
        return math.sqrt(rot * trans)


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose` found.

    Attributes
    ----------
    given : Closure or None
        The chain as given (None: too few images, or the robot poses are all equal).
    tested : tuple of Explanation
        Every reading tried.
    cause : Explanation or None
        The one named.
    note : str
        Why nothing is named (or what else fits).
    """

    given: Closure | None
    tested: tuple = ()
    cause: Explanation | None = None
    note: str = ""

    @property
    def named(self) -> bool:
        return self.cause is not None

    def template(self) -> str:
        """The finding as a :class:`graphcal.Diagnostic` template (``{image[k]}`` fields)."""
        c = self.cause
        if c is None:
            return _escape(self.summary())
        if c.closure is None or self.given is None:
            return f"{c.cause}: {c.fix}"
        return (
            f"{c.cause}: {c.fix} (the chain closes to {c.closure.words(c.lengths)} that way, {self.given.words()} as "
            "given)" + (f"; {_escape(self.note)}" if self.note else "")
        )

    def summary(self, image_name=None) -> str:
        """One sentence: the named cause, or how the chain closes and why nothing is named.

        ``image_name`` maps an image index to its name (default ``'image <index>'``).
        """
        if self.cause is not None:
            return self.diagnostic().format(image_name or _image_words)
        if self.given is None:
            return self.note
        return f"the chain closes to {self.given.words()} as given; " + self.note

    def diagnostic(self) -> Diagnostic | None:
        """The named cause as an error-severity :class:`graphcal.Diagnostic` (code ``'input-mistake'``)."""
        c = self.cause
        if c is None:
            return None
        params = {"mistake": c.mistake, "key": c.key}
        if self.given is not None:
            params.update(given_rotation_deg=math.degrees(self.given.rotation),
                          given_translation_mm=1e3 * self.given.translation)  # fmt: skip
        if c.closure is not None:
            params.update(rotation_deg=math.degrees(c.closure.rotation),
                          translation_mm=1e3 * c.closure.translation * c.lengths, scale=c.closure.scale)  # fmt: skip
        return Diagnostic("input-mistake", "error", self.template(), images=c.images, parameters=params)

    def error(self, image_name=None) -> InputMistakeError:
        """The named cause as the error to raise: the key to change, the sentence (images by ``image_name``)."""
        if self.cause is None:
            raise ValueError("no mistake is named")
        return InputMistakeError(self.cause.key, self.summary(image_name), self.cause.mistake, self.cause.images)

    def as_dict(self) -> dict:
        """The record as plain JSON values (closures in deg and mm)."""
        return {
            "named": None if self.cause is None else {"mistake": self.cause.mistake, "key": self.cause.key},
            "given": None if self.given is None else self.given.as_dict(),
            "tested": [
                {"mistake": e.mistake, "key": e.key, "closure": None if e.closure is None else e.closure.as_dict()}
                for e in self.tested
            ],
            "summary": self.summary(),
        }


def diagnose(
    setup: str,
    base_H_tool,
    cam_H_cal,
    *,
    readings: Sequence[Reading] = (),
    keys: ManifestKeys | None = None,
    turns: Sequence | None = None,
    named_only: bool = False,
) -> Diagnosis:
    """Test the usual input mistakes against the data; name the one that closes the chain (module docstring).

    Parameters
    ----------
    setup : {'moving', 'stationary'}
        As declared.
    base_H_tool : (M, 4, 4) float
        The robot poses as read, metres.
    cam_H_cal : (M, 4, 4) float
        Each image's plate pose (PnP of its marks, or measured), metres.
    readings : sequence of Reading
        The robot poses under the other conventions the inputs may have meant (the data-set layer's).
    keys : ManifestKeys, optional
        How the messages name the inputs.
    turns : sequence of (4, 4) float or None, optional
        Each image's plate turned 180 deg about its normal (:func:`graphcal.corner_order.plate_turn`; None for an
        image without one): an image the chain of the others misses, but meets with its plate pose so turned,
        has its corners in reversed order (code ``'reversed-corners'``), not a bad robot pose.
    named_only : bool
        Only what is named matters (``graphcal calibrate``): a reading under which no fit can close the rotations
        within :data:`GUARD` times the as-given chain (:func:`graphcal.chain_fit.rotation_floor`, with a margin of
        2: its pairwise turns differ from the plate's too much) cannot pass and is not fitted (its closure None).
        The same mistake is named, in the same words; a note that names the closest reading may name another.

    Returns
    -------
    Diagnosis
    """
    if setup not in ("moving", "stationary"):
        raise InputError("setup", f"must be 'moving' or 'stationary', got {setup!r}")
    keys = keys or ManifestKeys()
    base_H_tool = np.asarray(base_H_tool, dtype=float)
    cam_H_cal = np.asarray(cam_H_cal, dtype=float)
    if base_H_tool.shape != cam_H_cal.shape or base_H_tool.shape[1:] != (4, 4):
        raise InputError("base_H_tool", f"must match cam_H_cal, (M, 4, 4): {base_H_tool.shape}, {cam_H_cal.shape}")
    m = len(base_H_tool)
    if m < 3 or not (np.all(np.isfinite(base_H_tool)) and np.all(np.isfinite(cam_H_cal))):
        return Diagnosis(None, note="the chain test needs at least 3 images with finite poses")
    if _all_equal(base_H_tool) and not _all_equal(cam_H_cal):
        cause = Explanation(
            "poses-equal", "robot_poses.files",
            f"every robot pose is the same ({m} images, one robot pose) while the plate moves",
            "check robot_poses.files (each image needs the pose the robot had when it was taken)", None,
        )  # fmt: skip
        return Diagnosis(None, (cause,), cause)
    given = fit_as_given(chain_middles(setup, base_H_tool), cam_H_cal)
    if given is None:
        return Diagnosis(None, note="the chain could not be fitted as given")
    if given.rotation < ROTATION_FLOOR and given.translation < TRANSLATION_FLOOR:
        return Diagnosis(given, note=f"below {number_words(math.degrees(ROTATION_FLOOR))} deg / "
                         f"{number_words(1e3 * TRANSLATION_FLOOR)} mm there is no mistake to look for")  # fmt: skip
    give_up = (HOPELESS * GUARD * given.rotation, HOPELESS * GUARD * given.translation)
    # (the floor bounds the other readings' rotations; the flip and a scale keep the pairwise turns as given)
    fit = fit_unless_rotations_above(2 * GUARD * (given.rotation + ROTATION_EPS) + 1e-6) if named_only else fit_chain
    tested = [
        _flipped(setup, base_H_tool, cam_H_cal, keys, give_up),
        _scaled(setup, base_H_tool, cam_H_cal, keys, give_up),
        *(_read(setup, r, cam_H_cal, give_up, fit) for r in readings),
        *_pairings(setup, base_H_tool, cam_H_cal, keys, give_up, fit),
        _bad_pose(setup, base_H_tool, cam_H_cal, given, give_up, turns),
    ]
    tested = [e for e in tested if e is not None]
    return _verdict(given, tested)


# ============================================================================================ the verdict
def _verdict(given: Closure, tested: list) -> Diagnosis:
    passing = sorted((e for e in tested if e.passes(given)), key=lambda e: -e.strength(given))
    if not passing:
        best = max(tested, key=lambda e: e.strength(given), default=None)
        half = [e for e in tested if e.stands_out and e.rotations_only(given)]
        lengths = [e for e in tested if e.translations_only() and e.ratios(given)[1] >= RATIO]
        note = "none of the usual mistakes closes it much better"
        if lengths and not half:
            e = lengths[0]
            note += (
                f"; a scale on the lengths (x {1 / e.closure.scale:.4g} on the plate's, outside the units and plate "
                f"sizes tried or with rotations open) closes the translations to "
                f"{number_words(1e3 * e.closure.translation * e.lengths)} mm, but no length closes the rotations "
                f"({number_words(math.degrees(e.closure.rotation))} deg): the rotations do not close, which is no "
                "unit and no plate but a rotation convention of the robot poses: the Euler order and axes "
                "(intrinsic or extrinsic), the quaternion order (wxyz or xyzw), degrees for radians; check "
                "robot_poses.format and its convention keys"
            )
        elif half:
            note += (
                f"; the rotations close as {_READINGS.get(half[0].mistake, half[0].mistake)} "
                f"({half[0].closure.words()}), the translations do not: a rotation convention of the robot poses "
                "(quaternion order, Euler angle order, a rotation vector) is the likely cause, or that reading "
                "together with a second mistake in the translations (their unit)"
            )
        elif best is not None and best.closure is not None:
            note += f" (the closest reading, {_READINGS.get(best.mistake, best.mistake)}: {best.closure.words()})"
        return Diagnosis(given, tuple(tested), None, note)
    first = passing[0]
    rivals = [e for e in passing[1:] if e.strength(given) * LEAD > first.strength(given)]
    if rivals:
        listed = "; ".join(f"{_plain(e.cause)} ({e.closure.words()})" for e in [first, *rivals])
        return Diagnosis(given, tuple(tested), None, f"several readings close it about equally well: {listed}")
    return Diagnosis(given, tuple(tested), first)


# ============================================================================================ the readings
def _flipped(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None) -> Explanation | None:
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


def _scaled(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None) -> Explanation | None:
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


def _read(setup: str, reading: Reading, cam_H_cal, give_up=None, fit=fit_chain) -> Explanation | None:
    poses = np.asarray(reading.base_H_tool, dtype=float)
    plates = cam_H_cal if reading.cam_H_cal is None else np.asarray(reading.cam_H_cal, dtype=float)
    if poses.shape != cam_H_cal.shape or plates.shape != cam_H_cal.shape or not np.all(np.isfinite(poses)):
        return None
    if not np.all(np.isfinite(plates)):
        return None
    closure = fit(chain_middles(setup, poses), plates, give_up=give_up)
    return Explanation(reading.mistake, reading.key, _escape(reading.cause), _escape(reading.fix), closure)


def _pairings(setup: str, base_H_tool, cam_H_cal, keys: ManifestKeys, give_up=None, fit=fit_chain) -> list:
    """The images paired with the robot poses one later, one earlier, or in reverse order."""
    m = len(base_H_tool)
    if m - 1 < _FEWEST_KEPT:
        return []
    middles = chain_middles(setup, base_H_tool)
    fix = f"check {_escape(keys.pairing)}"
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


def _bad_pose(setup: str, base_H_tool, cam_H_cal, given: Closure, give_up=None, turns=None) -> Explanation | None:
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
            "check the detection's corner order (or leave the image and its pose out; calibrate's "
            "drop_outlier_images does)", closure, (best,), True,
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


# ============================================================================================ small helpers
def _all_equal(h) -> bool:
    """All transforms of the stack are the first one (to 1e-6 rad and 1e-6 m, relative to its size)."""
    rel = np.einsum("ji,mjk->mik", h[0, :3, :3], h[:, :3, :3])
    angles = np.array([rotation_angle_of(r) for r in rel])
    size = max(1.0, float(np.linalg.norm(h[0, :3, 3])))
    moved = np.linalg.norm(h[:, :3, 3] - h[0, :3, 3], axis=1)
    return bool(np.all(angles < _SAME_POSE) and np.all(moved < _SAME_POSE * size))


def _distance_from_cell(length: float) -> float:
    """How many decades a length lies from a robot cell's (0.5 m)."""
    return abs(math.log10(max(length, 1e-12) / _CELL_LENGTH))


def _other(unit: str) -> str:
    return "mm" if unit == "m" else "m"


def _unit_words(unit: str) -> str:
    return {"m": "metres", "mm": "millimetres"}[unit]


def _image_words(index: int) -> str:
    return f"image {index}"


def _escape(text: str) -> str:
    """Text placed in a Diagnostic template: braces doubled."""
    return str(text).replace("{", "{{").replace("}", "}}")


def _plain(template: str) -> str:
    """A template's text without its image fields (for listing several readings)."""
    return template.replace("{image[0]}", "an image").replace("{image[1]}", "another").replace("{{", "{").replace(
        "}}", "}"
    )  # fmt: skip
