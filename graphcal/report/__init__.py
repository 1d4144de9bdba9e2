"""A calibration report: one self-contained HTML page, its figures (inline SVG) and image overlays (JPEG) embedded.

What the report shows (docs/cli.md, "The report"):

- a verdict: converged or not, the reprojection RMS, the 3D errors, and every warning in plain words (degenerate
  motion, outliers, dropped images, images without a plate, the input-pose check);
- both calibrated poses with their standard deviations, the camera's pose inverted, and the strongest correlations;
- the correlation matrix of the pose (and camera) parameters, as a coloured table;
- the error per iteration (figure);
- the RMS and largest residual of each image (figure);
- a 3D view of the base, tool, camera and plate frames for every robot pose (figure);
- one overlay per image observed through marks: the plate projected through the calibrated chain, the measured
  marks and their residual vectors (magnified; the factor is printed) drawn over the image, as HALCON's
  ``disp_caltab`` draws the plate; without the image, over an empty frame of the image's size.

Figures are vector graphics that graphcal writes itself (:mod:`~graphcal.report.svg`, a small plotting toolkit: axes
with linear and log scales, matplotlib's tick choice and number format, lines, markers, bars, legends), inline in
the page: no plotting library is imported, and the report can be made from any program, headless or not.

The modules: :mod:`~graphcal.report.summary` (the pose table and the warnings in plain words, which the command
line prints too), :mod:`~graphcal.report.figures` (error history, residuals), :mod:`~graphcal.report.frames`
(the 3D view of the frames, projected by :func:`~graphcal.report.frames.project`),
:mod:`~graphcal.report.correlations` (the correlation table),
:mod:`~graphcal.report.overlays` (the per-image overlays), :mod:`~graphcal.report.page` (the HTML page),
:mod:`~graphcal.report.writer` (:func:`write_report`) and :mod:`~graphcal.report.text` (the pose table and the
quality lines the command prints).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from graphcal._lazy import lazy_names

# Imported on first use (PEP 562): the command line prints the pose table and the warnings (summary, text) without
# the report, and `calibrate --no-report` need not load the page's and the figures' modules.
_LAZY = {
    "load_image": "graphcal.report.overlays",
    "plain_warnings": "graphcal.report.summary",
    "pose_table": "graphcal.report.summary",
    "ReportFiles": "graphcal.report.writer",
    "write_report": "graphcal.report.writer",
}

if TYPE_CHECKING:
    from graphcal.report.overlays import load_image
    from graphcal.report.summary import plain_warnings, pose_table
    from graphcal.report.writer import ReportFiles, write_report


__getattr__, __dir__ = lazy_names("graphcal.report", globals(), _LAZY)


__all__ = ["ReportFiles", "write_report", "plain_warnings", "pose_table", "load_image"]
