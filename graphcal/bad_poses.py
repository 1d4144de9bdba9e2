"""The chain test of the robot poses the input-pose check names: do the other images close the chain, and does that
chain miss each named image grossly?

The chain test (:mod:`graphcal.mistakes`) leaves one image out at a time: two swapped robot poses, or two wrong ones,
leave a wrong pose in every such fit, and nothing stands out. The input-pose check
(:mod:`graphcal.input_check`) names such images from their pose pairs alone ('input-pose-image'). This module tests
its finding on the chain: the images named are left out together, and the finding holds when the chain of the
others passes the chain test's criterion against the chain as given (:meth:`graphcal.explanations.Explanation.passes`:
one RMS :data:`~graphcal.explanations.RATIO` times better, above its floor as given, the other at most
:data:`~graphcal.explanations.GUARD` times worse) and misses every named image as the chain test's one bad pose must
be missed (:data:`~graphcal.explanations.OUTLIER` times the others' RMS, and
:data:`~graphcal.explanations.BAD_POSE_ROTATION` or :data:`~graphcal.explanations.BAD_POSE_TRANSLATION`).
``graphcal calibrate`` then refuses, naming them, as
``graphcal check`` names them (docs/cli.md, "check and calibrate on the same data").

Frames and units as in :mod:`graphcal.mistakes`: ``base_H_tool`` and ``cam_H_cal`` (M, 4, 4), metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from graphcal.chain_fit import (
    ROTATION_EPS,
    TRANSLATION_EPS,
    chain_middles,
    fit_as_given,
    fit_chain,
    number_words,
    rotation_angle_of,
)
from graphcal.explanations import (
    BAD_POSE_ROTATION,
    BAD_POSE_TRANSLATION,
    OUTLIER,
    ROTATION_FLOOR,
    TRANSLATION_FLOOR,
    Explanation,
)
from graphcal.mistakes import Diagnosis

__all__ = ["FEWEST_KEPT", "check_named_poses"]

#: The fewest images the chain of the others may keep (as the chain test's leave-one-out).
FEWEST_KEPT = 4


def check_named_poses(setup: str, base_H_tool, cam_H_cal, images: Sequence[int]) -> Diagnosis | None:
    """The chain test of ``images`` (the input-pose check's): left out together (module docstring).

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    base_H_tool, cam_H_cal : (M, 4, 4) float
        Robot poses and plate poses, metres.
    images : sequence of int
        Positions (0 .. M-1) of the images named; at most half of them, leaving at least :data:`FEWEST_KEPT`.

    Returns
    -------
    Diagnosis or None
        Its cause (code ``'bad-poses'``, key ``robot_poses.files``, the images named) when the finding holds; None
        when it cannot be tested (too many images named, too few kept, a chain that cannot be fitted).
    """
    base_H_tool = np.asarray(base_H_tool, dtype=float)
    cam_H_cal = np.asarray(cam_H_cal, dtype=float)
    m = len(base_H_tool)
    named = sorted({int(i) for i in images})
    if not named or len(named) > m / 2 or m - len(named) < FEWEST_KEPT or named[0] < 0 or named[-1] >= m:
        return None
    middles = chain_middles(setup, base_H_tool)
    given = fit_as_given(middles, cam_H_cal)
    if given is None:
        return None
    keep = np.ones(m, dtype=bool)
    keep[named] = False
    closure = fit_chain(middles[keep], cam_H_cal[keep])
    if closure is None:
        return None
    misses = []
    for k in named:
        chain = closure.x @ middles[k] @ closure.z
        misses.append((rotation_angle_of(cam_H_cal[k][:3, :3].T @ chain[:3, :3]),
                       float(np.linalg.norm(chain[:3, 3] - cam_H_cal[k][:3, 3]))))  # fmt: skip
    stands_out = all(
        max((rot + ROTATION_EPS) / (closure.rotation + ROTATION_EPS),
            (trans + TRANSLATION_EPS) / (closure.translation + TRANSLATION_EPS)) >= OUTLIER
        and (rot >= BAD_POSE_ROTATION or trans >= BAD_POSE_TRANSLATION)
        for rot, trans in misses
    )  # fmt: skip
    listed = ", ".join(f"{{image[{k}]}}" for k in range(len(named)))
    rot_deg = number_words(math.degrees(min(r for r, _ in misses)))
    trans_mm = number_words(1e3 * min(t for _, t in misses))
    cause = Explanation(
        "bad-poses", "robot_poses.files",
        f"the robot poses of {listed} do not fit the others: the input-pose check names them, and the chain of the "
        f"other images misses each of their plate poses by at least {rot_deg} deg / {trans_mm} mm",
        "check those images' pose files (two swapped?), or leave the images out (the manifest's indices)",
        closure, tuple(named), stands_out,
    )  # fmt: skip
    below = given.rotation < ROTATION_FLOOR and given.translation < TRANSLATION_FLOOR
    if below or not cause.passes(given):
        return Diagnosis(given, (cause,), None, "the chain of the other images does not single them out")
    return Diagnosis(given, (cause,), cause)
