"""Writing a report: the figures and the overlays as PNG files under ``figures/``, and ``report.html``."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError
from graphcal.io.atomic import write_atomic
from graphcal.report.figures import correlation_figure, figure_png, history_figure, residual_figure
from graphcal.report.frames import frames_figure
from graphcal.report.geometry import first_points
from graphcal.report.overlays import draw_overlays, residual_scale
from graphcal.report.page import report_page

__all__ = ["ReportFiles", "write_report"]


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    html : pathlib.Path
        The self-contained page (every PNG embedded).
    figures : dict of str to pathlib.Path
        ``'history'``, ``'residuals'``, ``'frames'``, ``'correlations'`` (when there is a covariance).
    images : tuple of pathlib.Path
        One overlay per image observed through marks, in image order.
    """

    html: Path
    figures: dict = field(default_factory=dict)
    images: tuple = ()

    @property
    def pngs(self) -> list[Path]:
        return list(self.figures.values()) + list(self.images)


def write_report(
    out_dir: Any,
    result,
    problem,
    *,
    images: Sequence | None = None,
    image_names: Sequence[str] | None = None,
    target=None,
    title: str | None = None,
    failures: Sequence = (),
    check: Sequence[Diagnostic] = (),
    truth: Mapping | None = None,
    notes: Sequence[str] = (),
    links: Mapping[str, str] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    cross_check=None,
) -> ReportFiles:
    """Write the report of a calibration into ``out_dir``: ``report.html`` and the PNGs under ``figures/``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        An existing folder (use :func:`graphcal.io.results.results_folder` for an atomic results folder).
    result : graphcal.calibration.Result
    problem : graphcal.problem.HandEyeProblem
        The problem the result was computed from (robot poses, camera, marks).
    images : sequence, optional
        Per problem image: a numpy image, a path to an image file, or None (residual vectors over an empty frame).
    image_names : sequence of str, optional
        Per problem image, the name to show (file names; default: the problem's ``image_names``, or
        ``image <index>``).
    target : CalibrationObject, optional
        The plate (its outline is drawn); without it the outline is the marks' bounding box.
    title : str, optional
    failures : sequence of (index, name, reason)
        Data-set images without a plate (reported as warnings).
    check : sequence of Diagnostic
        The input-pose check's (:func:`graphcal.input_check.check_problem`), in the problem's image numbers.
    truth : dict, optional
        True poses by name (synthetic data): the errors against them are shown.
    notes : sequence of str
        Extra paragraphs (HTML-escaped) shown under the title.
    links : dict of str to str, optional
        Other files of the results folder to list (label -> relative path).
    progress : callable(i, n, name), optional
        Called before each image overlay is drawn.
    cross_check : graphcal.validation.CrossCheck, optional
        The leave-one-image-out cross-check of the error model, if it was run (or why not).

    Returns
    -------
    ReportFiles
    """
    out = Path(os.fspath(out_dir))
    if not out.is_dir():
        raise InputError("out_dir", f"{out} is not an existing folder")
    fig_dir = out / "figures"
    img_dir = fig_dir / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    num = problem.num_images
    if image_names is not None and len(image_names) != num:
        raise InputError("image_names", f"has {len(image_names)} names for {num} images")
    if images is not None and len(images) != num:
        raise InputError("images", f"has {len(images)} entries for {num} images")
    names = list(image_names) if image_names is not None else [problem.image_name(i) for i in range(num)]

    pngs: dict[str, bytes] = {}
    figures: dict[str, Path] = {}
    for key, make in (
        ("history", lambda: history_figure(result)),
        ("residuals", lambda: residual_figure(result, names)),
        ("frames", lambda: frames_figure(result, problem.base_H_tool, target, first_points(problem))),
        ("correlations", lambda: correlation_figure(result)),
    ):
        pngs[key] = figure_png(make())
        figures[key] = _write(fig_dir / f"{key}.png", pngs[key])

    # Per image: the plate projected through the calibrated chain, the marks and their residuals.
    scale = residual_scale(result, problem)
    overlays = draw_overlays(
        img_dir, result, problem, names, images=images, target=target, scale=scale, progress=progress
    )
    page = report_page(
        result,
        problem,
        names=names,
        title=title,
        notes=notes,
        failures=failures,
        check=check,
        truth=truth,
        figures=pngs,
        overlays=overlays,
        scale=scale,
        folder=out,
        links=links,
        cross_check=cross_check,
    )
    html = _write(out / "report.html", page.encode("utf-8"))
    return ReportFiles(html, figures, tuple(o.path for o in overlays))


def _write(path: Path, data: bytes) -> Path:
    return write_atomic(path, data, overwrite=True)  # report files belong to the results folder being written
