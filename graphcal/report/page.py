"""The report's self-contained HTML page: the verdict, the warnings, the poses, the uncertainty and every figure.

Every figure (inline SVG) and overlay (JPEG, a ``data:`` URL) is embedded once and nothing is fetched from elsewhere, so
the page can be sent by mail alone; the only links are to sibling files of the results folder (result.json, the
pose files), which work from a zip of the folder and are not needed to read the page. An overlay is shown larger
by clicking it (a checkbox and CSS, no script). Lengths are shown in mm and angles in degrees; the result file
stores metres.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
from collections.abc import Mapping, Sequence

import numpy as np

from graphcal.diagnostics import Diagnostic, highest_severity
from graphcal.pose import invert, matrix_to_halcon_pose
from graphcal.report.camera import refined_camera_html
from graphcal.report.correlations import CORRELATION_CSS, correlation_table_html
from graphcal.report.error_model import error_model_html
from graphcal.report.overlays import LEGEND, Overlay
from graphcal.report.summary import (
    REPORT_OPTION_WORDS,
    has_marks,
    pose_residual_stats,
    pose_table,
    run_diagnostics,
)

__all__ = ["report_page"]

_SETUP_WORDS = {
    "moving": "moving camera (eye-in-hand): the camera rides on the robot tool, the plate stands still",
    "stationary": "stationary camera (eye-to-hand): the camera stands still, the robot carries the plate",
}
# What each calibrated pose maps, in HALCON's names too.
_MEANINGS = {
    "cam_H_tool": "maps tool coordinates into the camera frame (HALCON's ToolInCamPose / CamFinalPose)",
    "base_H_cal": "the plate in the robot base frame (CalObjInBasePose / BaseFinalPose)",
    "cam_H_base": "maps base coordinates into the camera frame (BaseInCamPose / CamFinalPose)",
    "tool_H_cal": "the plate in the tool frame (CalObjInToolPose / BaseFinalPose)",
}
_CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
.verdict { padding: 0.8em 1.2em; border-radius: 6px; margin: 1em 0; }
.ok { background: #e9f7ef; border: 1px solid #7bc99a; } .bad { background: #fdecea; border: 1px solid #e08a80; }
.caution { background: #fff8e1; border: 1px solid #e6c35c; } .severity { color: #666; font-size: 0.85em; }
.warn { background: #fff8e1; border: 1px solid #e6c35c; padding: 0.6em 1.2em; border-radius: 6px; }
.muted { color: #666; font-size: 0.9em; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
img { max-width: 100%; border: 1px solid #ddd; }
svg.figure { display: block; max-width: 100%; height: auto; box-sizing: border-box; border: 1px solid #ddd; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(360px, 1fr)); gap: 12px; }
.grid figure { margin: 0; } figcaption { font-size: 0.85em; color: #444; }
tr.badrow td { background: #fdecea; }
.grid input { display: none; } .grid label { display: block; cursor: zoom-in; }
.grid input:checked + label { position: fixed; inset: 0; z-index: 10; background: #1e1e1e;
  cursor: zoom-out; display: flex; flex-direction: column; align-items: center; justify-content: center; }
.grid input:checked + label img { height: 84vh; width: auto; max-width: 96vw; object-fit: contain; border: 0; }
.grid input:checked + label figcaption { color: #eee; font-size: 1em; margin-top: 0.5em; }
figcaption.badcap { color: #b00; } .grid input:checked + label figcaption.badcap { color: #ff8a80; }
.legend { display: flex; flex-wrap: wrap; gap: 0.3em 1.2em; font-size: 0.88em; margin: 0.5em 0 0.8em; }
.glyph { display: inline-block; min-width: 1.6em; text-align: center; background: #3a3a3a; border-radius: 3px;
  font-weight: bold; margin-right: 0.35em; }
.grid .legend { display: none; }
.grid input:checked + label .legend { display: flex; color: #eee; justify-content: center; }
"""
_LARGEST_PAIRS = 20  # pose pairs listed when there are too many for a row each
_GLYPHS = {"outline": "&#9645;", "predicted": "&#9675;", "measured": "+", "residual": "&#8212;",
           "outlier": "&#9633;", "axes": "&#8594;"}  # fmt: skip


def report_page(
    result,
    problem,
    *,
    names: Sequence[str],
    title: str | None,
    notes: Sequence[str],
    failures: Sequence,
    check: Sequence[Diagnostic],
    truth: Mapping | None,
    figures: Mapping[str, bytes],
    overlays: Sequence[Overlay],
    scale: float,
    links: Mapping[str, str] | None,
    cross_check=None,
    findings: Sequence[Diagnostic] = (),
) -> str:
    """The HTML page of a calibration report.

    Parameters
    ----------
    result : graphcal.Result
    problem : graphcal.HandEyeProblem
        The problem the result was computed from.
    names : sequence of str
        Per problem image, its name.
    title : str or None
    notes : sequence of str
        Paragraphs under the title.
    failures : sequence of (index, name, reason)
        Data-set images without a plate.
    check : sequence of Diagnostic
        The input-pose check's (in the problem's image numbers).
    truth : dict, optional
        True poses by name, (4, 4) metres.
    figures : dict of str to str
        The ``<svg>`` elements of ``'history'``, ``'residuals'``, ``'frames'`` (the correlation matrix is a table
        of the page), and ``'time_alignment'`` for stream data.
    overlays : sequence of Overlay
        Their JPEGs are embedded.
    scale : float
        The overlays' residual magnification.
    links : dict of str to str, optional
        Other files of the results folder (label -> path relative to the page's folder).
    cross_check : graphcal.validation.CrossCheck, optional
    findings : sequence of Diagnostic
        Further findings of the run, listed after the others (the camera-file check).
    """
    diagnostics = run_diagnostics(result, failures=failures, check=check, cross_check=cross_check)
    diagnostics += list(findings)
    title = title or f"graphcal hand-eye calibration: {result.setup} camera"
    parts = _head(title, result.setup, notes)
    parts += _verdict(result, problem.num_images, failures, diagnostics, names)
    parts += _result_section(result, truth)
    parts += error_model_html(result, cross_check)
    parts += refined_camera_html(result, links)
    parts += _uncertainty_section(result)
    parts.append("<h2>Error per iteration</h2>")
    parts.append(_figure(figures["history"]))
    parts.append(f"<h2>Residuals per {'image' if has_marks(result) else 'pose pair'}</h2>")
    parts.append(_figure(figures["residuals"]))
    parts.append(_image_table_html(result, names, problem))
    parts.append("<h2>Frames</h2>")
    parts.append(_figure(figures["frames"]))
    if "time_alignment" in figures:  # stream data
        parts.append("<h2>Time alignment</h2>")
        parts.append(
            "<p>The rotation speeds of the robot stream and the target stream: the tool and the camera (or the "
            "plate) are one rigid body, so both turn through the same angle per second. Top: the whole recording "
            "with the camera samples moved by the estimated offset (the curves lie on each other when the offset "
            "is right). Middle: one second where the speed changes fastest, the camera's samples on their own "
            "clock and moved. Bottom: the coarse step's correlation of the two curves against the offset tried, "
            "with the fine offset and its sigma.</p>"
        )
        parts.append(_figure(figures["time_alignment"]))
    parts += _images_section(overlays, scale)
    if links:
        parts.append(
            "<h2>Files</h2><p>Beside this page in the results folder (the links work there and from a zip of the "
            "folder; everything above is in this page):</p><ul>"
            + "".join(
                f'<li><a href="{html.escape(p)}">{html.escape(p)}</a>: {html.escape(label)}</li>'
                for label, p in links.items()
            )
            + "</ul>"
        )
    parts.append("</body></html>")
    return "\n".join(parts)


def _head(title: str, setup: str, notes: Sequence[str]) -> list[str]:
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}{CORRELATION_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="muted">{html.escape(_SETUP_WORDS[setup])}. Made by graphcal '
        f"{_version()} on {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')}. Lengths in mm and angles in degrees on "
        "this page; the result file stores metres.</p>",
    ]
    for note in notes:
        parts.append(f"<p>{html.escape(note)}</p>")
    return parts


# The verdict box's colour by the most serious diagnostic: green with none or only information.
_VERDICT_CLASS = {None: "ok", "info": "ok", "warning": "caution", "error": "bad"}


def _verdict(result, num: int, failures: Sequence, diagnostics: Sequence[Diagnostic], names) -> list[str]:
    """The verdict box (its colour follows the most serious diagnostic) and the diagnostics in words."""
    verdict = _VERDICT_CLASS[highest_severity(diagnostics)]
    ep = result.error_pose
    if result.converged:
        summary = [f"<b>Converged</b> in {result.iterations} iteration{'s' * (result.iterations != 1)}."]
    else:
        summary = [f"<b>NOT converged</b>: {html.escape(result.stop_reason)}."]
    marks = has_marks(result)
    if marks:
        summary.append(
            f"Reprojection RMS <b>{result.rms_pixels:.3g} px</b>; 3D error (RMS distance of the plate points from "
            f"their marks' lines of sight) <b>{1000 * result.rms_metres:.3g} mm</b>."
        )
    poses = pose_residual_stats(result)
    if poses is not None:  # pose pairs: their residuals, in mm and deg (there are no pixels)
        summary.append(
            f"Pose residuals (each measured target pose against the calibrated chain): RMS "
            f"<b>{poses['rms_mm']:.3g} mm / {poses['rms_deg']:.3g} deg</b>, max {poses['max_mm']:.3g} mm / "
            f"{poses['max_deg']:.3g} deg."
        )
    if ep is not None and marks:
        summary.append(
            f"Pose chain against the per-image plate poses: RMS {1000 * ep.rms_translation:.3g} mm / "
            f"{ep.rms_rotation_deg:.3g} deg, max {1000 * ep.max_translation:.3g} mm / {ep.max_rotation_deg:.3g} deg."
        )
    summary.append(
        f"{len(result.images)} {'images' if marks else 'pose pairs'} used of {num}"
        + (f"; {len(result.dropped_images)} dropped" if result.dropped_images else "")
        + (f"; {len(failures)} more without a plate" if failures else "")
        + "."
    )
    if result.converged and verdict == "bad":
        summary.insert(0, "<b>Do not trust this result</b> until the errors below are fixed (graphcal calibrate "
                       "exits with code 6).")  # fmt: skip
    parts = [f'<div class="verdict {verdict}">' + "<br>".join(summary) + "</div>"]
    parts.append("<h2>Warnings</h2>")
    if diagnostics:
        items = "".join(
            f'<li><span class="severity">{d.severity}:</span> '
            f"{html.escape(d.format(lambda i: names[i], REPORT_OPTION_WORDS))}</li>"
            for d in diagnostics
        )
        parts.append(f'<div class="warn"><ul>{items}</ul></div>')
    else:
        stands_out = "image or mark" if marks else "pose pair"
        parts.append(f"<p>None: the motion determines every parameter, no {stands_out} stands out.</p>")
    return parts


def _result_section(result, truth: Mapping | None) -> list[str]:
    """Both poses with their sigmas, what they map, the camera's own pose, the truth, the matrices."""
    x_name, z_name = result.unknown_names
    cov = result.covariance
    parts = ["<h2>Result</h2>"]
    if has_marks(result) or result.pose_sigmas is None:
        scale_words = (
            "from the pixel sigma you declared" if cov.scale == "declared" else "scaled by the noise the residuals show"
        )
        scale_words += f", {cov.pixel_sigma:.3g} px"
    else:
        scale_words = f"from the pose observations' sigmas: {_pose_sigma_words(result)}"
    parts.append(
        "<p>HALCON pose parameters (type 0: <code>p_parent = R p + t</code>, <code>R = Rx(rx) Ry(ry) Rz(rz)</code>), "
        f"&plusmn; one standard deviation ({scale_words}).</p>"
    )
    parts.append(
        '<table><tr><th class="l">pose</th><th>tx [mm]</th><th>ty [mm]</th><th>tz [mm]</th>'
        "<th>rx [deg]</th><th>ry [deg]</th><th>rz [deg]</th><th>type</th></tr>"
    )
    parts.append(_pose_rows_html(result))
    parts.append("</table>")
    parts += _readable_sigmas_html(result)
    parts.append("<ul>" + "".join(f"<li><code>{n}</code>: {_MEANINGS[n]}</li>" for n in (x_name, z_name)) + "</ul>")
    derived = result.derived_name
    hd = invert(result.poses[x_name])
    pd = matrix_to_halcon_pose(hd, 0)
    parts.append(
        f"<p>The camera's own pose, <code>{derived}</code> = inverse of <code>{x_name}</code>: t = "
        f"[{', '.join(_mm(v) for v in pd[:3])}] mm, r = [{', '.join(f'{v:.4f}' for v in pd[3:6])}] deg "
        f"(type 0).</p>"
    )
    if truth:
        parts.append(_truth_html(result, truth))
    parts.append("<details><summary>Matrices and HALCON tuples</summary>")
    for name in (x_name, z_name):
        parts.append(_matrix_html(name, result.poses[name]))
        parts.append(
            f"<p>HALCON pose: <code>[{', '.join(f'{v:.10g}' for v in matrix_to_halcon_pose(result.poses[name], 0))}]"
            "</code></p>"
        )
    parts.append(_matrix_html(derived, hd))
    parts.append("</details>")
    return parts


def _truth_html(result, truth: Mapping) -> str:
    from graphcal.pose import rotation_angle

    rows = []
    for name in result.unknown_names:
        if name in truth:
            t = np.asarray(truth[name], dtype=float)
            dr = math.degrees(rotation_angle(result.poses[name][:3, :3], t[:3, :3]))
            dt = 1000.0 * float(np.linalg.norm(result.poses[name][:3, 3] - t[:3, 3]))
            rows.append(f'<tr><td class="l"><code>{name}</code></td><td>{dt:.4f}</td><td>{dr:.5f}</td></tr>')
    return (
        '<p>Against the known truth (synthetic data):</p><table><tr><th class="l">pose</th>'
        "<th>translation error [mm]</th><th>rotation error [deg]</th></tr>" + "".join(rows) + "</table>"
    )


def _uncertainty_section(result) -> list[str]:
    """How the sigmas were scaled, the strongest correlations and the correlation matrix."""
    cov = result.covariance
    parts = ["<h2>Uncertainty</h2>"]
    corr_rows = "".join(
        f'<tr><td class="l"><code>{a}</code></td><td class="l"><code>{b}</code></td><td>{v:+.3f}</td></tr>'
        for a, b, v in cov.strongest_correlations(5)
    )
    if not has_marks(result) and result.pose_sigmas is not None:
        noise = f"The standard deviations assume the pose observations' noise: {_pose_sigma_words(result)}."
    elif cov.scale == "declared":
        noise = (
            f"The standard deviations assume the pixel sigma you declared, {cov.pixel_sigma:.3g} px; the variance "
            f"factor s0&sup2; = {cov.variance_factor:.3g} says how the residuals compare with it (1: as declared, "
            "much more than 1: the marks are noisier than declared, or the model does not fit)."
        )
    else:
        noise = (
            f"The standard deviations assume the mark noise the residuals show: {cov.pixel_sigma:.3g} px per "
            f"coordinate (variance factor s0&sup2; = {cov.variance_factor:.3g} relative to 1 px)."
        )
    parts.append(
        f"<p>{noise} Strongest correlations (|r| near 1: the data can hardly tell the two parameters apart; tilting "
        "the tool about more varied axes helps):</p>"
    )
    parts.append(
        '<table><tr><th class="l">parameter</th><th class="l">parameter</th><th>r</th></tr>' + corr_rows + "</table>"
    )
    parts.append(correlation_table_html(result))
    return parts


def _images_section(overlays: Sequence[Overlay], scale: float) -> list[str]:
    """Every overlay with its caption, the legend once above them (nothing without overlays)."""
    if not overlays:
        return []
    legend = _legend_html(scale, any(o.outliers for o in overlays))
    parts = ["<h2>Images</h2>"]
    parts.append(
        "<p>Each image with the plate projected through the calibrated chain, the measured marks and the residual "
        f"vectors (magnified {scale:.3g} times). Click an image to see it larger, click again to close.</p>"
    )
    parts.append(legend)
    parts.append('<div class="grid">')
    for overlay in overlays:
        style = ' class="badcap"' if overlay.bad else ""
        key = f"overlay-{overlay.index}"
        parts.append(
            f'<figure><input type="checkbox" id="{key}"><label for="{key}">'
            f"{_img_tag(overlay.jpeg, overlay.caption)}"
            f"<figcaption{style}>{html.escape(overlay.caption)}</figcaption>{legend}</label></figure>"
        )
    parts.append("</div>")
    return parts


def _legend_html(scale: float, outliers: bool) -> str:
    """The overlays' glyphs in words (the outlier box only when an image has outliers)."""
    items = []
    for key, colour, words in LEGEND:
        if key == "outlier" and not outliers:
            continue
        glyph = _GLYPHS[key]
        if key == "axes":
            glyph = f'<span style="color:{colour}">{glyph}</span><span style="color:#2ca02c">{glyph}</span>'
            colour = "inherit"
        items.append(
            f'<span><span class="glyph" style="color:{colour}">{glyph}</span>'
            f"{html.escape(words.format(scale=f'{scale:.3g}'))}</span>"
        )
    return '<div class="legend">' + "".join(items) + "</div>"


def _pose_sigma_words(result) -> str:
    rot, trans = result.pose_sigmas
    how = "estimated from the residuals" if result.pose_sigmas_estimated else "as given"
    words = f"{math.degrees(rot):.3g} deg / {1000 * trans:.3g} mm per axis, {how}"
    if result.covariance.scale == "time-correlated":  # stream data (graphcal.streams.uncertainty)
        words += (
            "; with the errors correlated in time between neighbouring samples and the time offset's uncertainty: "
            "a sandwich over the samples in time order, see docs/datasets.md, Streams"
        )
    return words


def _version() -> str:
    from graphcal._version import __version__

    return __version__


def _mm(v: float) -> str:
    return f"{1000.0 * v:.3f}"


def _figure(svg: str) -> str:
    """A figure of the page: its inline ``<svg>`` (vector: sharp at any zoom, and its text is the page's)."""
    return f'<div class="fig">{svg}</div>'


def _img_tag(data: bytes, alt: str) -> str:
    """A JPEG image (an overlay: the page's only raster images) embedded in the page."""
    return f'<img alt="{html.escape(alt)}" src="data:image/jpeg;base64,{base64.b64encode(data).decode("ascii")}">'


def _pose_rows_html(result) -> str:
    out = []
    for row in pose_table(result):
        v, s = row["values"], row["sigmas"]
        cells = "".join(
            f"<td>{_mm(v[i])} &plusmn; {1000 * s[i]:.2g}</td>" if s[i] else f"<td>{_mm(v[i])} (held)</td>"
            for i in range(3)
        )
        reliable = row["readable"].euler_reliable
        cells += "".join(_angle_cell(v[i], s[i], reliable) for i in range(3, 6))
        out.append(f'<tr><td class="l"><code>{row["name"]}</code></td>{cells}<td>{row["type"]}</td></tr>')
    return "\n".join(out)


def _angle_cell(value: float, sigma: float, reliable: bool) -> str:
    """An angle of the pose table (degrees); its sigma greyed out and marked when it means nothing (gimbal lock)."""
    if not sigma:
        return f"<td>{value:.4f} (held)</td>"
    if reliable:
        return f"<td>{value:.4f} &plusmn; {sigma:.2g}</td>"
    return f'<td>{value:.4f} <span class="muted">(&plusmn; {sigma:.2g}: near gimbal lock)</span></td>'


def _readable_sigmas_html(result) -> list[str]:
    """The sigmas in the terms people read: rotation about each pose's own axes, translation along its parent's."""
    rows = []
    for row in pose_table(result):
        r = row["readable"]
        parent, own = r.frames
        note = "meaningful" if r.euler_reliable else f"<b>not meaningful</b>: {html.escape(r.euler_note)}"
        rows.append(
            f'<tr><td class="l"><code>{row["name"]}</code> <span class="muted">(about {html.escape(own)} axes, '
            f"along {html.escape(parent)} axes)</span></td>"
            + "".join(f"<td>{v:.2g}</td>" for v in r.rotation_deg)
            + f"<td>{r.rotation_total_deg:.2g}</td>"
            + "".join(f"<td>{v:.2g}</td>" for v in r.translation_mm)
            + f'<td>{r.translation_total_mm:.2g}</td><td class="l">{note}</td></tr>'
        )
    return [
        "<p>The same uncertainty without Euler angles (from the tangent covariance, &plusmn; one standard "
        "deviation): the rotation about the pose's own x, y, z axes, in total (the RMS angle), and the translation "
        "of its origin along the parent frame's axes (the axes of tx, ty, tz) and in total. Near gimbal lock (ry "
        "close to &plusmn;90 deg) the angles' sigmas above blow up although the pose is as well determined as "
        "elsewhere: read these.</p>",
        '<table><tr><th class="l">pose</th><th>about x [deg]</th><th>about y [deg]</th><th>about z [deg]</th>'
        "<th>rotation total [deg]</th><th>along x [mm]</th><th>along y [mm]</th><th>along z [mm]</th>"
        '<th>translation total [mm]</th><th class="l">rx, ry, rz sigmas</th></tr>',
        *rows,
        "</table>",
    ]


def _matrix_html(name: str, h: np.ndarray) -> str:
    rows = "\n".join("  [" + ", ".join(f"{v: .9f}" for v in r) + "]" for r in h)
    return f"<b><code>{name}</code></b> (metres)<pre>[\n{rows}\n]</pre>"


def _image_table_html(result, names, problem) -> str:
    if not has_marks(result):
        return _pose_pair_table_html(result, names)
    rows = []
    ep = result.error_pose
    outlier_set = {f.image for f in result.outlier_images}
    for k, idx in enumerate(result.images):
        r = result.residuals[k]
        if len(r):
            norm = np.sqrt(np.sum(r**2, axis=1))
            d = result.sight_distances[k]
            cells = (
                f"<td>{len(r)}</td><td>{math.sqrt(np.mean(norm**2)):.3g}</td><td>{norm.max():.3g}</td>"
                f"<td>{1000 * math.sqrt(np.mean(d**2)):.3g}</td><td>{len(result.outlier_points[k])}</td>"
            )
        else:
            cells = "<td>pose</td><td>-</td><td>-</td><td>-</td><td>-</td>"
        if ep is not None and k < len(ep.translation):
            cells += f"<td>{1000 * ep.translation[k]:.3g}</td><td>{ep.rotation_deg[k]:.3g}</td>"
        else:
            cells += "<td>-</td><td>-</td>"
        cls = ' class="badrow"' if idx in outlier_set else ""
        rows.append(f'<tr{cls}><td>{idx}</td><td class="l">{html.escape(names[idx])}</td>{cells}</tr>')
    for idx in result.dropped_images:
        rows.append(
            f'<tr class="badrow"><td>{idx}</td><td class="l">{html.escape(names[idx])}</td>'
            '<td colspan="7" class="l">dropped: does not fit the others</td></tr>'
        )
    head = (
        '<table><tr><th>#</th><th class="l">image</th><th>marks</th><th>RMS [px]</th><th>max [px]</th>'
        "<th>3D RMS [mm]</th><th>outliers</th><th>chain vs PnP [mm]</th><th>chain vs PnP [deg]</th></tr>"
    )
    return "<details><summary>Per-image table</summary>" + head + "".join(rows) + "</table></details>"


def _pose_pair_table_html(result, names) -> str:
    """The per-pose-pair table: each measured target pose against the calibrated chain (deg, mm).

    Beyond :data:`graphcal.report.figures.MANY_POSE_PAIRS` pairs (a stream), a summary and the
    :data:`_LARGEST_PAIRS` pairs with the largest residuals (rotation or translation, each against its RMS) instead
    of a row per pair: result.json has them all.
    """
    from graphcal.report.figures import MANY_POSE_PAIRS

    rows, values = [], []
    for idx in result.images:
        r = result.pose_residuals.get(idx)
        if r is None:
            rows.append((idx, "<td>-</td><td>-</td>"))
            continue
        rot, trans = math.degrees(float(np.linalg.norm(r[:3]))), 1000 * float(np.linalg.norm(r[3:]))
        values.append((idx, rot, trans))
        rows.append((idx, f"<td>{rot:.3g}</td><td>{trans:.3g}</td>"))
    head = (
        '<table><tr><th>#</th><th class="l">pose pair</th><th>rotation residual [deg]</th>'
        "<th>translation residual [mm]</th></tr>"
    )
    summary = "Per-pose-pair table"
    if len(values) > MANY_POSE_PAIRS:
        idx, rot, trans = (np.array(c) for c in zip(*values))
        score = np.maximum(rot / max(np.sqrt(np.mean(rot**2)), 1e-12), trans / max(np.sqrt(np.mean(trans**2)), 1e-12))
        largest = {int(idx[k]) for k in np.argsort(-score, kind="stable")[:_LARGEST_PAIRS]}
        rows = [(i, cells) for i, cells in rows if i in largest]
        summary = (
            f"The {len(rows)} pose pairs with the largest residuals, of {len(values)} (rotation residual median "
            f"{np.median(rot):.3g}, 95th percentile {np.percentile(rot, 95):.3g}, largest {rot.max():.3g} deg; "
            f"translation {np.median(trans):.3g}, {np.percentile(trans, 95):.3g}, {trans.max():.3g} mm; every "
            "pair's residual is in result.json)"
        )
    body = "".join(f'<tr><td>{i}</td><td class="l">{html.escape(names[i])}</td>{cells}</tr>' for i, cells in rows)
    return f"<details><summary>{html.escape(summary)}</summary>" + head + body + "</table></details>"
