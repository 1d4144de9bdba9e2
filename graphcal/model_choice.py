"""Which error model the data support, and the error budget and covariance under it (``calibrate(model=...)``).

The models (:data:`MODELS`) differ in what the estimate is and in what its covariance includes:

============================  ===========================================  ====================================
model                         estimate                                     covariance
============================  ===========================================  ====================================
``'pixel-noise'``             exact robot poses                            pixel noise (the residuals' factor)
``'per-image'``               exact robot poses                            pixel noise and a per-image error
``'intrinsics'``              exact robot poses, camera refined            pixel noise
``'intrinsics+per-image'``    exact robot poses, camera refined            pixel noise and a per-image error
``'robot-noise'``             robot poses as noisy variables (issue 8)     pixel noise and the robot's noise
``'pose-noise'``              pose observations only (no marks)            the pose observations' sigmas
============================  ===========================================  ====================================

``'auto'`` (the default) fits the exact-robot model and tests for a per-image error (:func:`graphcal.budget.
per_image_test`, false alarm rate :data:`graphcal.budget.PER_IMAGE_ALPHA`). When the camera can be refined, it
asks whether the camera's parameters are wrong (:func:`intrinsics_tests`: against the images alone and against the
chain) and if so refines all of them, then tests the refined fit for a per-image error again. Camera
parameters that come with prior sigmas (``intrinsics_sigmas``) are always refined, with their priors. Noisy robot
poses (``robot_noise`` or ``estimate_robot_noise``) choose ``'robot-noise'``; its pixel noise is the images'
floor unless declared.
docs/quality.md, "The error budget", says the same for users.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import gtsam
import numpy as np

from graphcal import _linalg
from graphcal.budget import (
    GROSS_SCREEN_FACTOR,
    MISMATCH_PER_IMAGE,
    ComponentTest,
    ErrorBudget,
    ImageSystems,
    camera_fit_test,
    discrepancy_statistics,
    estimate_per_image,
    image_systems,
    intrinsics_test,
    is_outlier,
    outlier_excess,
    per_image_test,
)
from graphcal.diagnostics import Diagnostic
from graphcal.engine import INTRINSICS_KEY, IntrinsicsMarksTerm, IntrinsicsModel, MarksTerm, Solution
from graphcal.engine.chain_batch import ChainBatch
from graphcal.engine.terms.intrinsics_marks import IntrinsicsChainBatch
from graphcal.errors import InputError
from graphcal.quality import output_maps
from graphcal.reml import summed_sandwich
from graphcal.repeats import pose_labels
from graphcal.sandwich import SandwichParts, covariance_of_sandwich, marks_gram, sandwich_of_normals, sandwich_parts

__all__ = [
    "MODELS",
    "ModelRequest",
    "request_model",
    "MarksFit",
    "marks_fit",
    "Assessment",
    "assess",
    "budget_variable_covariance",
    "intrinsics_tests",
    "residual_shares",
    "covariance_shares",
    "make_budget",
    "missing_components",
    "screened_diagnostic",
    "per_image_diagnostic",
]

#: The models ``calibrate(model=...)`` accepts, with what each means.
MODELS = {
    "auto": "the data choose (module docstring)",
    "pixel-noise": "exact robot poses; the residuals are pixel noise",
    "per-image": "exact robot poses; pixel noise and an error that acts per image",
    "intrinsics": "exact robot poses and refined camera parameters; pixel noise",
    "intrinsics+per-image": "exact robot poses and refined camera parameters; pixel noise and a per-image error",
    "robot-noise": "robot poses as variables with a noise model (errors in variables)",
}


@dataclass(frozen=True)
class ModelRequest:
    """What the caller asked for, checked.

    Attributes
    ----------
    model : str
        As asked (a key of :data:`MODELS`).
    refine : tuple of str or None
        Camera parameters refined in any case (the caller's ``refine_intrinsics``, those with prior sigmas, or all
        for the intrinsics models); None: not unless the data ask for it.
    may_refine : bool
        The data may add the refinement of all camera parameters ('auto').
    per_image : {'test', 'yes', 'no'}
        Whether the covariance includes a per-image error: when the test finds one, always, never.
    robot_noise : bool
        The errors-in-variables estimate.
    """

    model: str
    refine: tuple | None
    may_refine: bool
    per_image: str
    robot_noise: bool


def request_model(model, camera, refine_intrinsics, intrinsics_sigmas, robot_noise: bool) -> ModelRequest:
    """Check ``calibrate``'s model options against each other (InputError naming the option that conflicts)."""
    if model not in MODELS:
        raise InputError("model", f"must be one of {list(MODELS)}, got {model!r}")
    refine = None
    if refine_intrinsics:
        refine = _all_parameters(camera) if refine_intrinsics is True else tuple(refine_intrinsics)
    elif intrinsics_sigmas:
        refine = tuple(intrinsics_sigmas)  # the camera comes with sigmas: they are a prior to refine with
    if model in ("intrinsics", "intrinsics+per-image") and refine is None:
        refine = _all_parameters(camera)
    if robot_noise and model not in ("auto", "robot-noise"):
        raise InputError("model", f"{model!r} cannot be combined with robot_noise / estimate_robot_noise")
    if refine is not None and model in ("pixel-noise", "per-image", "robot-noise"):
        raise InputError(
            "model", f"{model!r} keeps the camera fixed: leave refine_intrinsics / intrinsics_sigmas out, or use "
            "'intrinsics' / 'intrinsics+per-image'"
        )  # fmt: skip
    per_image = {"auto": "test", "per-image": "yes", "intrinsics+per-image": "yes"}.get(model, "no")
    eiv = robot_noise or model == "robot-noise"
    may_refine = model == "auto" and refine is None and not eiv and _refinable(camera)
    return ModelRequest(model, refine, may_refine, per_image, eiv)


def _all_parameters(camera) -> tuple:
    from graphcal.engine import refinable_parameters

    return refinable_parameters(camera)


def _refinable(camera) -> bool:
    try:
        _all_parameters(camera)
    except InputError:
        return False
    return True


@dataclass(frozen=True)
class MarksFit:
    """A chain fit's marks, linearised at the solution (whitened by the solve's pixel sigma ``nominal``).

    Attributes
    ----------
    systems : ImageSystems
        Per image: the chain's and the own fit's residuals, the discrepancy, its information, the maps.
    pose, params : (M, R, 6) and (M, R, n + k) float
        The images' compressed Jacobians (plate pose; free variables, then the refined camera parameters).
    information : (n + k, n + k) float
        The whole objective's information over the same variables (marks, pose observations, priors,
        extensions), at the solve's scales.
    nominal : float
        The pixel sigma the marks were divided by (1 px, or the declared one).
    extra : tuple of (str, float)
        The refined camera parameters after X and Z: names and scales (parameter = scale x variable).
    tangent_map : (12 + k, n + k) float
        From the variables to the covariance record's tangent outputs (plate pose, camera pose, camera
        parameters; :func:`graphcal.quality.output_maps`).
    pose_group : (M,) int
        Per image, the label of its robot pose (:func:`graphcal.repeats.pose_labels`): images that repeat a pose
        are one draw of its error.
    """

    systems: ImageSystems
    pose: np.ndarray
    params: np.ndarray
    information: np.ndarray
    nominal: float
    extra: tuple
    tangent_map: np.ndarray
    pose_group: np.ndarray

    @property
    def repeated_poses(self) -> bool:
        """Whether images repeat a robot pose (:attr:`pose_group`'s labels are 0, 1, ... each used)."""
        return len(self.pose_group) > 0 and int(self.pose_group.max()) + 1 < len(self.pose_group)

    @functools.cached_property
    def marks_information(self) -> np.ndarray:
        """The marks' part of :attr:`information`. (The products below are formed once per fit: the tests, the
        budget, its covariance and the unseen per-image error all read them.)"""
        return marks_gram(self.params)

    @functools.cached_property
    def other_information(self) -> np.ndarray:
        """The other measurements' part of :attr:`information` (pose observations, priors, extensions)."""
        return self.information - self.marks_information

    @functools.cached_property
    def sandwich_parts(self) -> SandwichParts:
        """The sandwich's products over the free variables (:class:`graphcal.sandwich.SandwichParts`)."""
        cross = self.pose.transpose(0, 2, 1) @ self.params  # (M, 6, n): J_C^T J_theta per image
        return sandwich_parts(cross, self.marks_information, self.systems.robot_map, self.pose_group)

    @functools.cached_property
    def bread_inverse(self) -> np.ndarray:
        """``H^-1`` of the sandwich (the marks' information and the other measurements')."""
        return _linalg.inv(self.marks_information + self.other_information)

    def sandwich(self, assessment: Assessment, per_image: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The sandwich's (H, meat) under ``assessment`` (without its per-image error unless ``per_image``)."""
        rot, trans = (assessment.rot_var, assessment.trans_var) if per_image else (0.0, 0.0)
        if not rot and not trans:  # (no per-image error: the levers do not enter, and are not formed)
            h_marks, other = self.marks_information, self.other_information
            return h_marks + other, assessment.pixel_var * h_marks + other
        return self.sandwich_parts.sandwich(rot, trans, assessment.pixel_var, self.other_information)


def marks_fit(marks: MarksTerm, solution: Solution, chain, starts: np.ndarray | None = None,
              pose_group: np.ndarray | None = None) -> MarksFit:  # fmt: skip
    """Linearise a solve's marks at its solution.

    Parameters
    ----------
    marks : MarksTerm or IntrinsicsMarksTerm
        The solve's marks term (exact robot poses).
    solution : Solution
    chain : graphcal.problem.RobotChain
        The robot poses of the marks' images, in the term's order.
    starts : (M, 4, 4) float, optional
        Where the images' own fits start (:func:`graphcal.budget.image_systems`).
    pose_group : (M,) int, optional
        The images' robot pose labels when the caller knows them (:attr:`MarksFit.pose_group`); else found.
    """
    unknowns = solution.unknowns
    marks.evaluate(solution.values, jacobians=True)
    pose, params = marks.batch.compressed_systems()
    extra: tuple = ()
    information = solution.information
    if hasattr(marks, "model"):  # refined intrinsics: the images' systems are those of the refined camera, held
        model = marks.model
        extra = tuple(zip(model.names, (float(s) for s in model.scales)))
        keys = unknowns.keys() + [INTRINSICS_KEY]
        graph = solution.graph_source()
        joint = gtsam.Marginals(graph, solution.values).jointMarginalCovariance(keys).fullMatrix()
        information = _linalg.inv(joint)
    systems = image_systems(_own_batch(marks, solution), chain, solution.x_value, solution.z_value, starts)
    tangent_map, _ = output_maps(unknowns, (solution.x_value, solution.z_value), tuple(s for _, s in extra))
    return MarksFit(systems, pose.copy(), params.copy(), information, marks.pixel_sigma, extra, tangent_map,
                    pose_labels(chain.base_H_tool, checked=True) if pose_group is None else pose_group)  # fmt: skip


def _own_batch(marks: MarksTerm, solution: Solution):
    """A plain batch of the marks evaluated with Jacobians at the solution, of the systems' own (their own fits
    move it off the solution): a shallow copy of the solve's when that is one (each evaluation allocates its
    arrays anew, so the copy's own fits leave the solve's batch as it was); else one built and evaluated."""
    batch = marks.batch
    unknowns = solution.unknowns
    if type(marks) is MarksTerm and type(batch) is ChainBatch and batch.x is unknowns.x and batch.z is unknowns.z:
        # (marks_fit evaluated it at the solution with Jacobians just now; a shallow copy without copy.copy's
        # reduce protocol: the instance dict, as copy.copy copies it)
        out = object.__new__(ChainBatch)
        out.__dict__.update(batch.__dict__)
        return out
    plain = MarksTerm(marks.camera, marks.middles, marks.points_cal, marks.pixels, marks.pixel_sigma,
                      marks.point_weights)  # fmt: skip
    plain.bind(unknowns)
    plain.evaluate(solution.values, jacobians=True)
    return plain.batch


@dataclass(frozen=True)
class Assessment:
    """The per-image part of the budget of one fit (whitened units: the residuals over the solve's sigma).

    Attributes
    ----------
    test : ComponentTest
        The F test of the chain against the images' own fits.
    pixel_var : float
        The per-mark variance: the floor, or 1 for a declared sigma.
    rot_var, trans_var : float
        The per-image robot-pose error's variances (rad^2, length unit^2); 0 without the component.
    screened : tuple of int
        Positions (in the fit's images) left out of the estimate as outliers.
    excess : tuple of float
        Per screened position (same order), its statistic over the screening threshold
        (:func:`graphcal.budget.outlier_excess`).
    """

    test: ComponentTest
    pixel_var: float
    rot_var: float = 0.0
    trans_var: float = 0.0
    screened: tuple = ()
    excess: tuple = ()

    @property
    def has_per_image(self) -> bool:
        """True when the per-image error is in the budget."""
        return self.rot_var > 0 or self.trans_var > 0


def assess(systems: ImageSystems, declared: bool, per_image: str, extra: int = 0,
           pose_group: np.ndarray | None = None) -> Assessment:  # fmt: skip
    """Test for a per-image error and estimate it, screening out images far outside it (``per_image`` as
    :attr:`ModelRequest.per_image`; ``extra``: camera parameters the chain fitted, which the own fits held;
    ``pose_group``: images with one label repeat a robot pose, one draw of its error, judged as one image).

    The screening is a forward search, so that a gross error cannot hide by inflating the estimate it is judged
    by: the worst image is judged against the per-image error estimated without it and a chain refitted without it
    (linearised), and left out if it is an outlier (:func:`graphcal.budget.is_outlier`); then the next worst, at
    most a quarter of the images. The test and the size returned are those of all images: with images screened,
    the calibration judges a fit without them (its pull moved the chain further than a linearisation follows).
    """
    if pose_group is not None and not (np.diff(pose_group) > 0).all() and len(np.unique(pose_group)) < len(pose_group):
        merged = assess(systems.merged(pose_group), declared, per_image, extra)
        screened = np.flatnonzero(np.isin(pose_group, merged.screened))
        return replace(merged, screened=tuple(int(i) for i in screened))
    pixel_var = 1.0 if declared else systems.floor_variance
    test = per_image_test(systems, extra=extra)
    if not systems.full_rank and per_image == "yes":
        raise InputError("model", "a per-image error needs images whose own fits determine their plate poses; a "
                         "telecentric camera's do not (it does not see depth)")  # fmt: skip
    if per_image == "no" or (per_image == "test" and not test.present):
        return Assessment(test, pixel_var)
    keep = np.ones(len(systems.counts), dtype=bool)
    rot, trans = estimate_per_image(systems, pixel_var)
    excess = {}
    for _ in range(len(keep) // 4):
        statistics = discrepancy_statistics(systems, pixel_var, rot, trans, keep)
        worst = int(np.argmax(np.where(keep, statistics, -np.inf)))
        others = keep.copy()
        others[worst] = False
        rot_others, trans_others = estimate_per_image(systems.subset(others), pixel_var)
        judged = discrepancy_statistics(systems, pixel_var, rot_others, trans_others, others)
        if not is_outlier(judged[worst], judged[others]):
            break
        excess[worst] = outlier_excess(judged[worst], judged[others])
        keep = others
    screened = tuple(int(i) for i in np.flatnonzero(~keep))
    return Assessment(test, pixel_var, rot, trans, screened, tuple(excess[i] for i in screened))


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0, 1, ... (a subset's)."""
    if len(labels) and (np.diff(labels) > 0).all():  # (distinct and in order: their ranks)
        return np.arange(len(labels))
    return np.unique(labels, return_inverse=True)[1].astype(int).reshape(-1)


def budget_variable_covariance(fit: MarksFit, assessment: Assessment) -> np.ndarray:
    """The covariance of the free variables (and refined camera parameters) under the budget, whitened units."""
    return covariance_of_sandwich(*fit.sandwich(assessment), fit.bread_inverse)


def intrinsics_tests(marks: MarksTerm, solution: Solution, fit: MarksFit, assessment: Assessment) -> tuple:
    """The two tests of all the camera's refinable parameters at the exact-camera fit ``fit`` of ``marks``, under
    its budget ``assessment``: (against the images alone, against the chain) (:mod:`graphcal.budget`)."""
    model = IntrinsicsModel(marks.camera, _all_parameters(marks.camera))
    batch = _camera_batch(marks, solution, model)
    n, k = fit.params.shape[2], model.dim
    keep = np.ones(batch.num_images, dtype=bool)
    keep[list(assessment.screened)] = False  # the outliers' pull is not the camera's
    # Per image, the Gram matrix of its rows [plate pose, camera, residual] at the solution (the camera as given):
    # the free variables' columns are the plate pose's mapped (variable_maps), so every product the score test
    # needs is a block of it (no compressed system: an image of a plane cannot determine the camera, and its
    # symmetric-root compression costs an eigendecomposition and an SVD per image).
    all_gram = gram = batch.gram_at_poses(batch.chain_matrices(solution.x_value, solution.z_value))
    all_maps = maps = fit.systems.T  # (the batch's variable maps at the solution: the fit's, computed already)
    screened = ~keep
    kept = keep.all()
    if not kept:
        gram, maps = gram[keep], maps[keep]
    g_pp, g_pk = gram[:, :6, :6], gram[:, :6, 6 : 6 + k]
    # The kept images' sum of J_theta^T J_theta, over the stacked images (one product per block).
    h_marks = np.empty((n + k, n + k))
    # (With every image kept, the poses' block is the fit's marks information: the same sum from the compressed
    # systems, to rounding, formed once per fit; the bread the score test inverts is then exactly the fit's.)
    h_marks[:n, :n] = fit.marks_information if kept and not fit.extra else summed_sandwich(maps, g_pp)
    h_marks[:n, n:] = maps.reshape(-1, n).T @ g_pk.reshape(-1, k)
    h_marks[n:, :n] = h_marks[:n, n:].T
    h_marks[n:, n:] = gram[:, 6 : 6 + k, 6 : 6 + k].sum(axis=0)
    gradient = np.zeros(n + k)  # J_theta^T r of the kept images
    gradient[n:] = gram[:, 6 : 6 + k, -1].sum(axis=0)
    # The poses' part of the objective's gradient: zero at the fit with every term (pose observations, priors)
    # when no image is left out; without the screened images, minus their marks' pull.
    if not kept:
        left_out = all_gram[screened]
        gradient[:n] = -(all_maps[screened].transpose(0, 2, 1) @ left_out[:, :6, -1:]).sum(axis=0)[:, 0]
    other = np.zeros((n + k, n + k))
    other[:n, :n] = fit.other_information
    if assessment.rot_var or assessment.trans_var:  # the per-image error's levers: J_C^T J_theta per image
        cross = np.concatenate([g_pp @ maps, g_pk], axis=2)
        h, meat = sandwich_of_normals(cross, h_marks, fit.systems.robot_map[keep], assessment.rot_var,
                                      assessment.trans_var, assessment.pixel_var, other,
                                      _relabel(fit.pose_group[keep]))  # fmt: skip
    else:
        h, meat = h_marks + other, assessment.pixel_var * h_marks + other
    # (With every image kept, the poses' block of h is the fit's own bread, inverted already; without the
    # screened images' marks it is not.)
    chain = intrinsics_test(gradient, h, meat, k, pose_inverse=fit.bread_inverse if kept and not fit.extra else None)
    # The camera against the images alone: at each image's own fit, the camera's normal equations with the plate
    # pose eliminated (the Schur complement of its Gram matrix). (Not rows of the compressed system: an image of a
    # plane cannot determine the camera, so its system is the symmetric root of compress's fallback, which is
    # not triangular; from it the statistic was rounding noise, 41 or 31 on one set as the own fits rounded.)
    own = _own_gram(batch, fit.systems, model)
    h_kk, g_k, floor_sq = _camera_normals(own if kept else own[keep])
    alone = camera_fit_test(h_kk, g_k, floor_sq, batch.counts if kept else batch.counts[keep])
    return alone, chain


def _own_gram(batch: IntrinsicsChainBatch, systems: ImageSystems, model: IntrinsicsModel) -> np.ndarray:
    """Per image, the Gram matrix of its rows [plate pose, camera, residual] at its own fit: at the own fits'
    last linearisation where their batch kept its rows (the poses their last step, below 1e-11 or 1e-12, started from),
    else evaluated at the own fits' poses. (With the plate pose eliminated from the camera's normal equations, the
    residual's part along that step drops out and the rows move by the step: the camera-alone statistic moved
    by 2e-10 relative at most, far below the rounding it shows anyway, tests/test_computed_once.py;
    tests/test_after_routes.py.)"""
    own_batch = systems.own_batch
    if type(own_batch) is ChainBatch and own_batch.camera is model.camera0 and own_batch.last_rows is not None:
        at_own = IntrinsicsChainBatch.sharing(own_batch, model)
        at_own.scratch = batch.scratch  # (the chain's Gram matrix is formed: its rows' memory is spent)
        return at_own.gram_at_poses(own_batch.last_rows[0])
    return batch.gram_at_poses(systems.own)


def _camera_batch(marks: MarksTerm, solution: Solution, model: IntrinsicsModel) -> IntrinsicsChainBatch:
    """A batch of ``marks`` with the camera's parameters as columns (``model``, at the camera as given): the
    solve's own marks shared where it has them (:meth:`IntrinsicsChainBatch.sharing`), else built."""
    batch, unknowns = marks.batch, solution.unknowns
    if (type(marks) is MarksTerm and type(batch) is ChainBatch and batch.x is unknowns.x and batch.z is unknowns.z
            and batch.camera is model.camera0):  # fmt: skip
        return IntrinsicsChainBatch.sharing(batch, model)
    term = IntrinsicsMarksTerm(model, marks.middles, marks.points_cal, marks.pixels, marks.pixel_sigma,
                               marks.point_weights)  # fmt: skip
    term.bind(unknowns)
    return term.batch


def _camera_normals(gram: np.ndarray):
    """Per image, from the Gram matrix (M, 7 + k, 7 + k) of its rows [plate pose (6), camera (k), residual]: the
    camera's normal matrix (M, k, k) and right-hand side (M, k) with the plate pose eliminated, and the residual
    left after the plate pose's step (M,)."""
    pose, rest = gram[:, :6, :6], gram[:, :6, 6:]
    try:
        lower = _linalg.cholesky(pose)  # the plate pose: determined by each image's own fit, as a rule
        w = _linalg.solve_matrices(lower, rest)
        eliminated = w.transpose(0, 2, 1) @ w
    except np.linalg.LinAlgError:  # an own fit that went astray (marks behind the camera): least squares
        eliminated = rest.transpose(0, 2, 1) @ np.linalg.pinv(pose, hermitian=True) @ rest
    schur = gram[:, 6:, 6:] - eliminated
    return schur[:, :-1, :-1], schur[:, :-1, -1], schur[:, -1, -1]


def residual_shares(fit: MarksFit, assessment: Assessment, fixed_cost: float | None) -> dict:
    """The fraction of the chain's squared residuals each component explains (:attr:`ErrorBudget.shares`).

    Pixel noise explains ``s_px^2 (2N - n)`` of them, the camera's refinement what it removed from the fixed
    camera's (``fixed_cost``, when the intrinsics are a component), the per-image error the rest.
    """
    s = fit.systems
    total = float(s.chain_sq.sum()) if fixed_cost is None else fixed_cost
    if total <= 0:
        return {"pixels": 1.0}
    n = fit.params.shape[2]
    pixels = min(assessment.pixel_var * max(2 * int(s.counts.sum()) - n, 0) / total, 1.0)
    intrinsics = 0.0 if fixed_cost is None else min(max(1.0 - float(s.chain_sq.sum()) / total, 0.0), 1.0 - pixels)
    out = {"pixels": pixels, "per_image": max(1.0 - pixels - intrinsics, 0.0)}
    if not assessment.has_per_image:
        out = {"pixels": 1.0 - intrinsics, "per_image": 0.0}
    if fixed_cost is not None:
        out["intrinsics"] = intrinsics
    return out


def covariance_shares(fit: MarksFit, assessment: Assessment) -> dict:
    """The fraction of the camera pose's variance each component makes (:attr:`ErrorBudget.covariance_shares`):
    the mean of its shares of the rotation variance and of the translation variance (each the trace of its
    tangent block), so what makes up the sigmas a user reads.

    The camera parameters' share is what not knowing them adds: the poses' covariance with them marginalised,
    less the one with them known.
    """
    n = fit.params.shape[2] - len(fit.extra)
    h, meat = fit.sandwich(assessment)
    _, pixel_meat = fit.sandwich(assessment, per_image=False)
    inverse = fit.bread_inverse
    total = (inverse @ meat @ inverse)[:n, :n]
    # The poses' bread with the camera's parameters known (without refined ones: the whole bread).
    known = _linalg.inv(h[:n, :n]) if fit.extra else inverse
    parts = {
        "pixels": known @ pixel_meat[:n, :n] @ known,
        "per_image": known @ (meat - pixel_meat)[:n, :n] @ known,
    }
    if fit.extra:
        parts["intrinsics"] = total - parts["pixels"] - parts["per_image"]
    camera = fit.tangent_map[6:12, :n]  # the camera pose's tangent rows
    out = {}
    whole = (camera @ total @ camera.T).diagonal().tolist()
    # (The traces of the 3 x 3 blocks as np.trace sums them, in order, from the diagonal's floats.)
    whole_rot = max(whole[0] + whole[1] + whole[2], 1e-300)
    whole_trans = max(whole[3] + whole[4] + whole[5], 1e-300)
    for k, c in parts.items():
        diag = (camera @ c @ camera.T).diagonal().tolist()
        rot = (diag[0] + diag[1] + diag[2]) / whole_rot
        trans = (diag[3] + diag[4] + diag[5]) / whole_trans
        out[k] = max(0.5 * (rot + trans), 0.0)
    norm = sum(out.values())
    return {k: v / norm for k, v in out.items()} if norm > 0 else {"pixels": 1.0}


def make_budget(
    fit: MarksFit,
    assessment: Assessment,
    tests: tuple,
    intrinsics_sigmas: dict,
    fixed_cost: float | None,
    image_indices,
    requested: str = "auto",
) -> ErrorBudget:
    """The :class:`ErrorBudget` record (pixels and the length unit; radians); ``requested`` the model asked for."""
    s = fit.systems
    count = int(s.counts.sum())
    floor_rms = math.sqrt(float(s.floor_sq.sum()) / count) * fit.nominal if count else math.nan
    chain_rms = math.sqrt(float(s.chain_sq.sum()) / count) * fit.nominal if count else math.nan
    of_covariance = covariance_shares(fit, assessment)
    return ErrorBudget(
        pixel_sigma=math.sqrt(assessment.pixel_var) * fit.nominal,
        floor_sigma=math.sqrt(s.floor_variance) * fit.nominal,
        floor_rms=floor_rms,
        chain_rms=chain_rms,
        requested=requested,
        per_image_rotation=math.sqrt(assessment.rot_var),
        per_image_translation=math.sqrt(assessment.trans_var),
        intrinsics=dict(intrinsics_sigmas),
        shares=residual_shares(fit, assessment, fixed_cost),
        covariance_shares=of_covariance,
        tests=tests,
        screened=tuple(image_indices[i] for i in assessment.screened),
        screened_excess=tuple(assessment.excess),
        dominant=max(of_covariance, key=of_covariance.get),
    )


def screened_diagnostic(budget: ErrorBudget) -> list[Diagnostic]:
    """The images whose pose discrepancy is far outside the budget: an error naming those that are gross errors
    (:data:`graphcal.budget.GROSS_SCREEN_FACTOR` times the screening's threshold and more), a warning naming the
    others."""
    excess = budget.screened_excess or (0.0,) * len(budget.screened)  # not recorded: a warning, as before
    gross = tuple(i for i, e in zip(budget.screened, excess) if e >= GROSS_SCREEN_FACTOR)
    others = tuple(i for i in budget.screened if i not in gross)
    out = []
    if gross:
        one = len(gross) == 1
        ratios = ", ".join(f"{e:.2g}" for i, e in zip(budget.screened, excess) if i in gross)
        out.append(
            Diagnostic(
                "image-outside-budget",
                "error",
                (
                    "Image {images} does not belong to its robot pose: its plate pose is"
                    if one
                    else "Images {images} do not belong to their robot poses: their plate poses are"
                )
                + " far off the chain through "
                + ("that pose" if one else "those poses")
                + f" ({ratios} times the screening's threshold, judged on a fit without "
                + ("it" if one else "them")
                + "; from {factor:.3g} times on it is a gross error). "
                + ("It is" if one else "They are")
                + " still in this fit, which "
                + ("it pulls" if one else "they pull")
                + ". An image replaced by a copy of another, two images swapped, a mirrored image, a robot pose paired "
                "with the wrong image? Fix "
                + ("it" if one else "them")
                + ", or calibrate without "
                + ("it" if one else "them")
                + ".",
                images=gross,
                parameters={
                    "excess": [e for i, e in zip(budget.screened, excess) if i in gross],
                    "factor": GROSS_SCREEN_FACTOR,
                },
            )  # fmt: skip
        )
    if others:
        one = len(others) == 1
        out.append(
            Diagnostic(
                "image-outside-budget",
                "warning",
                (
                    "Image {images} disagrees with its robot pose far more than the other images do (the error "
                    "budget was judged on a fit without it; it is still in this one): a robot pose paired with the "
                    "wrong image, or a plate that moved? Check that pose, or calibrate without that image."
                    if one
                    else "Images {images} disagree with their robot poses far more than the other images do (the "
                    "error budget was judged on a fit without them; they are still in this one): a robot pose paired "
                    "with the wrong image, or a plate that moved? Check those poses, or calibrate without those images."
                ),
                images=others,
                parameters={"excess": [e for i, e in zip(budget.screened, excess) if i in others]},
            )
        )
    return out


def per_image_diagnostic(budget: ErrorBudget, held: bool = False) -> list[Diagnostic]:
    """What a per-image error of this size means, against the images' own fits (``held``: the caller held
    parameters, which is a cause too)."""
    if not budget.has_per_image:
        return []
    rot_deg, trans_mm = math.degrees(budget.per_image_rotation), 1000.0 * budget.per_image_translation
    large = rot_deg > _LARGE_PER_IMAGE[0] or trans_mm > _LARGE_PER_IMAGE[1]
    causes = (
        "the robot's absolute accuracy (typically 0.1-1 mm / 0.01-0.05 deg for an industrial arm, more for a "
        "cobot), images and robot poses taken at different moments, a plate that moved between images"
    )
    if budget.per_image_rotation > MISMATCH_PER_IMAGE[0] or budget.per_image_translation > MISMATCH_PER_IMAGE[1]:
        causes = (  # beyond what a robot's accuracy leaves: a mismatch of images and poses first
            "more than a robot's absolute accuracy leaves (0.1-1 mm / 0.01-0.05 deg for an industrial arm, a few mm "
            "for a cobot): robot poses that belong to other images, images and robot poses taken at different "
            "moments, a plate that moved between images"
        )
    if large:
        causes += ", robot poses in the wrong units or convention, or camera parameters that do not fit"
    if held:
        causes += ", a held parameter (hold=) that is not at its true value"
    return [
        Diagnostic(
            "per-image-error",
            "warning" if large else "info",
            "The marks fit each image alone to {floor_rms:.3g} px RMS, but the chain through the robot poses leaves "
            "a per-image error of about {trans_mm:.3g} mm / {rot_deg:.3g} deg per axis (as a robot-pose error): "
            + causes
            + ". The covariance includes it.",
            parameters={"floor_rms": budget.floor_rms, "trans_mm": trans_mm, "rot_deg": rot_deg},
        )
    ]


# A per-image error above this (deg, mm per axis) is more than a robot's accuracy explains.
_LARGE_PER_IMAGE = (0.2, 2.0)


def missing_components(budget: ErrorBudget, components: tuple) -> tuple:
    """The components the tests found that a forced model's covariance (``components``) leaves out (empty for
    ``'auto'``). The per-image verdict is its last test's (the one on the refined camera's fit, if any); the
    camera is found when either camera test rejects it."""
    if budget.requested == "auto":
        return ()
    found: dict = {}
    for test in budget.tests:
        if test.component == "intrinsics":
            found["intrinsics"] = found.get("intrinsics", False) or test.present
        else:
            found[test.component] = test.present
    included = set(components) | ({"per_image"} if "robot" in components else set())
    return tuple(sorted(c for c, present in found.items() if present and c not in included))
