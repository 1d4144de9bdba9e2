"""A calibration as the terminal shows it: the pose table with sigmas and the quality of the fit, as text lines."""

from __future__ import annotations

import math

import numpy as np

from graphcal.pose import invert, matrix_to_halcon_pose
from graphcal.report.summary import pose_residual_stats, pose_table

__all__ = ["pose_lines", "readable_line", "quality_lines"]


def pose_lines(result) -> list[str]:
    """The pose table as text: both calibrated poses with their sigmas, and the camera's own pose.

    Parameters
    ----------
    result : graphcal.Result

    Returns
    -------
    list of str
        A header, one line per pose (HALCON pose type 0: tx, ty, tz in mm, rx, ry, rz in degrees, each with one
        standard deviation or ``(held)``; a note at its end when the Euler-angle sigmas are unreliable) followed by
        its :func:`readable_line`, the inverted camera pose, and a line on the convention.
    """
    head = f"{'pose':<12}" + "".join(
        f"{h:>22}" for h in ("tx [mm]", "ty [mm]", "tz [mm]", "rx [deg]", "ry [deg]", "rz [deg]")
    )
    lines = [head]
    for row in pose_table(result):
        v, s = row["values"], row["sigmas"]
        cells = []
        for k in range(6):
            value = 1000.0 * v[k] if k < 3 else v[k]
            sigma = 1000.0 * s[k] if k < 3 else s[k]
            digits = 3 if k < 3 else 4
            cell = f"{value:.{digits}f} +- {sigma:.2g}" if sigma > 0 else f"{value:.{digits}f} (held)"
            cells.append(f"{cell:>22}")
        lines.append(f"{row['name']:<12}" + "".join(cells) + _euler_note(row["readable"]))
        lines.append(readable_line(row["readable"]))
    x_name = result.unknown_names[0]
    derived = result.derived_name
    p = matrix_to_halcon_pose(invert(result.poses[x_name]), 0)
    lines.append(
        f"{derived:<12}"
        + "".join(f"{1000 * p[k]:>22.3f}" for k in range(3))
        + "".join(f"{p[k]:>22.4f}" for k in range(3, 6))
        + f"   (inverse of {x_name})"
    )
    lines.append("HALCON pose type 0: p_parent = R p + t, R = Rx(rx) Ry(ry) Rz(rz); +- one standard deviation")
    return lines


def _euler_note(readable) -> str:
    """What a pose row says at its end when its Euler-angle sigmas mean nothing ('' when they do)."""
    if readable.euler_reliable:
        return ""
    return f"   (angle sigmas unreliable, {readable.euler_note}; read the rotation about the axes below)"


def readable_line(readable) -> str:
    """A pose's sigmas in the terms people read, as the line under its row of the pose table.

    Parameters
    ----------
    readable : graphcal.readable_sigmas.ReadableSigmas
        Of the pose ``parent_H_own`` (``cam_H_tool``: parent frame cam, own frame tool).

    Returns
    -------
    str
        One standard deviation of the rotation about the pose's own x, y, z axes and in total (degrees), and of
        the translation along the parent frame's x, y, z axes and in total (mm).
    """
    parent, own = readable.frames
    rot = ", ".join(f"{v:.2g}" for v in readable.rotation_deg)
    trans = ", ".join(f"{v:.2g}" for v in readable.translation_mm)
    return (
        f"{'':<12}+- rotation about {own} x, y, z: {rot} deg (total {readable.rotation_total_deg:.2g} deg); "
        f"translation along {parent} x, y, z: {trans} mm (total {readable.translation_total_mm:.2g} mm)"
    )


def quality_lines(result) -> list[str]:
    """The quality of a calibration as text lines.

    Parameters
    ----------
    result : graphcal.Result

    Returns
    -------
    list of str
        The reprojection RMS [px] and the verdict, the 3D error [mm], the chain against the per-image plate poses
        (mm, deg), how the sigmas were scaled; with pose observations (pose pairs) their residuals and sigmas (mm,
        deg) instead of pixels.
    """
    norms = [np.sqrt(np.sum(r**2, axis=1)) for r in result.residuals if len(r)]
    verdict = "converged" if result.converged else "NOT CONVERGED"
    lines = []
    if norms:
        biggest = max(float(n.max()) for n in norms)
        lines += [
            f"reprojection RMS   {result.rms_pixels:.4g} px (largest residual {biggest:.3g} px); {result.iterations} "
            f"iteration{'s' * (result.iterations != 1)}, {verdict}",
            f"3D error           {1000 * result.rms_metres:.4g} mm RMS distance of the plate points from their marks' "
            "lines of sight",
        ]
    else:
        steps = f"{result.iterations} iteration{'s' * (result.iterations != 1)}"
        lines.append(f"pose pairs only    no marks, no reprojection error; {steps}, {verdict}")
    ep = result.error_pose
    if ep is not None and norms:
        lines.append(
            f"pose chain vs PnP  {1000 * ep.rms_translation:.3g} mm / {ep.rms_rotation_deg:.3g} deg RMS "
            f"(max {1000 * ep.max_translation:.3g} mm / {ep.max_rotation_deg:.3g} deg)"
        )
    poses = pose_residual_stats(result)
    if poses is not None:  # (pose pairs: the residuals of the fit; no PnP, no pixels)
        lines.append(
            f"pose residuals     {poses['rms_mm']:.3g} mm / {poses['rms_deg']:.3g} deg RMS (max {poses['max_mm']:.3g} "
            f"mm / {poses['max_deg']:.3g} deg): the measured target poses against the calibrated chain"
        )
    cov = result.covariance
    if norms and cov.components == ("pixels",):  # (other models: the error model's lines say what they include)
        how = {"declared": "from the declared pixel sigma", "floor": "from the images' own fits' floor"}
        lines.append(
            f"sigmas             {how.get(cov.scale, 'scaled by the residuals')} ({cov.pixel_sigma:.3g} px; "
            f"variance factor {cov.variance_factor:.3g})"
        )
    if result.pose_sigmas is not None:
        rot, trans = result.pose_sigmas
        how = "estimated from the residuals" if result.pose_sigmas_estimated else "given"
        lines.append(f"pose observations  sigma {math.degrees(rot):.3g} deg / {1000 * trans:.3g} mm per axis ({how})")
        if cov.scale == "time-correlated":  # stream data (graphcal.streams.uncertainty)
            lines.append("sigmas             with the errors correlated in time and the time offset's uncertainty")
    return lines
