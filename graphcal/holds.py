"""What the motion or the camera made :func:`graphcal.calibrate` hold, in words (the diagnostics
'held-single-axis', 'held-telecentric-depth' of :mod:`graphcal.engine.observability`), and when such a hold makes
the result one not to trust (:func:`arbitrary_holds`; docs/quality.md, "Observability")."""

from __future__ import annotations

from dataclasses import replace

from graphcal.engine.observability import hold_unobservable
from graphcal.engine.unknowns import PARAMETER_NAMES
from graphcal.errors import InputError
from graphcal.result import Result

__all__ = ["with_hold_notes", "arbitrary_holds", "refuse_guessed_holds"]


def refuse_guessed_holds(hold, start, unknown_names) -> None:
    """Refuse parameters held without any start pose (``hold`` names some, ``start`` is empty or None).

    Their values would be graphcal's own closed-form estimate from the images, not a measurement: a held parameter
    keeps its start value and the covariance leaves it out, so the result would be off by that estimate's error
    (a trial saw 23 sigmas) with nothing saying so. A start pose of either unknown carries the user's measurement
    (the other's start follows from it through image 0), as for the automatic holds (:func:`arbitrary_holds`);
    HALCON's ``ToEstimate`` likewise holds start poses the user passed.

    ``hold`` and ``start``: :func:`graphcal.calibrate`'s arguments, already checked as mappings by pose name;
    ``unknown_names``: the problem's two unknowns (other names, and other parameters, are the name check's to
    refuse)."""
    if start:
        return
    for name, words in (hold or {}).items():
        words = [words] if isinstance(words, str) else list(words)
        if words and name in unknown_names and set(words) <= set(PARAMETER_NAMES):  # (else the name check's)
            raise InputError(
                "hold",
                f"holds {', '.join(map(str, words))} of {name!r} at its start value, but no start pose was given: "
                "the value held would be graphcal's own estimate from the images, not a measurement, and the "
                f"sigmas leave a held parameter out. Give the value to hold as start (start={{{name!r}: ...}}), "
                "or hold nothing",
            )


# Which unknown (0: X, 1: Z) each automatic hold of graphcal.engine.observability holds a parameter of.
_HOLD_NOTES = {"held-single-axis": 1, "held-telecentric-depth": 0}


def with_hold_notes(result: Result, problem, unknowns, held_names) -> Result:
    """The result with the words for what the motion or the camera made graphcal hold. Later fits (the error
    budget's refits, a refined camera, dropped images) restart from unknowns that already hold it, so they do not
    say it again: the note comes from the motion and the camera given."""
    names = result.unknown_names
    auto = {k for k, name in enumerate(names) if set(result.held.get(name, ())) - set(held_names.get(name, ()))}
    have = {d.code for d in result.diagnostics}
    if not auto or have >= set(_HOLD_NOTES):
        return result
    _, _, notes, _ = hold_unobservable(problem.chain_middles, problem.camera, *unknowns)
    missing = tuple(d for d in notes if d.code not in have and _HOLD_NOTES.get(d.code) in auto)
    return replace(result, diagnostics=missing + result.diagnostics) if missing else result


def arbitrary_holds(result: Result) -> Result:
    """The result with a single-axis hold made an error when graphcal chose the held value itself.

    The closed-form start value of an unobservable direction is arbitrary (docs/quality.md measures 50-425 mm off),
    and the camera pose's translation along the axis is off by as much, outside every sigma (the covariance leaves
    the held direction out). Held at a start value the user gave, it stays a warning: the value is theirs.
    """
    if not any(d.code == "held-single-axis" for d in result.diagnostics):
        return result
    arbitrary = (
        " The held value is graphcal's own closed-form guess, not a measurement: the camera pose's translation "
        "along that axis is as arbitrary, and its sigmas leave this direction out. Do not use the result as it "
        "stands: give the measured value in the start pose (or hold it at that value), or add tilted poses."
    )
    diagnostics = tuple(
        replace(d, severity="error", template=d.template + arbitrary) if d.code == "held-single-axis" else d
        for d in result.diagnostics
    )
    return replace(result, diagnostics=diagnostics)
