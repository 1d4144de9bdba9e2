"""Stream data sets: a time-stamped robot stream and a time-stamped target stream whose stamps do not pair up.

:func:`stream_pairs` aligns them (:func:`graphcal.streams.align_streams`) and gives the pose pairs the calibration
uses: each usable camera sample with the robot pose interpolated at its time. The manifest's optional
``time_alignment`` entry holds the options (:data:`TIME_ALIGNMENT_KEYS`; docs/datasets.md, "Streams").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from graphcal.datasets.keys import ManifestPlace
from graphcal.errors import InputError

__all__ = ["TIME_ALIGNMENT_KEYS", "is_stream", "alignment_options", "stream_pairs"]

#: The keys of a manifest's ``time_alignment`` entry (degrees, metres and seconds, as their names say).
TIME_ALIGNMENT_KEYS = {
    "search_range": "[lowest, highest] offset to search, s (camera clock minus robot clock); default [-1, 1]",
    "drift": "true: also estimate a linear clock drift (default false: not modelled)",
    "max_gap": "a robot segment longer than this many median periods is a gap (default 2.5)",
    "max_rotation_speed_deg": "deg/s, faster samples are left out (default 60)",
    "max_translation_speed": "m/s (default 0.5)",
    "max_rotation_error_deg": "largest interpolation error from acceleration, deg (default 0.02)",
    "max_translation_error": "the same, m (default 0.0001)",
}


def is_stream(t_robot, t_target) -> bool:
    """True when both sources are time-stamped and their stamps do not pair one to one (within 1 ms)."""
    if t_robot is None or t_target is None:
        return False
    return len(t_robot) != len(t_target) or bool(np.max(np.abs(np.asarray(t_robot) - np.asarray(t_target))) > 1e-3)


def _number(spec: Mapping, key: str, where: ManifestPlace, default: float) -> float:
    v = spec.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
        raise where.error(f"time_alignment.{key}", f"must be a number > 0, got {v!r}")
    return float(v)


def alignment_options(spec: Any, where: ManifestPlace):
    """:class:`graphcal.streams.AlignmentOptions` from a manifest's ``time_alignment`` entry (None: defaults)."""
    from graphcal.streams import AlignmentOptions, SelectionLimits

    if spec is None:
        return AlignmentOptions()
    if not isinstance(spec, Mapping):
        raise where.error("time_alignment", f"must be a mapping of {', '.join(TIME_ALIGNMENT_KEYS)}, got {spec!r}")
    unknown = sorted(set(spec) - set(TIME_ALIGNMENT_KEYS))
    if unknown:
        raise where.error(f"time_alignment.{unknown[0]}", f"is not a key (keys: {', '.join(TIME_ALIGNMENT_KEYS)})")
    rng = spec.get("search_range", [-1.0, 1.0])
    if (
        not isinstance(rng, (list, tuple))
        or len(rng) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
        or not rng[0] < rng[1]
    ):
        raise where.error(
            "time_alignment.search_range", f"must be [lowest, highest] in seconds, lowest < highest, got {rng!r}"
        )
    drift = spec.get("drift", False)
    if not isinstance(drift, bool):
        raise where.error("time_alignment.drift", f"must be true or false, got {drift!r}")
    defaults = SelectionLimits()
    gap = _number(spec, "max_gap", where, defaults.max_gap)
    if gap < 1:
        raise where.error("time_alignment.max_gap", f"is a multiple of the robot's median period, >= 1, got {gap!r}")
    limits = SelectionLimits(
        max_gap=gap,
        max_rotation_speed=np.radians(
            _number(spec, "max_rotation_speed_deg", where, np.degrees(defaults.max_rotation_speed))
        ),
        max_translation_speed=_number(spec, "max_translation_speed", where, defaults.max_translation_speed),
        max_rotation_error=np.radians(
            _number(spec, "max_rotation_error_deg", where, np.degrees(defaults.max_rotation_error))
        ),
        max_translation_error=_number(spec, "max_translation_error", where, defaults.max_translation_error),
    )
    return AlignmentOptions(search_range=(float(rng[0]), float(rng[1])), drift=drift, limits=limits)


def stream_pairs(
    setup: str, base_H_tool, t_robot, cam_H_target, t_target, spec: Any, where: ManifestPlace, manifest=None
):
    """Align the streams; the :class:`graphcal.streams.TimeAlignment` (its ``base_H_tool`` and ``cam_H_target``
    are the pose pairs of the used samples, metres).

    Between the coarse offset and the fine alignment, the chain test of the usual input mistakes runs on the pairs
    at the coarse offset (:func:`graphcal.datasets.stream_mistakes.check_stream_chain`; ``manifest``, the data
    set's, names the keys and gives the other quaternion orders).

    Raises
    ------
    FileFormatError or InputError
        Naming the manifest key: stamps that do not increase, a search range without a clear best offset, too few
        usable samples, streams whose chain does not close.
    InputMistakeError
        A usual mistake explains the streams (``target_poses.transform``, ``robot_poses.quaternion_order``, ...).
    """
    from graphcal.datasets.stream_mistakes import check_stream_chain
    from graphcal.streams import PoseStream, align_streams, coarse_offset, select_samples
    from graphcal.streams.coarse import range_words

    options = alignment_options(spec, where)
    try:
        robot = PoseStream(np.asarray(t_robot, dtype=float), base_H_tool, "robot stream")
    except InputError as exc:
        raise where.error("robot_poses", f"{exc.parameter}: {exc.problem}") from None
    try:
        target = PoseStream(np.asarray(t_target, dtype=float), cam_H_target, "target stream")
    except InputError as exc:
        raise where.error("target_poses", f"{exc.parameter}: {exc.problem}") from None
    try:
        coarse = coarse_offset(robot, target, options.search_range)
    except InputError as exc:
        raise _named(exc, where) from None
    used = select_samples(robot, target, coarse.seconds, options.limits, coarse.jumps).used
    if len(used) >= 3:  # (fewer: align_streams says how many it needs and why they were left out)
        check_stream_chain(setup, robot, target, coarse.seconds, used, manifest, where,
                           range_note=range_words(coarse, "time_alignment.search_range"))  # fmt: skip
    try:
        return align_streams(setup, robot, target, options, coarse=coarse)
    except InputError as exc:
        raise _named(exc, where) from None


def _named(exc: InputError, where: ManifestPlace):
    """An alignment's error under the manifest key it concerns."""
    key = {"search_range": "time_alignment.search_range", "streams": "time_alignment"}.get(exc.parameter, exc.parameter)
    return where.error(key, exc.problem)
