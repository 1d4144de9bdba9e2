"""Whether a calibration converged, in words: the 'not-converged' diagnostic and the advice its history supports.

:func:`graphcal.calibrate` adds it to ``result.diagnostics`` (severity 'error': poses from an optimiser that did
not meet its stop criterion may be inaccurate), so a library user sees it as a warning and in the result, as the
command line does (exit 1).
"""

from __future__ import annotations

import math

from graphcal.diagnostics import Diagnostic

__all__ = ["not_converged_diagnostic"]


def not_converged_diagnostic(result) -> Diagnostic:
    """'not-converged' (error) for ``result`` (a :class:`graphcal.Result` whose ``converged`` is False).

    The advice follows the error's history [px]: still falling over the last iterations, allow more iterations
    (or refine fewer parameters); stuck, check the start values and the robot poses' convention.
    """
    history = [h for h in result.history_pixels if h is not None and math.isfinite(h)]
    tail = history[-6:]
    falling = len(tail) >= 2 and tail[-1] < tail[0] * (1 - 1e-6)
    if falling:
        advice = (
            "The error was still falling ({first:.4g} px to {last:.4g} px over the last iterations): allow more "
            "({option[max_iterations]}), or refine fewer parameters"
        )
        if result.refined_intrinsics is not None:
            advice += (
                " (the camera's parameters are refined too, model {model}; {option[pixel_noise_model]} keeps them "
                "fixed)"
            )
        advice += "."
    else:
        advice = "Check the start values and the robot poses' convention."
    return Diagnostic(
        "not-converged",
        "error",
        "The optimiser stopped after {iterations} iteration"
        + "s" * (result.iterations != 1)
        + " without converging ({reason}): the poses may be "
        "inaccurate. " + advice,
        parameters={
            "iterations": result.iterations,
            "reason": result.stop_reason,
            "first": tail[0] if tail else float("nan"),
            "last": tail[-1] if tail else float("nan"),
            "model": result.model,
        },
    )
