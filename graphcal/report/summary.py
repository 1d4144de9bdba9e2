"""What the report says in words and numbers, which the command line prints too: the pose table and the warnings.

:func:`pose_table` gives both calibrated poses with their standard deviations; :func:`plain_warnings` every
warning of a calibration in plain words. :func:`with_cli_words` is the one place where the report's warnings name
the command-line option beside the Python keyword they suggest; :data:`CLI_OPTIONS` is the table of those names
(the command line replaces the keywords with the same table).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from graphcal.pose import matrix_to_halcon_pose

__all__ = ["CLI_OPTIONS", "pose_table", "plain_warnings", "with_cli_words"]

#: A Python keyword as the warnings write it, and the command-line option that does the same.
CLI_OPTIONS = (
    ("robust='huber'", "--robust huber"),
    ("drop_outlier_images=True", "--drop-outlier-images"),
    ("pixel_sigma", "--pixel-sigma"),
)


def pose_table(result) -> list[dict]:
    """Rows of the summary table: one per calibrated pose, values and standard deviations.

    Each row: ``name``, ``values`` (tx, ty, tz in metres, then the three angles of the pose type in degrees),
    ``sigmas`` (same units; 0 for held parameters), ``type`` (HALCON pose type code). The camera pose comes first.
    Standard deviations are those of the covariance's pose parameters (HALCON type 0 unless other types were
    asked for: ``R = Rx(rx) Ry(ry) Rz(rz)``, translation in the parent frame).
    """
    cov = result.covariance
    sd = cov.standard_deviations
    rows = []
    for name in result.unknown_names:
        block = cov.names.index(name)
        ptype = int(cov.pose_types[block])
        values = matrix_to_halcon_pose(result.poses[name], ptype)[:6]
        rows.append(
            {
                "name": name,
                "values": [float(v) for v in values],
                "sigmas": [float(v) for v in sd[6 * block : 6 * block + 6]],
                "type": ptype,
            }
        )
    return rows


def plain_warnings(
    result,
    *,
    image_names: Sequence[str] | None = None,
    failures: Sequence = (),
    check_warnings: Sequence[str] = (),
) -> list[str]:
    """Every warning of a calibration in plain words, most serious first.

    Parameters
    ----------
    result : graphcal.calibration.Result
    image_names : sequence of str, optional
        Names of the problem's images (to name them in the sentences).
    failures : sequence of (index, name, reason)
        Images of the data set in which no plate was found.
    check_warnings : sequence of str
        Sentences of the input-pose check (:func:`graphcal.input_check.check_problem`).
    """

    def name(i: int) -> str:
        return f"image {i} ({image_names[i]})" if image_names is not None and i < len(image_names) else f"image {i}"

    out = []
    if not result.converged:
        out.append(
            f"The optimiser stopped after {result.iterations} iterations without converging ({result.stop_reason}): "
            "the poses may be inaccurate. Check the start values and the robot poses' convention."
        )
    out.extend(result.warnings)
    for index, fname, reason in failures:
        out.append(
            f"No plate was found in {fname} (data-set image {index}): {reason}. It was left out; the other "
            "images keep their own robot poses."
        )
    pairs = [re.match(r"Inconsistent pose pair \((\d+),(\d+)\)", w) for w in check_warnings]
    bad_pairs = [f"({m.group(1)},{m.group(2)})" for m in pairs if m]
    if len(bad_pairs) > 3:
        shown = ", ".join(bad_pairs[:12]) + (f" and {len(bad_pairs) - 12} more" if len(bad_pairs) > 12 else "")
        out.append(
            f"Input-pose check: {len(bad_pairs)} pairs of robot poses moved differently than the camera saw "
            f"(differences beyond the tolerances): {shown}. If the same image appears in many of them, its "
            "robot pose is wrong or paired with the wrong image; if most pairs do, check that the robot poses "
            "are base_H_tool, their rotation convention and their unit."
        )
        check_warnings = [w for w, m in zip(check_warnings, pairs) if not m]
    for sentence in check_warnings:
        out.append(f"Input-pose check: {sentence}")
    rms = result.rms_pixels
    if rms is not None and math.isfinite(rms) and rms > 1.0:
        out.append(
            f"The reprojection RMS is {rms:.3g} px, more than a good detection leaves (usually well below 0.5 px): "
            "check the camera parameters, the robot poses' units and rotation convention, and the image/pose pairing."
        )
    used = len(result.images)
    if used < 8:
        out.append(
            f"Only {used} images were used; 10 to 20 images with varied tool orientations give a steadier result."
        )
    return out


def with_cli_words(text: str) -> str:
    """A warning for the report's readers: the command-line option named beside the Python keyword it suggests."""
    for api, cli in CLI_OPTIONS:
        text = text.replace(api, f"{api} (graphcal calibrate {cli})")
    return text
