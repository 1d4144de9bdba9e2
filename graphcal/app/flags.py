"""The calibrate command's flags: as the library's options (:func:`calibrate_options`), and where the library's words
would not fit: options a data set of the other kind would ignore and holds without a start pose, refused naming the
flag, and the results folder's write errors naming ``--out``."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = ["calibrate_options", "refuse_ignored_options", "refuse_guessed_holds", "named_out"]


def _hold(specs: Sequence[str] | None) -> dict | None:
    """``--hold POSE.PARAM[,...]`` (repeatable) as the library's ``hold``: parameters by pose name."""
    if not specs:
        return None
    from graphcal.engine.unknowns import PARAMETER_NAMES  # (the pose names are the library's to check)
    from graphcal.errors import InputError

    hold: dict[str, list[str]] = {}
    for spec in specs:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            name, dot, param = item.rpartition(".")
            if not dot or not name or param not in PARAMETER_NAMES:
                raise InputError(
                    "--hold", f"{item!r} must be POSE.PARAM, e.g. base_H_cal.tz (params tx ty tz rx ry rz)"
                )
            hold.setdefault(name, []).append(param)
    return hold


def calibrate_options(args) -> dict:
    """The calibrate command's flags (``args``, argparse's namespace) as :func:`graphcal.calibrate`'s keyword
    arguments: only those that differ from its defaults, checked in the flags' words (degrees and mm become
    radians and metres)."""
    from graphcal.errors import InputError

    options: dict[str, Any] = {}
    if args.robust:
        options["robust"] = args.robust
    if args.robust_threshold is not None:
        options["robust_threshold"] = args.robust_threshold
    for flag, value in (("--pixel-sigma", args.pixel_sigma), ("--robust-threshold", args.robust_threshold)):
        if value is not None and not (math.isfinite(value) and value > 0):  # (the library would name its keyword)
            raise InputError(flag, f"must be a finite number > 0, got {value}")
    if args.pixel_sigma is not None:
        options["pixel_sigma"] = args.pixel_sigma
    if args.drop_outlier_images:
        options["drop_outlier_images"] = True
    hold = _hold(args.hold)
    if hold:
        options["hold"] = hold
    if args.optimizer != "lm":
        options["optimizer"] = args.optimizer
    if args.model != "auto":
        options["model"] = args.model
    if args.max_iterations != 100:
        if args.max_iterations < 1:
            raise InputError("--max-iterations", f"must be >= 1, got {args.max_iterations}")
        options["max_iterations"] = args.max_iterations
    if args.pose_sigmas is not None:
        rot_deg, trans_mm = args.pose_sigmas
        if not (rot_deg > 0 and trans_mm > 0):
            raise InputError("--pose-sigmas", f"must be two numbers > 0 (deg, mm), got {rot_deg} {trans_mm}")
        options["pose_sigmas"] = (math.radians(rot_deg), trans_mm / 1000.0)
    return options


def refuse_guessed_holds(hold: dict, dataset) -> None:
    """``--hold`` on a data set without a start pose, in the command line's words (the library's refusal,
    :func:`graphcal.holds.refuse_guessed_holds`, names its own arguments)."""
    from graphcal.errors import InputError
    from graphcal.problem import unknown_names

    held = [f"{name}.{p}" for name, params in hold.items() if name in unknown_names(dataset.setup) for p in params]
    if held and not dataset.start:
        raise InputError(
            "--hold",
            f"holds {', '.join(held)} at the start value, but the data set gives no start pose: the value held would "
            "be graphcal's own estimate from the images, not a measurement, and the sigmas leave a held parameter "
            "out. Give the measured pose in the manifest (start:, docs/datasets.md), or leave --hold out",
        )


def refuse_ignored_options(options: dict, dataset) -> None:
    """Options of the other kind of data set: --pixel-sigma is the marks' noise (pose pairs have none) and
    --pose-sigmas the measured target poses' (images have marks instead), both ignored in silence otherwise; a
    --model other than auto needs marks."""
    from graphcal.errors import InputError

    if dataset.is_pose_pairs and "model" in options:  # (the library's camera check would name a NoneType first)
        raise InputError(
            "--model",
            f"{options['model']!r} needs images with marks, and {dataset.name} holds pose pairs: they have one "
            "model, their pose noise (leave --model out)",
        )
    if dataset.is_pose_pairs and "pixel_sigma" in options:
        raise InputError(
            "--pixel-sigma",
            f"is the marks' noise in pixels, and {dataset.name} holds pose pairs (no marks): their noise is "
            "--pose-sigmas DEG MM, or estimated from the pairs when not given",
        )
    if not dataset.is_pose_pairs and "pose_sigmas" in options:
        raise InputError(
            "--pose-sigmas",
            f"is the noise of measured target poses (pose-pair data sets), and {dataset.name} holds images: their "
            "marks' noise is --pixel-sigma PX, or estimated from the residuals when not given",
        )


@contextlib.contextmanager
def named_out() -> Iterator[None]:
    """The results folder's write errors name the command line's --out (the job's functions call it ``out``)."""
    from graphcal.io.atomic import OutputWriteError

    try:
        yield
    except OutputWriteError as exc:
        if exc.parameter != "out":
            raise
        raise OutputWriteError("--out", exc.path, exc.reason, exc.errno) from None
