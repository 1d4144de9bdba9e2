"""The input checks' findings in the words of stream data (docs/datasets.md, "Streams": the input checks).

On a stream the "images" are camera samples and their robot poses are interpolated on the robot stream, so two
findings of the checks for photographed poses mean something else:

* 'repeated-poses': samples whose robot poses agree within a robot's repeatability are the camera sampling on
  while the robot stands still or turns round, not an image list that names a pose twice. They are 'info' on a
  stream (the error bars still count each such robot pose's error once).
* 'input-pose-image' and 'input-pose-pair': a sample that disagrees is a target pose that is off (a poor
  detection) or a time stamp that is, not a robot pose that belongs to another image. A pair alone (neither of
  its samples named) is 'info' on a stream: each of the two agrees with most of its other partners, and among the
  tens of thousands of pairs a stream's check compares a few beyond 10 robust sigmas are the noise's tails.

The other findings (no rotation, parallel axes, most samples disagreeing) read the same for streams.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from graphcal.diagnostics import Diagnostic

__all__ = ["stream_findings"]

_IMAGE = (
    "The camera sample of {image[0]} disagrees with the robot stream at its time: its pose pairs with the other "
    "samples compared differ by a median {rotation_deg:.3g} deg in screw angle and {translation_mm:.3g} mm along "
    "the screw axis, more than half of them by more than {limit:.3g} robust sigmas of the data's noise "
    "({tolerance_deg:.3g} deg, {tolerance_mm:.3g} mm). Its target pose is off (a poor detection) or its time "
    "stamp is; the joint fit leaves out samples beyond 5 sigma of its residuals."
)
_PAIR = (
    "The camera samples of {image[0]} and {image[1]} disagree: between their times the robot stream moved by a "
    "different rotation or screw translation than the camera saw (screw angles differ by {rotation_deg:.3g} deg, "
    "translations along the screw axis by {translation_mm:.3g} mm), while each agrees with most of its other "
    "partners: one of the two target poses is a little off, or the robot stream between them."
)


def _repeats(found: Diagnostic) -> Diagnostic:
    groups = found.parameters.get("groups", [])
    fields, position = [], 0
    for g in groups:
        fields.append(", ".join(f"{{image[{position + n}]}}" for n in range(len(g))))
        position += len(g)
    lead = "The camera samples {groups} were" if len(groups) == 1 else "{count} runs of camera samples were"
    message = (
        lead + " taken while the robot stood (nearly) still: their interpolated robot poses agree within "
        "{translation_mm:.3g} mm and {rotation_deg:.3g} deg" + (": {groups}" if len(groups) > 1 else "") + ". "
        "Expected on a stream (the camera samples on while the robot pauses or turns round); the error bars count "
        "each such robot pose's error once."
    )
    return replace(found, severity="info", template=message.replace("{groups}", "; ".join(fields)))


def stream_findings(found: Sequence[Diagnostic], samples: int) -> list[Diagnostic]:
    """The input checks' diagnostics (:func:`graphcal.app.common.repeat_check`,
    :func:`graphcal.input_check.check_problem`) of a stream data set's ``samples`` camera samples, worded for
    them. Codes and images are unchanged, parameters too (a disagreeing sample's get ``stream_sample``: the run
    does not raise it to 'bad-robot-pose'). A standstill becomes 'info', and so does a pair alone when the check
    compared more samples than :data:`~graphcal.input_check.ALL_PAIRS_LIMIT` (there a few beyond 10 sigma are the
    noise's tail; a short stream's pairs are as telling as a photographed set's). A repeat that copies a file
    (severity 'error') cannot occur on a stream (no image files) and is left as it is."""
    from graphcal.input_check import ALL_PAIRS_LIMIT

    many_pairs = samples > ALL_PAIRS_LIMIT
    out = []
    for d in found:
        if d.code == "repeated-poses" and d.severity == "warning":
            d = _repeats(d)
        elif d.code == "input-pose-image" and d.parameters.get("tolerances") == "data":
            # (stream_sample: one sample of many, which the run does not raise to 'bad-robot-pose')
            d = replace(d, template=_IMAGE, parameters={**d.parameters, "stream_sample": True})
        elif d.code == "input-pose-pair" and d.severity == "warning":
            d = replace(d, severity="info" if many_pairs else d.severity, template=_PAIR)
        out.append(d)
    return out
