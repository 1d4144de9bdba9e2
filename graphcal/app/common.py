"""Steps the jobs share: calibrating quietly, the input-pose check, progress stages, plain values for JSON."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings
from collections.abc import Callable, Iterator, Mapping
from contextlib import AbstractContextManager
from typing import Any

__all__ = [
    "ProgressCallback",
    "Stages",
    "silent",
    "run_calibration",
    "input_pose_check",
    "repeat_check",
    "chain_test",
    "plain_options",
    "finite_or_none",
]

#: Called after each item of a stage: (index, count, name).
ProgressCallback = Callable[[int, int, str], None]
#: Given a stage's name (``'report'``, ``'rendering moving'``, ...), a context around the stage that yields its
#: progress callback (the command line shows a progress bar per stage and removes it when the stage ends).
Stages = Callable[[str], AbstractContextManager[ProgressCallback]]


@contextlib.contextmanager
def silent(stage: str) -> Iterator[ProgressCallback]:
    """No progress shown (the jobs' default :data:`Stages`)."""
    yield lambda index, count, name: None


def run_calibration(problem, options: Mapping[str, Any], start=None):
    """:func:`graphcal.calibrate` with its warnings kept in ``result.warnings`` only (not shown as Python warnings).

    Parameters
    ----------
    problem : graphcal.HandEyeProblem
    options : dict
        Keyword arguments of :func:`graphcal.calibrate`.
    start : dict, optional
        Start guesses by unknown name, (4, 4) metres.
    """
    from graphcal.calibration import calibrate
    from graphcal.camera_changes import MISMATCH
    from graphcal.errors import GraphcalWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)  # they are in result.warnings, shown in plain words
        result = calibrate(problem, start=start, **options)
    # The camera file's mismatch is said in the data set's words (app.refined_camera.camera_file_diagnostic).
    kept = tuple(d for d in result.diagnostics if d.code != MISMATCH)
    return result if len(kept) == len(result.diagnostics) else dataclasses.replace(result, diagnostics=kept)


def run_cross_check(problem, result, options: Mapping[str, Any], start=None, enabled: bool = True, blocks=None):
    """:func:`graphcal.validation.cross_check` of a calibration, its warnings kept out of sight as
    :func:`run_calibration` keeps them; a :class:`graphcal.validation.CrossCheck` that did not run when
    ``enabled`` is False. ``blocks``: stream data's blocks of samples left out together (blocked cross-check)."""
    from graphcal.errors import GraphcalWarning
    from graphcal.validation import CrossCheck, cross_check

    if not enabled:
        return CrossCheck(False, "turned off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        return cross_check(problem, result, start=start, blocks=blocks, **options)


def input_pose_check(problem, robot: str = "articulated") -> list:
    """HALCON's input-pose check of a problem (:func:`graphcal.input_check.check_problem`), its default
    tolerances (the data's noise): a list of :class:`graphcal.Diagnostic`, their images the problem's.

    A telecentric camera is not checked (PnP gives it no plate poses): the list is then empty.
    """
    from graphcal.input_check import check_problem

    if problem.camera is not None and problem.camera.is_telecentric:
        return []
    return check_problem(problem, robot=robot)


def repeat_check(dataset, used, images=None) -> list:
    """The images among data-set images ``used`` that repeat a robot pose or an image file
    (:func:`graphcal.repeats.find_repeats`), as 'repeated-poses' / 'repeated-images' diagnostics (severity error).

    Their images are positions in ``used`` (the problem's numbers), or ``images[k]`` for position ``k`` (e.g.
    ``images=used``: the data set's numbers). Pose-pair data sets have no image files: only their robot poses are
    compared.
    """
    from graphcal.repeats import find_repeats, repeat_diagnostics

    files = None if dataset.is_pose_pairs else [dataset.folder / dataset.image_names[i] for i in used]
    return repeat_diagnostics(find_repeats(dataset.base_H_tool[list(used)], files), images)


def chain_test(dataset, used, cam_H_cal, turns=None, named_only: bool = False):
    """The chain test of a data set's usable images (:func:`graphcal.mistakes.diagnose`): the usual input mistakes
    tried against the plate poses, with the manifest's keys and the other readings of its pose files
    (:mod:`graphcal.datasets.readings`).

    Parameters
    ----------
    dataset : graphcal.datasets.Dataset
    used : sequence of int
        The data-set images with a plate pose, in pairing order.
    cam_H_cal : (len(used), 4, 4) float
        Their plate poses, metres.
    turns : sequence of (4, 4) float or None, optional
        Their plates' 180 deg turns (:func:`graphcal.corner_order.plate_turn`): an image detected in reversed
        order is named so.
    named_only : bool
        Only the mistake named matters, not the other readings' closures (:func:`graphcal.mistakes.diagnose`).

    Returns
    -------
    graphcal.mistakes.Diagnosis
        Its images are positions in ``used``; its key the manifest's (one image's reversed corners: that image's
        file, relative to the data set's folder).
    """
    from graphcal.datasets.readings import alternative_readings, manifest_keys
    from graphcal.mistakes import diagnose

    readings = [r.subset(used) for r in alternative_readings(dataset)]
    diagnosis = diagnose(dataset.setup, dataset.base_H_tool[list(used)], cam_H_cal, readings=readings,
                         keys=manifest_keys(dataset), turns=turns, named_only=named_only)  # fmt: skip
    cause = diagnosis.cause
    if cause is not None and cause.mistake == "reversed-corners" and len(cause.images) == 1:
        # No manifest key orders an image's corners: the key a manifest user acts on is that image's file.
        return diagnosis.with_key(dataset.image_label(used[cause.images[0]]))
    return diagnosis


def plain_options(options: Mapping[str, Any]) -> dict:
    """Calibration options as JSON values (tuples become lists)."""
    plain = {}
    for k, v in options.items():
        plain[k] = list(v) if isinstance(v, tuple) else v
    return plain


def finite_or_none(value) -> float | None:
    """A number as a float, None for NaN, infinity or what is not a number (strict JSON has no NaN)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None
