"""``graphcal.suggest_poses``: the next robot poses that most reduce the error, given the images so far.

The problem is calibrated (or its :class:`graphcal.result.Result` given), with the honest covariance of the error
budget: the planner linearises at that estimate, with the budget's pixel sigma and its per-image error (as a
robot-pose error), so that it plans against the error that really dominates. The images already taken give the
prior information; each usable candidate adds its own (:mod:`graphcal.planning.information`); the greedy
selection (:mod:`graphcal.planning.greedy`) minimises the objective (:mod:`graphcal.planning.objectives`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graphcal.errors import InputError
from graphcal.planning.greedy import determinable_basis, greedy_select, scaling
from graphcal.planning.information import LinearModel, check_candidates, image_information
from graphcal.planning.objectives import make_objective, plate_volume
from graphcal.planning.usability import Constraints, usable

__all__ = [
    "Plan",
    "suggest_poses",
    "plan_poses",
    "model_from_result",
    "GAIN_THRESHOLD",
    "camera_pose_sigmas",
    "result_sigmas",
]

#: More images "no longer help" when the next planned image lowers the predicted objective size (an RMS error)
#: by less than this fraction.
GAIN_THRESHOLD = 0.05


@dataclass(frozen=True)
class Plan:
    """What the planner proposes and predicts.

    Attributes
    ----------
    indices : (n,) int
        The chosen candidates, in the order picked (n <= count: fewer when fewer are usable).
    usable : (K,) bool
        Which candidates the constraints accept at the estimate.
    objective : str
    sizes : (n + 1,) float
        The objective as a length (metres; :meth:`Objective.size`) with the images so far, then after each pick.
    covariance : (12, 12) float
        Predicted covariance of theta = [xi_X, xi_Z] (right tangents, [rot, trans], radians and metres) with the
        chosen images added.
    sigmas : dict
        Predicted standard deviations of the camera's own pose (``tool_H_cam`` / ``base_H_cam``) after the plan,
        per axis of the tool (base) frame: ``'rotation'`` (3,) radians, ``'translation'`` (3,) metres.
    weakest : str
        The camera-pose parameter with the largest predicted sigma (rotation x length scale against translation).
    undetermined : tuple of str
        Directions no candidate and no image taken can determine (held, as the calibration holds them).
    beyond_candidates : tuple of str
        Directions the candidates alone cannot determine (a robot that cannot turn freely): only the images
        taken determine them (empty when ``undetermined`` already names them).
    model : LinearModel
    length_scale : float
        The median plate distance, metres.
    prior_images : int
        How many images the plan adds to (0: a rough setup, whose first sizes are the ridge's, meaningless).
    """

    indices: np.ndarray
    usable: np.ndarray
    objective: str
    sizes: np.ndarray
    covariance: np.ndarray
    sigmas: dict
    weakest: str
    undetermined: tuple
    model: LinearModel
    length_scale: float
    prior_images: int = 0
    beyond_candidates: tuple = ()

    @property
    def gains(self) -> np.ndarray:
        """(n,) relative drop of the objective size per pick: ``1 - size_after / size_before``."""
        return 1.0 - self.sizes[1:] / self.sizes[:-1]

    @property
    def saturated(self) -> bool:
        """True when the first planned image lowers the objective by less than :data:`GAIN_THRESHOLD`."""
        return len(self.indices) == 0 or bool(self.gains[0] < GAIN_THRESHOLD)


def suggest_poses(
    problem, candidates, count: int, *, objective: str = "points", constraints: Constraints | None = None, **kwargs
) -> np.ndarray:
    """The indices of the ``count`` candidate robot poses that, added to ``problem``'s images, minimise the
    expected error of ``objective``.

    Parameters
    ----------
    problem : HandEyeProblem
        The images so far (marks; a perspective camera).
    candidates : (K, 4, 4) float
        ``base_H_tool`` poses the robot can reach, metres (e.g. sampled by a motion planner).
    count : int
        How many to choose (>= 1).
    objective : {'points', 'a-optimal', 'd-optimal'}
        :data:`graphcal.planning.objectives.OBJECTIVES`; default the point-mapping error over the working volume.
    constraints : Constraints, optional
        What makes an image usable (defaults from the plate and the camera).
    **kwargs
        ``result`` (a Result of ``problem``: skips the calibration), ``volume`` (V, 3 camera-frame points,
        metres), ``outline`` (P, 3 plate-frame points that must be in the image, default the marks), as
        :func:`plan_poses`.

    Returns
    -------
    (n,) int ndarray
        Indices into ``candidates``, in the order picked; ``n < count`` when fewer candidates are usable or add
        information (a repeat of a pose taken adds none).

    Raises
    ------
    InputError
        ``candidates`` of which none sees the plate within the camera's image and the constraints (with a hint
        when they lie a thousand times farther than the problem's robot poses: millimetres); a ``count`` that is
        not a whole number >= 1; a problem with pose observations or a telecentric camera.
    """
    return plan_poses(problem, candidates, count, objective=objective, constraints=constraints, **kwargs).indices


def plan_poses(
    problem,
    candidates,
    count: int,
    *,
    objective: str = "points",
    constraints: Constraints | None = None,
    result=None,
    volume=None,
    outline=None,
) -> Plan:
    """As :func:`suggest_poses`, with what the planner predicts (a :class:`Plan`)."""
    from graphcal.problem import HandEyeProblem

    if not isinstance(problem, HandEyeProblem):
        raise InputError("problem", f"must be a HandEyeProblem, got {type(problem).__name__}")
    cands = check_candidates(candidates)
    count = _check_count(count)
    constraints = Constraints() if constraints is None else constraints
    if not isinstance(constraints, Constraints):
        raise InputError("constraints", f"must be a graphcal.planning.Constraints, got {type(constraints).__name__}")
    if problem.pose_images:
        raise InputError("problem", "planning needs images with marks; this problem has pose observations")
    if problem.camera.is_telecentric:
        raise InputError("problem", "planning needs a perspective camera (a telecentric one sees no depth)")
    if result is None:
        from graphcal.calibration import calibrate

        result = calibrate(problem)
    model, prior, plate_poses = model_from_result(problem, result, outline)
    length = float(np.median(np.linalg.norm(plate_poses[:, :3, 3], axis=1)))
    volume = plate_volume(plate_poses, model.points_cal) if volume is None else volume
    plan = plan_from_model(
        model, prior, cands, count, objective, constraints, taken=problem.base_H_tool, length=length, volume=volume
    )
    inverted = _inverted_candidates(model, cands, constraints, plan.usable)
    if inverted is not None:
        raise InputError("candidates", inverted)
    if not plan.usable.any():
        reach = float(np.median(np.linalg.norm(problem.base_H_tool[:, :3, 3], axis=1)))
        asked = float(np.median(np.linalg.norm(cands[:, :3, 3], axis=1)))
        raise InputError(
            "candidates",
            f"none of the {len(cands)} candidate poses sees the plate within the camera's image and the "
            f"constraints. They are base_H_tool in metres like the problem's robot poses, which lie a median "
            f"{reach:.3g} m from the base; the candidates lie {asked:.3g} m"
            + (" (millimetres?)" if asked > 100 * reach else ""),
        )
    return plan


#: Candidates of which this many times more are usable inverted (and at least INVERTED_SHARE of them) are
#: tool_H_base: a set of reachable poses is never usable mostly through its inverses by chance.
INVERTED_GAIN = 4
INVERTED_SHARE = 0.05


def _inverted_candidates(model, cands, constraints, ok) -> str | None:
    """The message when the candidates look like tool_H_base (their inverses usable :data:`INVERTED_GAIN` times as
    often, and at least :data:`INVERTED_SHARE` of them), else None."""
    given = int(ok.sum())
    if given >= INVERTED_SHARE * len(cands) * INVERTED_GAIN:
        return None  # (cannot be beaten by enough)
    flipped = int(usable(model, np.linalg.inv(cands), constraints).sum())
    if flipped < INVERTED_GAIN * max(given, 1) or flipped < INVERTED_SHARE * len(cands):
        return None
    return (
        f"{given} of the {len(cands)} candidate poses see the plate within the camera's image and the constraints, "
        f"{flipped} of their inverses do: the candidates look like tool_H_base (the base in the tool frame), not "
        "base_H_tool; invert them (np.linalg.inv(candidates); graphcal plan: the candidates file's poses as "
        "base_H_tool)"
    )


def plan_from_model(model, prior, cands, count, objective, constraints, *, taken, length, volume) -> Plan:
    """The planning step shared by :func:`plan_poses` and the rough setup (:mod:`graphcal.planning.rough_setup`):
    ``prior`` is (H, S) (12, 12) of the images taken, ``taken`` their robot poses (T, 4, 4)."""
    goal = make_objective(objective, model.camera_pose, length, volume)
    ok = usable(model, cands, constraints)
    info = image_information(model, cands)
    total = prior[0] + info.h[ok].sum(axis=0)
    basis, null = determinable_basis(total, length)
    _, null_candidates = determinable_basis(info.h[ok].sum(axis=0), length)
    beyond = () if null.shape[1] else tuple(_describe_null(v / scaling(length), model) for v in null_candidates.T)
    picked = greedy_select(
        prior[0],
        prior[1],
        info,
        ok,
        count,
        goal,
        candidates=cands,
        taken=taken,
        constraints=constraints,
        length_scale=length,
        basis=basis if null.shape[1] else None,
    )
    sigmas = camera_pose_sigmas(picked.covariance, model.camera_pose)
    return Plan(
        indices=picked.indices,
        usable=ok,
        objective=objective,
        sizes=np.array([goal.size(v) for v in picked.values]),
        covariance=picked.covariance,
        sigmas=sigmas,
        weakest=_weakest(sigmas, model.setup, length),
        undetermined=tuple(_describe_null(v / scaling(length), model) for v in null.T),
        model=model,
        length_scale=length,
        prior_images=len(taken),
        beyond_candidates=beyond,
    )


def _check_count(count) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError("count", f"must be a whole number >= 1, got {count!r}")
    return int(count)


def model_from_result(problem, result, outline=None) -> tuple[LinearModel, tuple[np.ndarray, np.ndarray], np.ndarray]:
    """The linear model at ``result``'s estimate with its error budget, the prior (H, S) of ``problem``'s images
    it used, and their plate poses ``cam_H_cal`` (M, 4, 4) at the estimate. ``outline`` (P, 3): the plate-frame
    points that must be inside a usable image (default the marks; :func:`graphcal.planning.usability.plate_outline`).

    The pixel sigma is the covariance's (:attr:`graphcal.quality.Covariance.pixel_sigma`); the per-image error is
    the budget's when the covariance includes it (``'per_image'`` or ``'robot'``), else none.
    """
    cov = result.covariance
    budget = result.error_budget
    per_image = budget is not None and ("per_image" in cov.components or "robot" in cov.components)
    used = [i for i in result.images if i in set(problem.mark_images)]
    observations = [problem.observations[i] for i in used]
    plate = max(observations, key=lambda o: o.num_points).points_cal
    x, z = np.array(result.camera_pose), np.array(result.plate_pose)
    seen = x @ problem.chain_middles[used] @ z
    model = LinearModel(
        problem.setup,
        result.camera,
        x,
        z,
        plate,
        float(cov.pixel_sigma),
        budget.per_image_rotation if per_image else 0.0,
        budget.per_image_translation if per_image else 0.0,
        outline=None if outline is None else np.asarray(outline, dtype=float),
        facing=1.0 if np.median(seen[:, 2, 2]) >= 0 else -1.0,
    )
    h, s = np.zeros((12, 12)), np.zeros((12, 12))
    for i, obs in zip(used, observations):
        info = image_information(model, problem.base_H_tool[i][None], obs.points_cal)
        h += info.h[0]
        s += info.s[0]
    return model, (h, s), model.plate_in_camera(problem.base_H_tool[used])


def camera_pose_sigmas(covariance: np.ndarray, camera_pose: np.ndarray) -> dict:
    """Standard deviations of the camera's own pose ``inv(X)`` per axis of its parent frame (tool or base):
    ``{'rotation': (3,) rad, 'translation': (3,) m}`` from the covariance (12, 12) of theta = [xi_X, xi_Z].

    ``inv(X Exp(xi)) = Exp(-xi) inv(X)``: rotation error ``-w``, translation error ``[t]x w - v`` (t the camera's
    position), both in the parent frame."""
    from graphcal.transforms import invert, skew_matrices

    t = invert(camera_pose)[:3, 3]
    jac = np.zeros((6, 6))
    jac[:3, :3] = -np.eye(3)
    jac[3:, :3] = skew_matrices(t)
    jac[3:, 3:] = -np.eye(3)
    cov = jac @ covariance[:6, :6] @ jac.T
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return {"rotation": sd[:3], "translation": sd[3:]}


def result_sigmas(result) -> tuple[dict, tuple]:
    """``(sigmas, left_out)``: the camera's own pose sigmas of a calibration, as :func:`camera_pose_sigmas` gives
    the planner's (``{'rotation': (3,) rad, 'translation': (3,) m}``), from ``result.covariance``; and the errors
    that covariance includes but the planner's prediction leaves out (``'intrinsics'``: the planner holds the camera
    model, so the refined camera parameters' uncertainty is not in its sigmas)."""
    cov = result.covariance
    block = 6 * list(cov.names).index(result.unknown_names[0])  # the tangent: [rot, trans] per pose, body frame
    tangent = np.asarray(cov.tangent, dtype=float)[block : block + 6, block : block + 6]
    left_out = tuple(c for c in cov.components if c == "intrinsics")
    return camera_pose_sigmas(tangent, np.asarray(result.camera_pose)), left_out


def derived_name(setup: str) -> str:
    """``'tool_H_cam'`` (moving camera) or ``'base_H_cam'`` (stationary): the camera's own pose."""
    return "tool_H_cam" if setup == "moving" else "base_H_cam"


def _weakest(sigmas: dict, setup: str, length: float) -> str:
    parent = "tool" if setup == "moving" else "base"
    scaled = np.concatenate([sigmas["rotation"] * length, sigmas["translation"]])
    k = int(np.argmax(scaled))
    axis = "xyz"[k % 3]
    name = derived_name(setup)
    if k < 3:
        return (
            f"{name}.r{axis} (rotation about the {parent} {axis} axis): {math.degrees(sigmas['rotation'][k]):.3g} deg"
        )
    return f"{name}.t{axis} (position along the {parent} {axis} axis): {1000 * sigmas['translation'][k - 3]:.3g} mm"


def _describe_null(direction: np.ndarray, model: LinearModel) -> str:
    """A direction theta (12,) no pose can determine, in words: its largest part, in the parent frame."""
    x_name, z_name = ("cam_H_tool", "base_H_cal") if model.setup == "moving" else ("cam_H_base", "tool_H_cal")
    parent = {
        x_name: "tool" if model.setup == "moving" else "base",
        z_name: "base" if model.setup == "moving" else "tool",
    }
    parts = {
        (z_name, "translation"): model.plate_pose[:3, :3] @ direction[9:12],
        (z_name, "rotation"): model.plate_pose[:3, :3] @ direction[6:9],
        (x_name, "translation"): direction[3:6],
        (x_name, "rotation"): direction[0:3],
    }
    # Scaled units (translations over the plate distance); the plate's part first: the calibration holds it.
    total = float(np.linalg.norm(direction))
    z_parts = [kv for kv in parts.items() if kv[0][0] == z_name and np.linalg.norm(kv[1]) >= 0.3 * total]
    (name, kind), vec = max(z_parts or parts.items(), key=lambda kv: np.linalg.norm(kv[1]))
    axis = vec / np.linalg.norm(vec)
    frame = parent[name]
    k = int(np.argmax(np.abs(axis)))
    if abs(axis[k]) > math.cos(math.radians(5.0)):
        label = f"{name}.{'t' if kind == 'translation' else 'r'}{'xyz'[k]}"
        return f"{label} (the {kind} along the {frame} {'xyz'[k]} axis)"
    return f"{name} {kind} along the {frame} direction ({axis[0]:.2f}, {axis[1]:.2f}, {axis[2]:.2f})"
