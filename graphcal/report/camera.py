"""The report's section on the refined camera: each refined parameter given and refined, its change, and the
warning when the camera file does not describe the camera (:mod:`graphcal.camera_changes`)."""

from __future__ import annotations

import html
from collections.abc import Mapping

from graphcal.camera_changes import (
    FOCAL_PERCENT,
    PRINCIPAL_PIXELS,
    PRIOR_SIGMAS,
    SIGMAS,
    camera_changes,
    camera_file_mismatch,
    describe_mismatch,
)
from graphcal.io.camera_exports import REFINED_CAMERA_FILES

__all__ = ["refined_camera_html"]


def _value(v: float | None, unit: str, digits: str = ".6g") -> str:
    if v is None:
        return ""
    scale = 1000.0 if unit == "m" else 1.0  # focus in mm
    return f"{scale * v:{digits}}"


def refined_camera_html(result, links: Mapping[str, str] | None = None) -> list[str]:
    """HTML fragments of the section (none when the camera was held).

    Parameters
    ----------
    result : graphcal.Result
    links : dict of str to str, optional
        The results folder's files (label -> file); the refined camera's files among them are named.
    """
    changes = camera_changes(result)
    if not changes:
        return []
    files = [p for p in (links or {}).values() if p in REFINED_CAMERA_FILES.values()]
    parts = ["<h2>Refined camera</h2>"]
    where = (
        "written to " + " and ".join(f'<a href="{html.escape(f)}"><code>{html.escape(f)}</code></a>' for f in files)
        if files
        else "in result.json (<code>refined_camera</code>)"
    )
    parts.append(
        "<p>The calibration refined the camera's parameters with the poses: the calibrated poses hold with this "
        f"camera, not with the camera file given. The refined camera is {where}.</p>"
    )
    if REFINED_CAMERA_FILES["halcon"] not in files and files:
        parts.append(
            "<p>No HALCON camera file: HALCON's distortion models have no exact form of OpenCV's (docs/exports.md, "
            "&ldquo;The refined camera&rdquo;).</p>"
        )
    far = camera_file_mismatch(changes)
    if far:
        off = html.escape(describe_mismatch(far))
        parts.append(
            f'<div class="warn"><p><b>The camera file does not describe this camera ({off})</b>: recalibrate the '
            "camera, or use the refined one. The rule: a focal length more than "
            f"{FOCAL_PERCENT:g} % off, or a principal point more than {PRINCIPAL_PIXELS:g} px off, each beyond "
            f"{SIGMAS:g} of its sigmas; or any parameter beyond {PRIOR_SIGMAS:g} of the sigmas the camera came with "
            "(docs/quality.md).</p></div>"
        )
    rows = []
    for c in changes:
        unit = "mm" if c.unit == "m" else c.unit
        pct = c.change_percent
        z = c.change_sigmas
        style = ' style="background:#fde2e2"' if c.far else ""
        rows.append(
            f'<tr{style}><td class="l"><code>{html.escape(c.name)}</code></td><td>{html.escape(unit)}</td>'
            f"<td>{_value(c.given, c.unit)}</td><td>{_value(c.refined, c.unit)}</td>"
            f"<td>{_value(c.sigma, c.unit, '.3g')}</td><td>{_value(c.change, c.unit, '+.4g')}</td>"
            f"<td>{'' if z is None else f'{z:+.3g}'}</td><td>{'' if pct is None else f'{pct:+.3g}'}</td>"
            f"<td>{_value(c.prior_sigma, c.unit, '.3g')}</td></tr>"
        )
    parts.append(
        '<table><tr><th class="l">parameter</th><th>unit</th><th>given</th><th>refined</th><th>sigma</th>'
        "<th>change</th><th>change [sigmas]</th><th>change [%]</th><th>sigma given</th></tr>"
        + "".join(rows)
        + "</table>"
    )
    return parts
