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

The constants named above, and the records a reading is fitted into, are :mod:`graphcal.explanations`'; the
readings themselves :mod:`graphcal.mistake_readings`'.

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
    Closure,
    chain_middles,
    fit_as_given,
    fit_chain,
    fit_unless_rotations_above,
    number_words,
    rotation_angle_of,
)
from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError, InputMistakeError
from graphcal.explanations import (
    GUARD,
    HOPELESS,
    LEAD,
    RATIO,
    ROTATION_FLOOR,
    TRANSLATION_FLOOR,
    Explanation,
    ManifestKeys,
    Reading,
    escape,
)
from graphcal.mistake_readings import (
    bad_pose_reading,
    convention_reading,
    flipped_reading,
    pairing_readings,
    scaled_reading,
)

# The records diagnose takes and returns (graphcal.explanations', graphcal.chain_fit's), importable here too.
__all__ = ["MISTAKES", "Reading", "ManifestKeys", "Explanation", "Closure", "Diagnosis", "diagnose"]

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
            return escape(self.summary())
        if c.closure is None or self.given is None:
            return f"{c.cause}: {c.fix}"
        return (
            f"{c.cause}: {c.fix} (the chain closes to {c.closure.words(c.lengths)} that way, {self.given.words()} as "
            "given)" + (f"; {escape(self.note)}" if self.note else "")
        )

    def summary(self, image_name=None, option_words=None) -> str:
        """One sentence: the named cause, or how the chain closes and why nothing is named.

        ``image_name`` maps an image index to its name (default ``'image <index>'``), ``option_words`` names the
        calibration options as :meth:`graphcal.Diagnostic.format` does (default: the Python keywords).
        """
        if self.cause is not None:
            return self.diagnostic().format(image_name or _image_words, option_words)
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

    def error(self, image_name=None, option_words=None) -> InputMistakeError:
        """The named cause as the error to raise: the key to change, the sentence (:meth:`summary`'s words)."""
        if self.cause is None:
            raise ValueError("no mistake is named")
        sentence = self.summary(image_name, option_words)
        return InputMistakeError(self.cause.key, sentence, self.cause.mistake, self.cause.images)

    def with_key(self, key: str) -> Diagnosis:
        """The same finding with the named cause's key in another audience's words (a Python argument, an image
        file): its error and its diagnostic then name that key."""
        if self.cause is None:
            return self
        cause = replace(self.cause, key=key)
        return replace(self, cause=cause, tested=tuple(cause if e is self.cause else e for e in self.tested))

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
        flipped_reading(setup, base_H_tool, cam_H_cal, keys, give_up),
        scaled_reading(setup, base_H_tool, cam_H_cal, keys, give_up),
        *(convention_reading(setup, r, cam_H_cal, give_up, fit) for r in readings),
        *pairing_readings(setup, base_H_tool, cam_H_cal, keys, give_up, fit),
        bad_pose_reading(setup, base_H_tool, cam_H_cal, given, give_up, turns),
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


# ============================================================================================ small helpers
def _all_equal(h) -> bool:
    """All transforms of the stack are the first one (to 1e-6 rad and 1e-6 m, relative to its size)."""
    rel = np.einsum("ji,mjk->mik", h[0, :3, :3], h[:, :3, :3])
    angles = np.array([rotation_angle_of(r) for r in rel])
    size = max(1.0, float(np.linalg.norm(h[0, :3, 3])))
    moved = np.linalg.norm(h[:, :3, 3] - h[0, :3, 3], axis=1)
    return bool(np.all(angles < _SAME_POSE) and np.all(moved < _SAME_POSE * size))


def _image_words(index: int) -> str:
    return f"image {index}"


def _plain(template: str) -> str:
    """A template's text without its image fields (for listing several readings)."""
    return template.replace("{image[0]}", "an image").replace("{image[1]}", "another").replace("{{", "{").replace(
        "}}", "}"
    )  # fmt: skip
