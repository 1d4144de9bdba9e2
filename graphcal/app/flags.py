"""The calibrate command's flags where the library's words would not fit: options a data set of the other kind would
ignore, refused naming the flag, and the results folder's write errors naming ``--out``."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["refuse_ignored_options", "named_out"]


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
