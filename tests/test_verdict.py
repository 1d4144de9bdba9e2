"""The verdict of a calibration run (graphcal.app.verdict): severities, not codes, decide the exit code."""

from __future__ import annotations

from _scenes import quiet_calibrate

from graphcal.synthetic import make_scene


def test_any_error_severity_finding_makes_the_run_untrusted():
    """The verdict reads severities, never codes: an error another check adds (here a made-up input-pose pair of
    severity error, summarised with three more) counts, and the summary keeps its severity."""
    from graphcal.app.verdict import EXIT_DIAGNOSED, EXIT_OK, run_verdict
    from graphcal.diagnostics import Diagnostic
    from graphcal.report.summary import run_diagnostics

    result = quiet_calibrate(make_scene("moving", num_images=8, pixel_noise=0.2, seed=1).problem)
    assert run_verdict(result.converged, run_diagnostics(result)).exit_code == EXIT_OK
    pairs = [Diagnostic("input-pose-pair", "warning", "pair ({image[0]},{image[1]})", (0, k)) for k in (1, 2, 3)]
    pairs.append(Diagnostic("input-pose-pair", "error", "pair ({image[0]},{image[1]})", (0, 4)))
    diagnostics = run_diagnostics(result, check=pairs)
    summary = [d for d in diagnostics if d.code == "input-pose-pairs"]
    assert len(summary) == 1 and summary[0].severity == "error"
    verdict = run_verdict(result.converged, diagnostics)
    assert verdict.exit_code == EXIT_DIAGNOSED and verdict.status == "untrusted" and verdict.errors == tuple(summary)
    assert run_verdict(False, diagnostics).exit_code == 1  # not converged wins
