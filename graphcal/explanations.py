"""What the chain test (:mod:`graphcal.mistakes`) weighs: a reading of the data, and when it explains the chain.

A :class:`Reading` is the robot poses read under another convention than the inputs declare (the data-set layer,
or :mod:`graphcal.array_readings`, builds them); :class:`ManifestKeys` says how the messages name the inputs; an
:class:`Explanation` is one reading fitted (:mod:`graphcal.mistake_readings`), with the criteria it must meet to
be named (:meth:`Explanation.passes`, the constants below: floors, ratios, the guard, the bad-pose bounds).

Frames and units: ``base_H_tool`` (M, 4, 4) maps tool coordinates into the robot base, ``cam_H_cal`` (M, 4, 4) the
plate into the camera, both in metres; closures in radians and metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from graphcal.chain_fit import Closure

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
    "Reading",
    "ManifestKeys",
    "Explanation",
    "escape",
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


def escape(text: str) -> str:
    """Text placed in a Diagnostic template: braces doubled."""
    return str(text).replace("{", "{{").replace("}", "}}")
