"""The result of a calibration with its error budget recorded (:func:`with_budget`): the budget's record
(:func:`graphcal.model_choice.make_budget`), the covariance under it (pixel noise, a per-image error, the refined
camera's parameters: each component with its own scale), what it predicts for a new image
(:func:`graphcal.prediction.image_set_predictions`), and the diagnostics the budget gives (screened images, a
per-image error, the plate's scale, a per-image error the test would not see).

:mod:`graphcal.calibration` runs the fits and the tests that choose the model; this module only records what they
found. Poses in metres and radians; covariances in the record's units (:class:`graphcal.quality.Covariance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from graphcal.detectable import unseen_diagnostics, unseen_per_image
from graphcal.engine import PoseUnknown, Solution
from graphcal.model_choice import (
    Assessment,
    budget_variable_covariance,
    make_budget,
    per_image_diagnostic,
    screened_diagnostic,
)
from graphcal.plate_scale import plate_scale, plate_scale_diagnostic
from graphcal.prediction import image_set_predictions
from graphcal.quality import covariance_of_variables
from graphcal.result import Result

__all__ = ["BudgetInput", "with_budget"]


@dataclass(frozen=True)
class BudgetInput:
    """What the budget of a fit is made of (:func:`with_budget`): the fit linearised at its solution (a
    :class:`graphcal.model_choice.MarksFit`), its assessment, the tests run, the fixed camera's cost when the camera
    was refined, the model's name, whether the per-image error is in it, the model asked for, whether the caller
    held parameters."""

    fit: Any
    assessment: Assessment
    tests: tuple
    fixed_cost: float | None
    name: str
    with_per_image: bool
    requested: str
    held: bool


def with_budget(sub, images, result: Result, solved, b: BudgetInput, pixel_covariance) -> Result:
    """The result with its error budget, the covariance under it, and what it predicts for a new image;
    ``sub`` the problem of the fit's images (the problem's images ``images``), ``solved`` the fit's
    :class:`graphcal.fitting.FitOutcome`, ``pixel_covariance`` the pixel-noise covariance with the camera as given
    (HALCON's meaning)."""
    solution, fit, assessment = solved.solution, b.fit, b.assessment
    covariance = result.covariance
    extra_components = (("per_image",) if b.with_per_image else ()) + (("intrinsics",) if fit.extra else ())
    components = ("pixels",) + extra_components
    if b.with_per_image or fit.repeated_poses:  # repeated poses: the sandwich does not count them as independent
        cov_vars = budget_variable_covariance(fit, assessment)
        values = (solution.x_value, solution.z_value)
        covariance = covariance_of_variables(
            solution.unknowns, values, cov_vars, "error-budget", result.covariance.variance_factor,
            math.sqrt(assessment.pixel_var) * fit.nominal, extra=fit.extra, components=components,
        )  # fmt: skip
    elif fit.extra:
        covariance = replace(covariance, components=components)
    intrinsics_sigmas = {}
    refined = result.refined_intrinsics
    if refined is not None:
        sd = covariance.standard_deviations[12:]
        intrinsics_sigmas = dict(zip(refined.names, (float(v) for v in sd)))
        refined = replace(refined, standard_deviations=intrinsics_sigmas)
    mark_images = [images[i] for i in sub.mark_images]
    budget = make_budget(fit, assessment, b.tests, intrinsics_sigmas, b.fixed_cost, mark_images, b.requested)
    out = _amended(result, covariance=covariance, pixel_covariance=pixel_covariance, refined_intrinsics=refined,
                   model=b.name, error_budget=budget)  # fmt: skip
    grams = _prediction_grams(solved, fit)
    predicted = image_set_predictions(sub, out, grams, _padded_points(solved),
                                      None if grams is None else _prediction_information(solution, fit))  # fmt: skip
    budget = _amended(budget, **predicted)
    diagnostics = out.diagnostics + tuple(screened_diagnostic(budget) + per_image_diagnostic(budget, b.held))
    scale = plate_scale(fit, assessment)  # a declared plate size (or robot unit) that is off: only the chain sees it
    diagnostics += tuple(plate_scale_diagnostic(scale, result.unknown_names, covariance.tangent))
    if not b.with_per_image and b.requested == "auto":  # the test chose pixel noise: could it have seen more?
        unseen = unseen_per_image(fit, assessment, budget.plate_distance, size_below_floor=False)
        diagnostics += tuple(unseen_diagnostics(unseen, result.unknown_names[0]))
    return _amended(out, error_budget=budget, diagnostics=tuple(diagnostics))


def _amended(record, **fields):
    """``dataclasses.replace`` of fields that the record's ``__post_init__`` leaves as given (an ErrorBudget's
    predictions, floats; a Result's covariances, refined camera, model name, budget and diagnostics, a tuple),
    without running it again on the others (a Result's would copy every pose array once more): a shallow copy with
    those fields set."""
    out = object.__new__(type(record))  # (copy.copy's copy of the instance dict, without its reduce protocol)
    out.__dict__.update(record.__dict__)
    for name, value in fields.items():
        object.__setattr__(out, name, value)
    return out


def _padded_points(solved) -> tuple | None:
    """The marks' plate points as the prediction pads them ((M, N, 3) padded with each image's first point, (M,)
    counts; :func:`graphcal.prediction.image_set_predictions`): the solve's marks batch holds them so."""
    marks = solved.marks
    return None if marks is None else (marks.batch.points, marks.batch.counts)


def _prediction_grams(solved, fit) -> np.ndarray | None:
    """The prediction's Gram matrices of the marks' perturbation rows (pixels), from the budget's information
    matrices of the same images at the same poses (``fit.systems.N``, whitened by ``fit.nominal``), where every
    mark has weight one and was valid at the solution (else None: the prediction forms its own)."""
    marks = solved.marks
    if marks is None or fit.extra or marks.point_weights is not None:
        return None
    batch = marks.batch
    if not np.logical_and.reduce(np.greater_equal(batch.valid, batch.mask), axis=None):  # (valid where a mark is)
        return None
    return fit.systems.N if fit.nominal == 1.0 else fit.systems.N * fit.nominal**2  # (x 1.0: the same array)


def _prediction_information(solution: Solution, fit) -> np.ndarray | None:
    """The prediction's sum of the images' ``J' J`` over the variables (pixels): the fit's marks information
    (whitened by ``fit.nominal``), where both unknowns are free Pose3 variables (else None: the prediction forms
    its sum from the Gram matrices)."""
    if fit.extra or not all(isinstance(u, PoseUnknown) and u.kind == "pose3" for u in solution.unknowns):
        return None
    return fit.marks_information if fit.nominal == 1.0 else fit.marks_information * fit.nominal**2
