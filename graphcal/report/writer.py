"""Writing a report: one self-contained ``report.html``, the figures (inline SVG) and the overlays (JPEG) embedded.

Nothing else is written: the page is the report, whether it is opened in its results folder, from a zip of it or
alone as a mail attachment (docs/cli.md, "The report"). The figures are drawn by graphcal itself
(:mod:`graphcal.report.svg`): no plotting library is imported."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError
from graphcal.io.atomic import write_atomic
from graphcal.report.geometry import first_points
from graphcal.report.overlays import draw_overlays, residual_scale
from graphcal.report.page import report_page
from graphcal.report.summary import has_marks

__all__ = ["ReportFiles", "write_report"]


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote: one file, and what it embeds.

    Attributes
    ----------
    html : pathlib.Path
        The self-contained page, the only file written.
    figures : dict of str to str
        The figures embedded, each an ``<svg>`` element: ``'history'``, ``'residuals'``, ``'frames'`` (the
        correlation matrix is an HTML table), and for stream data ``'time_alignment'``.
    images : tuple of bytes
        The JPEG overlays embedded, one per image observed through marks, in image order.
    """

    html: Path
    figures: dict = field(default_factory=dict)
    images: tuple = ()

    @property
    def files(self) -> list[Path]:
        """The files written (``report.html``)."""
        return [self.html]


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
    time_alignment=None,
    findings: Sequence[Diagnostic] = (),
) -> ReportFiles:
    """Write the report of a calibration into ``out_dir``: one self-contained ``report.html``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        An existing folder (use :func:`graphcal.io.results.results_folder` for an atomic results folder).
    result : graphcal.calibration.Result
    problem : graphcal.problem.HandEyeProblem
        The problem the result was computed from (robot poses, camera, marks).
    images : sequence, optional
        Per problem image: the copy the detection kept (:class:`graphcal.io.previews.Preview`, not decoded
        again), a numpy image (RGB), a path to an image file, or None (residual vectors over an empty frame).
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
        Other files of the results folder to list (label -> path relative to ``out_dir``, '/'-separated): the
        page links them as siblings, which still works from a zip of the folder and is not needed to read the
        page.
    progress : callable(i, n, name), optional
        Called before each image overlay is drawn.
    cross_check : graphcal.validation.CrossCheck, optional
        The leave-one-image-out cross-check of the error model, if it was run (or why not).
    findings : sequence of Diagnostic
        Further findings of the run, listed with the warnings (the camera-file check,
        :func:`graphcal.app.refined_camera.camera_file_diagnostic`).
    time_alignment : graphcal.streams.TimeAlignment, optional
        Stream data: the figure of both streams' rotation speeds before and after the alignment is embedded
        (``figures['time_alignment']``).

    Returns
    -------
    ReportFiles
    """
    out = Path(os.fspath(out_dir))
    if not out.is_dir():
        raise InputError("out_dir", f"{out} is not an existing folder")
    num = problem.num_images
    if image_names is not None and len(image_names) != num:
        raise InputError("image_names", f"has {len(image_names)} names for {num} images")
    if images is not None and len(images) != num:
        raise InputError("images", f"has {len(images)} entries for {num} images")
    names = list(image_names) if image_names is not None else [problem.image_name(i) for i in range(num)]

    from graphcal.report.figures import history_figure, residual_figure
    from graphcal.report.frames import frames_figure

    svgs = {
        "history": history_figure(result).svg("error per iteration"),
        "residuals": residual_figure(result, names).svg(
            f"residuals per {'image' if has_marks(result) else 'pose pair'}"
        ),
        "frames": frames_figure(result, problem.base_H_tool, target, first_points(problem)).svg(
            "3D view of the frames"
        ),
    }
    if time_alignment is not None:
        from graphcal.report.stream_figure import speeds_figure

        svgs["time_alignment"] = speeds_figure(time_alignment).svg(
            "rotation speeds of both streams before and after the alignment"
        )
    # Per image: the plate projected through the calibrated chain, the marks and their residuals.
    scale = residual_scale(result, problem)
    overlays = draw_overlays(result, problem, names, images=images, target=target, scale=scale, progress=progress)
    page = report_page(
        result,
        problem,
        names=names,
        title=title,
        notes=notes,
        failures=failures,
        check=check,
        truth=truth,
        figures=svgs,
        overlays=overlays,
        scale=scale,
        links=_checked_links(links),
        cross_check=cross_check,
        findings=findings,
    )
    html = _write(out / "report.html", page.encode("utf-8"))
    return ReportFiles(html, svgs, tuple(o.jpeg for o in overlays))


def _checked_links(links: Mapping[str, str] | None) -> Mapping[str, str] | None:
    """The links, each a relative '/'-separated path inside the folder (else the page breaks once it is moved)."""
    for label, path in (links or {}).items():
        parts = str(path).split("/")
        if not path or "\\" in str(path) or ":" in parts[0] or str(path).startswith("/") or ".." in parts:
            raise InputError(
                "links", f"{label!r} -> {path!r}: a link must be a '/'-separated path inside the results folder"
            )
    return links


def _write(path: Path, data: bytes) -> Path:
    return write_atomic(path, data, overwrite=True)  # report files belong to the results folder being written
