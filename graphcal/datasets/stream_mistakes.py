"""The chain test of stream data, before the fine alignment: the usual input mistakes named in seconds.

A stream's direction, its quaternion order, a length unit or the setup, declared wrong, leaves the coarse offset
as it is (the rotation speed of a pose and of its inverse agree; the cross-correlation sees speeds only), but no
hand-eye poses close the chain ``cam_H_target = X A(t) Z``: the fine alignment and the calibration would then try
for minutes before failing. So :func:`check_stream_chain` pairs the streams at the coarse offset (each camera
sample with the nearest robot sample, at most :data:`CHAIN_TEST_SAMPLES` of the usable ones, spread evenly) and
runs :func:`graphcal.mistakes.diagnose` on the pairs, with the other quaternion order of either stream as readings
(:mod:`graphcal.datasets.readings`). A named mistake stops loading with the key to change; a chain that closes
worse than :data:`graphcal.streams.alignment.GROSS_ROTATION` or ``GROSS_TRANSLATION`` (3 deg, 30 mm) with no
mistake to name stops it too.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from graphcal.datasets.keys import ManifestPlace
from graphcal.mistakes import Diagnosis, ManifestKeys, Reading, diagnose
from graphcal.streams.alignment import GROSS_ROTATION, GROSS_TRANSLATION

__all__ = ["CHAIN_TEST_SAMPLES", "stream_chain_test", "check_stream_chain"]

#: The chain test pairs at most this many camera samples: the mistakes it looks for are gross, more samples add
#: time (the fits are linear in them), not power.
CHAIN_TEST_SAMPLES = 120


def stream_chain_test(setup: str, robot, target, offset: float, used, manifest=None) -> tuple[Diagnosis, np.ndarray]:
    """The chain test of nearest-stamp pairs at ``offset``.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    robot, target : graphcal.streams.PoseStream
        ``base_H_tool`` on the robot clock and ``cam_H_target`` on the camera clock (metres), as loaded.
    offset : float
        Camera clock minus robot clock, s (the coarse offset).
    used : (K,) int
        The camera samples that can be paired (:func:`graphcal.streams.select_samples`).
    manifest : dict, optional
        The data set's manifest: its keys name the messages, its quaternion orders give the other readings.

    Returns
    -------
    (Diagnosis, (M,) int)
        The diagnosis (its images are positions in the second item) and the camera samples it paired.
    """
    from graphcal.datasets.readings import manifest_keys
    from graphcal.streams.pairs import nearest_pairs

    used = np.asarray(used, dtype=int)
    pick = used[np.unique(np.linspace(0, len(used) - 1, min(len(used), CHAIN_TEST_SAMPLES)).astype(int))]
    nearest, _ = nearest_pairs(robot, target.times[pick], offset)
    base_H_tool, cam_H_target = np.asarray(robot.poses)[nearest], np.asarray(target.poses)[pick]
    if isinstance(manifest, dict):
        keys = manifest_keys(SimpleNamespace(manifest=manifest, target=None))
        readings = _readings(manifest, base_H_tool, cam_H_target)
    else:
        keys, readings = ManifestKeys(pose_pairs=True), []
    return diagnose(setup, base_H_tool, cam_H_target, readings=readings, keys=keys), pick


def check_stream_chain(
    setup: str, robot, target, offset: float, used, manifest, where: ManifestPlace, target_key: str = "target_poses",
    range_note: str = "",
) -> Diagnosis:  # fmt: skip
    """:func:`stream_chain_test`, raising when the inputs cannot be aligned (``target_key``: the manifest key of
    the target stream, ``image_stream`` for the PnP poses of an image stream). ``range_note``: what the refusal
    of a chain that does not close adds about the search range (:func:`graphcal.streams.coarse.range_words`).

    Raises
    ------
    InputMistakeError
        A usual mistake closes the chain (one bad sample is not one: the fine alignment leaves outliers out):
        its key (``target_poses.transform``, ``robot_poses.quaternion_order``, ...), the cause and how well the
        chain closes with it changed.
    FileFormatError or InputError
        No usual mistake explains a chain that closes worse than ``GROSS_ROTATION`` or ``GROSS_TRANSLATION``
        (naming ``target_poses``, the closure and the closest reading).
    """
    diagnosis, pick = stream_chain_test(setup, robot, target, offset, used, manifest)

    def sample(k: int) -> str:
        return f"camera sample {int(pick[k])}"

    if diagnosis.named and diagnosis.cause.mistake != "bad-pose":
        raise diagnosis.error(sample)
    given = diagnosis.given
    if given is not None and (given.rotation > GROSS_ROTATION or given.translation > GROSS_TRANSLATION):
        raise where.error(
            target_key,
            f"the robot and target streams do not fit one hand-eye chain: paired at the coarse offset "
            f"{1e3 * offset:+.1f} ms, {len(pick)} camera samples close it to {given.words()} (RMS), and "
            f"{diagnosis.note}. Check that both streams are of one rigid motion (setup, robot_poses and "
            f"{target_key}: their files, transform, quaternion_order and unit){range_note}",
        )
    return diagnosis


def _readings(manifest: dict, base_H_tool: np.ndarray, cam_H_target: np.ndarray) -> list[Reading]:
    """The other quaternion order of either stream, where the manifest declares one."""
    from graphcal.datasets.readings import quaternion_order_reading, target_quaternion_order_reading

    out = []
    rp, tp = manifest.get("robot_poses") or {}, manifest.get("target_poses") or {}
    if rp.get("format") == "csv_position_quaternion" and rp.get("quaternion_order") in ("wxyz", "xyzw"):
        out.append(quaternion_order_reading(base_H_tool, rp["quaternion_order"], rp.get("transform", "base_H_tool")))
    if tp.get("format") == "csv_position_quaternion" and tp.get("quaternion_order") in ("wxyz", "xyzw"):
        out.append(target_quaternion_order_reading(
            base_H_tool, cam_H_target, tp["quaternion_order"], tp.get("transform", "cam_H_target")
        ))  # fmt: skip
    return out
