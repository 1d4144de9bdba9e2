"""The error model of a calibration as the terminal and the report show it: the model, the error budget, what a
new measurement is expected to be off by, and whether the cross-check agreed.

Lengths in mm and angles in degrees; the numbers come from :attr:`graphcal.result.Result.error_budget`,
:attr:`~graphcal.result.Result.covariance` and :class:`graphcal.validation.CrossCheck`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["error_model_lines", "error_model_html", "MODEL_WORDS"]

#: What each model means, in a few words.
MODEL_WORDS = {
    "pixel-noise": "exact robot poses; pixel noise explains the residuals",
    "per-image": "exact robot poses; pixel noise and an error that acts per image",
    "intrinsics": "camera parameters refined with the poses; pixel noise",
    "intrinsics+per-image": "camera parameters refined with the poses; pixel noise and a per-image error",
    "robot-noise": "robot poses as noisy variables (errors in variables)",
    "pose-noise": "pose pairs: the pose observations' estimated sigmas",
}

#: What a forced model assumes (the tests may disagree: the next line says which components they found).
_FORCED_WORDS = {
    "pixel-noise": "exact robot poses; pixel noise alone assumed",
    "per-image": "exact robot poses; pixel noise and a per-image error assumed",
    "intrinsics": "camera parameters refined with the poses; pixel noise alone assumed",
    "intrinsics+per-image": "camera parameters refined with the poses; pixel noise and a per-image error assumed",
}

_COMPONENT_WORDS = {"pixels": "pixel noise", "per_image": "per-image error", "intrinsics": "camera parameters"}
# Components a covariance may include beyond the budget's (an image stream's held time offset).
_OTHER_WORDS = {"time_offset": "the time offset's sigma"}


def _tests_words(budget) -> str:
    words = []
    for t in budget.tests:
        if not math.isfinite(t.p_value):
            continue
        words.append(f"{t.label or t.component} p = {t.p_value:.2g}")
    return ", ".join(words)


def _totals(cov, rows: slice) -> tuple[float, float]:
    """(rotation deg, translation mm): sqrt of the trace of a pose's tangent block."""
    block = cov.tangent[rows, rows]
    return math.degrees(math.sqrt(max(float(np.trace(block[:3, :3])), 0.0))), 1000.0 * math.sqrt(
        max(float(np.trace(block[3:, 3:])), 0.0)
    )


def _missing_components(result) -> str:
    """The components the tests found that a forced model leaves out, in words ('' if none)."""
    return " and ".join(_COMPONENT_WORDS[c] for c in _missing(result))


def _camera_words(result) -> str | None:
    """What the sigmas assume about a camera that was neither refined nor given sigmas (None otherwise)."""
    if result.error_budget.intrinsics or result.refined_intrinsics is not None:
        return None
    failed = [d for d in getattr(result, "diagnostics", ()) if d.code == "intrinsics-not-refined"]
    if failed:  # the test found the camera off; its refinement failed (the warning says why)
        return (
            f"taken as given, although the tests found it off (p = {failed[0].parameters.get('p', math.nan):.2g}) "
            "and refining it failed (see the warnings): its error is not in the sigmas"
        )
    if "intrinsics" in _missing(result):
        return "taken as exact (the model was forced), although the tests found it off: its error is not in the sigmas"
    if result.error_budget.requested != "auto" and not any(
        t.component == "intrinsics" for t in result.error_budget.tests
    ):
        return "taken as exact (no sigmas given; not tested: the model was forced): its error is not in the sigmas"
    return (
        "taken as exact (no sigmas given, the tests found nothing): an error they cannot see, such as a principal "
        "point off by a few pixels, is not in the sigmas"
    )


def _missing(result) -> tuple:
    from graphcal.model_choice import missing_components

    return missing_components(result.error_budget, result.covariance.components)


def _model_words(result) -> str:
    """The model in words; a forced model says what it assumes rather than what the data showed."""
    budget = result.error_budget
    if budget is not None and budget.requested != "auto":
        return f"forced (--model / model=): {_FORCED_WORDS.get(result.model, MODEL_WORDS.get(result.model, ''))}"
    if result.model == "pose-noise" and not result.pose_sigmas_estimated:
        return "pose pairs: the pose observations' sigmas as given (--pose-sigmas / pose_sigmas=)"
    return MODEL_WORDS.get(result.model, "")


def _budget_words(budget) -> str:
    parts = [
        f"pixel noise {budget.pixel_sigma:.3g} px per coordinate (the images' own fits: {budget.floor_rms:.3g} px RMS)"
    ]
    if budget.has_per_image:
        parts.append(
            f"per-image error {1000 * budget.per_image_translation:.3g} mm / "
            f"{math.degrees(budget.per_image_rotation):.3g} deg per axis (as a robot-pose error)"
        )
    if budget.intrinsics:
        parts.append("camera refined (" + ", ".join(f"{k} +- {v:.3g}" for k, v in budget.intrinsics.items()) + ")")
    return "; ".join(parts)


def _screened_words(budget, named: str) -> str | None:
    """The images the budget left out of its estimate, which the fit still holds (None when none): its tests and
    figures describe the other images, not the fit's residuals. ``named``: where the reader finds those images."""
    count = len(budget.screened)
    if not count:
        return None
    return (
        f"judged without {count} image{'s' * (count != 1)} far outside it ({named}): "
        f"{'they are' if count != 1 else 'it is'} still in the fit, whose residuals it does not describe"
    )


def _prediction_words(result) -> str:
    budget = result.error_budget
    return (
        f"expected off by {budget.new_image_rms:.3g} px RMS; a point {1000 * budget.plate_distance:.0f} mm in front "
        f"of the camera, mapped into the base: {1000 * budget.base_point_error:.3g} mm (1 sigma, RMS 3-D)"
    )


def _sigma_words(result) -> str | None:
    """How the reported sigmas compare with pixel noise alone (None when they are the pixel-noise ones)."""
    cov, pixel = result.covariance, result.pixel_covariance
    if pixel is None or cov.components == ("pixels",):
        return None
    includes = [_COMPONENT_WORDS.get(c, _OTHER_WORDS.get(c, c)) for c in cov.components if c != "pixels"]
    if "robot" in cov.components:
        includes = ["the robot's noise" if c == "robot" else c for c in includes]
    name = result.unknown_names[0]
    rot, trans = _totals(cov, slice(6, 12))
    rot_px, trans_px = _totals(pixel, slice(6, 12))
    return (
        f"include {' and '.join(includes)}: {name} {rot:.3g} deg / {trans:.3g} mm (total, 1 sigma); pixel noise "
        f"alone would say {rot_px:.3g} deg / {trans_px:.3g} mm"
    )


def error_model_lines(result, cross_check=None) -> list[str]:
    """The error model as text lines (the terminal's).

    Parameters
    ----------
    result : graphcal.Result
    cross_check : graphcal.validation.CrossCheck, optional

    Returns
    -------
    list of str
        The model and how it was chosen; the budget (px, mm, deg) and its one-sentence summary; what the sigmas
        include against pixel noise alone; what a new image and a point mapped into the base are expected to be
        off by; the cross-check's verdict.
    """
    budget = result.error_budget
    lines = [f"error model        {result.model}: {_model_words(result)}"]
    if budget is not None:
        tests = _tests_words(budget)
        if tests:
            lines[-1] += f" (tests: {tests})"
        missed = _missing_components(result)
        if missed:
            lines.append(f"                   forced: the tests found {missed} that this model leaves out")
        lines.append(f"error budget       {_budget_words(budget)}")
        lines.append(f"                   {budget.summary}")
        screened = _screened_words(budget, "named below")
        if screened:
            lines.append(f"                   the budget was {screened}")
        sigma = _sigma_words(result)
        if sigma:
            lines.append(f"sigmas             {sigma}")
        camera = _camera_words(result)
        if camera:
            lines.append(f"camera             {camera}")
        lines.append(f"a new image        {_prediction_words(result)}")
    if cross_check is not None:
        lines.append(f"cross-check        {cross_check.summary}")
    return lines


def error_model_html(result, cross_check=None) -> list[str]:
    """The report's section on the error model: the budget's components and tests, the predictions, the
    cross-check (HTML fragments)."""
    import html  # (here: the command line's lines need no html, whose entities table costs 2 ms)

    budget = result.error_budget
    parts = ["<h2>Error budget</h2>"]
    parts.append(
        f"<p>Error model <code>{html.escape(result.model)}</code>: {html.escape(_model_words(result))}."
        " The covariance, and every sigma on this page, includes each component below with its own estimated scale "
        "(docs/quality.md, &ldquo;The error budget&rdquo;).</p>"
    )
    if budget is None:
        parts.append("<p>Pose pairs only: the residuals are the pose observations', their sigmas estimated.</p>")
    else:
        parts.append(f"<p><b>{html.escape(budget.summary)}</b></p>")
        screened = _screened_words(budget, "named in the warnings above")
        if screened:
            parts.append(f'<p style="color:#b00">The budget was {html.escape(screened)}.</p>')
        missed = _missing_components(result)
        if missed:
            parts.append(f'<p style="color:#b00">Forced: the tests found {missed} that this model leaves out.</p>')
        rows = []
        sizes = {
            "pixels": f"{budget.pixel_sigma:.3g} px per coordinate (the images' own fits: "
            f"{budget.floor_rms:.3g} px RMS)",
            "per_image": f"{1000 * budget.per_image_translation:.3g} mm / {math.degrees(budget.per_image_rotation):.3g}"
            " deg per axis, as a robot-pose error"
            if budget.has_per_image
            else "none found",
            "intrinsics": ", ".join(f"{k} &plusmn; {v:.3g}" for k, v in budget.intrinsics.items()) or "held as given",
        }
        for key, words in _COMPONENT_WORDS.items():
            if key == "intrinsics" and key not in budget.shares and not budget.intrinsics:
                continue
            share = budget.shares.get(key)
            cov_share = budget.covariance_shares.get(key)
            rows.append(
                f'<tr><td class="l">{words}</td><td class="l">{sizes[key]}</td>'
                f"<td>{'' if share is None else f'{100 * share:.0f} %'}</td>"
                f"<td>{'' if cov_share is None else f'{100 * cov_share:.0f} %'}</td></tr>"
            )
        parts.append(
            '<table><tr><th class="l">component</th><th class="l">size</th><th>share of the residuals</th>'
            f"<th>share of {html.escape(result.unknown_names[0])}'s variance</th></tr>" + "".join(rows) + "</table>"
        )
        test_rows = "".join(
            f'<tr><td class="l">{html.escape(t.method)}</td><td>{t.statistic:.4g}</td><td>{t.p_value:.2g}</td>'
            f"<td>{t.alpha:g}</td><td>{'yes' if t.present else 'no'}</td></tr>"
            for t in budget.tests
            if math.isfinite(t.p_value)
        )
        if test_rows:
            parts.append(
                "<p>The tests that decided (a component is present when p is below the test's level, its false "
                "alarm rate on data without it):</p>"
                '<table><tr><th class="l">test</th><th>statistic</th><th>p</th><th>level</th><th>present</th></tr>'
                + test_rows
                + "</table>"
            )
        sigma = _sigma_words(result)
        if sigma:
            parts.append(f"<p>The sigmas {html.escape(sigma)}.</p>")
        camera = _camera_words(result)
        if camera:
            parts.append(f"<p>The camera's parameters are {html.escape(camera)}.</p>")
        parts.append(f"<p>A new image like these: {html.escape(_prediction_words(result))}.</p>")
    if cross_check is not None:
        style = "" if cross_check.agrees is not False else ' style="color:#b00"'
        unit = "image" if any(len(r) for r in result.residuals) else "pose pair"
        parts.append(
            f"<p{style}>Cross-check (leave one {unit} out, each left-out {unit} predicted by the calibration of the "
            f"others with its covariance and error budget): {html.escape(cross_check.summary)}.</p>"
        )
    return parts
