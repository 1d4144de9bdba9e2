"""What the report says in words and numbers, which the command line prints too: the pose table and the diagnostics.

:func:`pose_table` gives both calibrated poses with their standard deviations; :func:`run_diagnostics` every
diagnostic of a calibration run, most serious first: the result's own, and what the run adds (not converged,
images without a plate, the input-pose check, a poor fit, few images). Each audience renders them with its own
words: :data:`CLI_OPTION_WORDS` (the command line names its options), :data:`REPORT_OPTION_WORDS` (the report names
both); nobody re-reads a sentence.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from types import MappingProxyType

import numpy as np

from graphcal.convergence import not_converged_diagnostic
from graphcal.diagnostics import OPTION_WORDS, Diagnostic, highest_severity
from graphcal.pose import matrix_to_halcon_pose
from graphcal.readable_sigmas import readable_sigmas

__all__ = [
    "CLI_OPTION_WORDS",
    "RUN_FINDINGS",
    "REPORT_OPTION_WORDS",
    "pose_table",
    "pose_residual_stats",
    "has_marks",
    "run_diagnostics",
    "failure_diagnostics",
    "as_input_check",
    "plain_warnings",
]

#: The command-line option that does what a diagnostic's suggested keyword does (keys of ``OPTION_WORDS``).
CLI_OPTION_WORDS = MappingProxyType(
    {
        "robust": "--robust huber",
        "drop_outlier_images": "--drop-outlier-images",
        "pixel_sigma": "--pixel-sigma",
        "pose_sigmas": "--pose-sigmas",
        "max_iterations": "--max-iterations",
        "pixel_noise_model": "--model pixel-noise",
    }
)
#: The report's readers may use either: the keyword, with the option beside it.
REPORT_OPTION_WORDS = MappingProxyType(
    {key: f"{OPTION_WORDS[key]} (graphcal calibrate {cli})" for key, cli in CLI_OPTION_WORDS.items()}
)


def pose_table(result) -> list[dict]:
    """Rows of the summary table: one per calibrated pose, values and standard deviations.

    Each row: ``name``, ``values`` (tx, ty, tz in metres, then the three angles of the pose type in degrees),
    ``sigmas`` (same units; 0 for held parameters), ``type`` (HALCON pose type code), ``readable``
    (:class:`graphcal.readable_sigmas.ReadableSigmas`: rotation about the pose's own axes in degrees, translation
    along the parent's axes in mm, whether the Euler-angle sigmas are reliable). The camera pose comes first.
    Standard deviations are those of the covariance's pose parameters (HALCON type 0 unless other types were
    asked for: ``R = Rx(rx) Ry(ry) Rz(rz)``, translation in the parent frame).
    """
    cov = result.covariance
    sd = cov.standard_deviations
    readable = readable_sigmas(cov, result.poses)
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
                "readable": readable[name],
            }
        )
    return rows


def pose_residual_stats(result) -> dict | None:
    """The pose observations' residuals (each measured target pose against the calibrated chain) in numbers.

    Returns
    -------
    dict or None
        ``count`` (pose pairs used), ``rms_deg``, ``max_deg`` (rotation angle of ``Log(inv(measured) chain)``,
        degrees), ``rms_mm``, ``max_mm`` (its translation's length, mm), RMS and largest over the pose pairs used;
        None when the result has no pose observations.
    """
    used = [result.pose_residuals[i] for i in result.images if i in result.pose_residuals]
    if not used:
        return None
    r = np.asarray(used, dtype=float)
    rot = np.degrees(np.linalg.norm(r[:, :3], axis=1))
    trans = 1000.0 * np.linalg.norm(r[:, 3:], axis=1)
    return {
        "count": len(used),
        "rms_deg": float(np.sqrt(np.mean(rot**2))),
        "max_deg": float(rot.max()),
        "rms_mm": float(np.sqrt(np.mean(trans**2))),
        "max_mm": float(trans.max()),
    }


def has_marks(result) -> bool:
    """Whether any image of the result was observed through marks (pose pairs only: no pixels, no px)."""
    return any(len(r) for r in result.residuals)


def failure_diagnostics(failures: Sequence) -> list[Diagnostic]:
    """An 'image-unusable' diagnostic per data-set image left out (``Dataset.failures``: (index, name, reason))."""
    return [
        Diagnostic(
            "image-unusable",
            "warning",
            "{name} (data-set image {index}) was left out: {reason}. The other images keep their own robot poses.",
            parameters={"index": int(index), "name": str(name), "reason": str(reason)},
        )
        for index, name, reason in failures
    ]


def _cross_check_diagnostic(loo) -> Diagnostic:
    """The cross-check's verdict 'no', in words: which way the error bars are off."""
    high = loo.ratio > 1 if math.isfinite(loo.ratio) else loo.median_jackknife_ratio > 1
    return Diagnostic(
        "cross-check-disagrees",
        "warning",
        "The leave-one-image-out cross-check disagrees with the error model: left-out images were off {ratio:.2g} "
        "times what was expected, and the solutions spread {jackknife:.2g} times the reported sigmas. The error bars "
        + (
            "are too small: an error the model does not describe (a component the tests found that a forced "
            "model leaves out, a moving plate, a timing offset, a robot error that is not the same size "
            "everywhere?)."
            if high
            else "are larger than the data show: conservative."
        )
        + " Look at the images with the largest errors in the report.",
        parameters={"ratio": loo.ratio, "jackknife": loo.median_jackknife_ratio},
    )


#: The codes only a run finds (:func:`run_diagnostics`), beside the calibration's, the input check's and the
#: failures' own: what result.json adds to ``diagnostics``.
RUN_FINDINGS = ("not-converged", "cross-check-disagrees", "bad-robot-pose", "high-rms", "few-images")


def run_diagnostics(
    result, *, failures: Sequence = (), check: Sequence[Diagnostic] = (), cross_check=None
) -> list[Diagnostic]:
    """Every diagnostic of a calibration run, in the order the report lists them (below).

    Parameters
    ----------
    result : graphcal.Result
    failures : sequence of (index, name, reason)
        Images of the data set in which no plate was found (``Dataset.failures``).
    check : sequence of Diagnostic
        The input-pose check's (:func:`graphcal.input_check.check_problem`), in the problem's image numbers.
    cross_check : graphcal.validation.CrossCheck, optional
        The leave-one-image-out cross-check: 'cross-check-disagrees' (warning) when its verdict is no.

    Returns
    -------
    list of Diagnostic
        'not-converged' (error), the result's own, 'image-unusable' per failure, the input-pose check's (more
        than three inconsistent pairs summarised as one 'input-pose-pairs'), 'high-rms' above 1 px, 'few-images'
        (info) below 8 images.
    """
    out = []
    if not result.converged and not any(d.code == "not-converged" for d in result.diagnostics):
        out.append(not_converged_diagnostic(result))  # a result that calibrate() did not make (it adds its own)
    out.extend(result.diagnostics)
    if cross_check is not None and cross_check.agrees is False:
        out.append(_cross_check_diagnostic(cross_check.leave_one_out))
    out.extend(failure_diagnostics(failures))
    out.extend(_input_check(check))
    out.extend(_confirmed_bad_poses(result.diagnostics, check))
    rms = result.rms_pixels
    if rms is not None and math.isfinite(rms) and rms > 1.0:
        out.append(
            Diagnostic(
                "high-rms",
                "warning",
                "The reprojection RMS is {rms:.3g} px, more than a good detection leaves (usually well below "
                "0.5 px): check the camera parameters, the robot poses' units and rotation convention, and the "
                "image/pose pairing.",
                parameters={"rms": rms},
            )
        )
    used = len(result.images)
    if used < 8:
        out.append(
            Diagnostic(
                "few-images",
                "info",
                "Only {used} images were used; 10 to 20 images with varied tool orientations give a steadier result.",
                parameters={"used": used},
            )
        )
    return out


def _confirmed_bad_poses(found: Sequence[Diagnostic], check: Sequence[Diagnostic]) -> list[Diagnostic]:
    """'bad-robot-pose' (error) for the images two independent tests name: the input-pose check (the image's pose
    pairs against the camera's motions, before any fit) and the error budget's screening (the image outside the
    budget of a fit without it). Either alone is a warning; together they say the result leans on a wrong pose
    (docs/quality.md: no healthy real set has an image named by both; a 3 deg error in one pose of a real set is)."""
    # (The screening's warning: its gross images are an error of its own already.)
    screened = {i for d in found if d.code == "image-outside-budget" and d.severity == "warning" for i in d.images}
    # A stream's sample is one of many, its robot pose interpolated: the screening's warning says enough there.
    disagree = {
        i for d in check if d.code == "input-pose-image" and not d.parameters.get("stream_sample") for i in d.images
    }
    both = tuple(sorted(screened & disagree))
    if not both:
        return []
    listed = ", ".join(f"{{image[{k}]}}" for k in range(len(both)))
    one = len(both) == 1
    return [
        Diagnostic(
            "bad-robot-pose",
            "error",
            ("The robot pose of " if one else "The robot poses of ") + listed
            + (" is wrong, or belongs to another image" if one else " are wrong, or belong to other images")
            + ": the input-pose check and the error budget's screening both say so, and the result still uses "
            + ("it. Fix that pose (its file, or its row), or leave the image out" if one
               else "them. Fix those poses (their files, or rows), or leave the images out")
            + " (the manifest's indices), and calibrate again.",
            images=both,
        )
    ]  # fmt: skip


def _input_check(check: Sequence[Diagnostic]) -> list[Diagnostic]:
    """The input-pose check's diagnostics as the run reports them: prefixed, many inconsistent pairs as one."""
    pairs = [d for d in check if d.code == "input-pose-pair"]
    others = [d for d in check if d.code != "input-pose-pair"]
    out = []
    if len(pairs) > 3:
        shown = pairs[:12]
        listed = ", ".join(f"({{image[{2 * k}]}},{{image[{2 * k + 1}]}})" for k in range(len(shown)))
        more = f" and {len(pairs) - 12} more" if len(pairs) > 12 else ""
        out.append(
            Diagnostic(
                "input-pose-pairs",
                highest_severity(pairs),  # as serious as the most serious pair: the verdict reads severities
                "Input-pose check: {count} pairs of robot poses moved differently than the camera saw (differences "
                "beyond the tolerances): " + listed + more + ". If the same image appears in many of them, its "
                "robot pose is wrong or paired with the wrong image; if most pairs do, check that the robot poses "
                "are base_H_tool, their rotation convention and their unit.",
                images=tuple(i for d in shown for i in d.images),
                parameters={"count": len(pairs)},
            )
        )
    else:
        others = pairs + others
    return out + [as_input_check(d) for d in others]


def as_input_check(diagnostic: Diagnostic) -> Diagnostic:
    """An input-pose check's diagnostic as a run reports it: its sentence starts with "Input-pose check: "."""
    return replace(diagnostic, template="Input-pose check: " + diagnostic.template)


def plain_warnings(result, *, failures: Sequence = (), check: Sequence[Diagnostic] = ()) -> list[str]:
    """:func:`run_diagnostics` as sentences in the library's words (image numbers, Python keywords)."""
    return [d.message for d in run_diagnostics(result, failures=failures, check=check)]
