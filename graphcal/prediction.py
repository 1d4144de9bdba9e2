"""What a calibration predicts for a new measurement, and how far off it expects to be.

A new image at robot pose ``T`` shows the plate points at ``project(X A(T) Z p)``; under the calibration's
error model its marks are off by

* their own pixel noise (``2 s_px^2`` per mark, both coordinates),
* the image's per-image error, modelled as a robot-pose error ``T Exp(eps)``, ``eps ~ N(0, D)`` (tool frame,
  [rot, trans]; ``D`` from the error budget, or the robot noise of the errors-in-variables model), and
* the calibration's own error: its covariance over the plate pose, the camera pose and refined camera parameters.

These are independent for an image that is not in the calibration, so the expected sum of squared mark errors is
``2 N s_px^2 + tr(J_theta Cov J_theta^T) + tr(J_eps D J_eps^T)``. The marks' Jacobians come from the camera
model's own ``d pixel / d point`` and the poses' adjoints, not from the engine's solve: every pose column is an
image's camera-frame perturbation rows times a 6 x 6 adjoint, so the traces are those of 6 x 6 Gram matrices of
the rows (:func:`_perturbation_grams`); with refined camera parameters, whose columns are central differences of
the projection, of the whole Jacobians (:func:`_mark_jacobians`). A pose observation (no
marks) predicts its pose residual ``Log(inv(P) X A Z)`` the same way, with the pose observations' sigmas instead
of pixels, its Jacobians central differences (:func:`_chain_jacobians`).

Everything reads a :class:`graphcal.result.Result` only, so the leave-one-out cross-check
(:mod:`graphcal.validation`) predicts each left-out image from the calibration that did not see it.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from graphcal.pose import invert
from graphcal.reml import summed_sandwich
from graphcal.transforms import adjoints, left_perturbation_rows

__all__ = [
    "middle_of",
    "predicted_marks",
    "expected_mark_error",
    "expected_mark_errors",
    "expected_pose_error",
    "base_point_error",
    "image_set_predictions",
    "PREDICTED_IMAGES",
]

# Central-difference steps: radians, and a fraction of the plate distance for translations.
_ROT_STEP = 1e-6
_TRANS_STEP = 1e-6


def middle_of(setup: str, base_H_tool: np.ndarray) -> np.ndarray:
    """The chain constant ``A`` of a robot pose: ``inv(base_H_tool)`` (moving camera) or ``base_H_tool``."""
    return invert(base_H_tool) if setup == "moving" else np.asarray(base_H_tool, dtype=float)


def _right(h: np.ndarray, xi: np.ndarray) -> np.ndarray:
    return h @ gtsam.Pose3.Expmap(np.asarray(xi, dtype=float)).matrix()


def predicted_marks(result, points_cal: np.ndarray, base_H_tool: np.ndarray, camera=None) -> np.ndarray:
    """(N, 2) pixels where the calibration expects the plate points ``points_cal`` (N, 3; plate frame, metres) in
    an image taken at robot pose ``base_H_tool`` (4, 4)."""
    x, z = (result.poses[n] for n in result.unknown_names)
    return _project(result, camera or result.camera, x @ middle_of(result.setup, base_H_tool) @ z, points_cal)


def _project(result, camera, chain: np.ndarray, points_cal: np.ndarray) -> np.ndarray:
    p = points_cal @ chain[:3, :3].T + chain[:3, 3]
    return camera.project(p, check=False)


def _tangent_steps(length: float) -> np.ndarray:
    return np.array([_ROT_STEP] * 3 + [_TRANS_STEP * max(length, 1e-3)] * 3)


def _budget_terms(result) -> tuple[float, np.ndarray]:
    """(pixel variance px^2, D (6,) variances of the robot-pose error: rad^2, length unit^2) of the model the
    covariance describes: its pixel sigma (the budget's, or with pixel noise alone the one the residuals show)."""
    budget = result.error_budget
    per_image = budget is not None and "per_image" in result.covariance.components
    robot = budget is not None and "robot" in result.covariance.components
    rot, trans = (budget.per_image_rotation, budget.per_image_translation) if per_image or robot else (0.0, 0.0)
    return result.covariance.pixel_sigma**2, np.array([rot**2] * 3 + [trans**2] * 3)


def _chain_jacobians(result, points_cal, base_H_tool, residual):
    """Central differences of ``residual(x, a, z, camera)`` over the covariance's variables and the robot error.

    Returns (J_theta (r, 12 + k) in the order of ``result.covariance.tangent``, J_eps (r, 6)).
    """
    x_name, z_name = result.unknown_names
    x, z = result.poses[x_name], result.poses[z_name]
    a = middle_of(result.setup, base_H_tool)
    camera = result.camera
    length = float(np.linalg.norm((x @ a @ z)[:3, 3]))
    steps = _tangent_steps(length)
    cov = result.covariance
    extras = [n.split(".", 1)[1] for n in cov.parameter_names[12:]]
    columns = []
    for which in ("z", "x"):
        for j in range(6):
            xi = np.zeros(6)
            xi[j] = steps[j]
            if which == "z":
                plus, minus = residual(x, a, _right(z, xi), camera), residual(x, a, _right(z, -xi), camera)
            else:
                plus, minus = residual(_right(x, xi), a, z, camera), residual(_right(x, -xi), a, z, camera)
            columns.append((plus - minus) / (2 * steps[j]))
    values = camera.parameters() if extras else {}
    for name in extras:
        h = 1e-6 * max(abs(float(values[name])), 1.0)
        plus = residual(x, a, z, camera.with_parameters(**{name: float(values[name]) + h}))
        minus = residual(x, a, z, camera.with_parameters(**{name: float(values[name]) - h}))
        columns.append((plus - minus) / (2 * h))
    robot = []
    t = np.asarray(base_H_tool, dtype=float)
    for j in range(6):
        eps = np.zeros(6)
        eps[j] = steps[j]
        plus = residual(x, middle_of(result.setup, _right(t, eps)), z, camera)
        minus = residual(x, middle_of(result.setup, _right(t, -eps)), z, camera)
        robot.append((plus - minus) / (2 * steps[j]))
    return np.stack(columns, axis=1), np.stack(robot, axis=1)


def _rigid_inverses(h: np.ndarray) -> np.ndarray:
    """(..., 4, 4) rigid inverses of (..., 4, 4) transforms (:func:`graphcal.pose.invert` of each)."""
    out = np.zeros_like(h)
    rt = np.swapaxes(h[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = np.einsum("...ij,...j->...i", -rt, h[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _mark_jacobians(result, points: np.ndarray, robot_poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M images' projected marks (rows x0, y0, x1, ... per image) differentiated over the covariance's variables
    and the robot error, as :func:`_chain_jacobians`'s central differences but analytically for the poses: one
    projection with the camera's own Jacobian ``d pixel / d p_cam`` (all images at once) gives each mark's rows
    ``[p_cam x g, g]`` for a camera-frame perturbation of the image's plate pose ``C = X A Z``, and the adjoints
    carry them to each variable. Refined camera parameters stay central differences of the projection (one pair of
    projections each). Returns (J_theta (M, 2N, 12 + k) in the order of ``result.covariance.tangent``, J_eps (M,
    2N, 6)); ``points`` (M, N, 3) the images' plate points (padded as the caller likes), ``robot_poses`` (M, 4,
    4)."""
    x_name, z_name = result.unknown_names
    x, z = result.poses[x_name], result.poses[z_name]
    camera = result.camera
    extras = [n.split(".", 1)[1] for n in result.covariance.parameter_names[12:]]
    m, n = points.shape[:2]
    a = _rigid_inverses(robot_poses) if result.setup == "moving" else robot_poses
    xa = x @ a
    base = xa @ z
    planes = (base[:, :3, :3] @ points.transpose(0, 2, 1) + base[:, :3, 3:]).transpose(1, 0, 2).reshape(3, -1)
    _, jp, _ = camera.project_planes(planes[0], planes[1], planes[2], True)
    left = np.ascontiguousarray(left_perturbation_rows(*planes, jp).transpose(2, 0, 1)).reshape(m, 2 * n, 6)
    # Right perturbations to the camera-frame one: C Exp(xi_Z) = Exp(Ad(C) xi_Z) C, X Exp(xi_X) A Z = Exp(Ad(X)
    # xi_X) C; the robot's T Exp(eps): A = inv(T) moves C by Exp(-Ad(X) eps) (moving camera), A = T by
    # Exp(Ad(X T) eps) (stationary).
    ad_x = adjoints(x[None])[0]
    left_x = left @ ad_x
    columns = [left @ adjoints(base), left_x]
    robot = -left_x if result.setup == "moving" else left @ adjoints(xa)
    values = camera.parameters() if extras else {}
    base_points = np.ascontiguousarray(planes.T) if extras else None
    for name in extras:
        h = 1e-6 * max(abs(float(values[name])), 1.0)
        plus = camera.with_parameters(**{name: float(values[name]) + h}).project(base_points, check=False)
        minus = camera.with_parameters(**{name: float(values[name]) - h}).project(base_points, check=False)
        columns.append(((plus - minus) / (2 * h)).reshape(m, 2 * n, 1))
    return np.concatenate(columns, axis=2), robot


def expected_mark_error(result, points_cal: np.ndarray, base_H_tool: np.ndarray) -> float:
    """The RMS distance (pixels) the calibration expects between predicted and measured marks of a new image.

    Parameters
    ----------
    result : Result
    points_cal : (N, 3) float
        The plate points the image shows (plate frame, metres).
    base_H_tool : (4, 4) float
        The robot pose it is taken at.
    """
    return expected_mark_errors(result, [points_cal], [base_H_tool])[0]


def expected_mark_errors(result, points_cal: list, base_H_tool: list) -> list[float]:
    """:func:`expected_mark_error` of several new images at once (one projection of all their perturbed marks):
    ``points_cal`` a list of (N_i, 3) plate points (plate frame, metres), ``base_H_tool`` a list of (4, 4) robot
    poses; the RMS per image, pixels."""
    points, counts = _padded(points_cal)
    return _expected_mark_errors(result, points, counts, np.array(base_H_tool, dtype=float))


def _padded(points_cal: list) -> tuple[np.ndarray, np.ndarray]:
    """(M, N, 3) the images' plate points, padded with each image's first point, and (M,) their counts."""
    points_list = [np.asarray(p, dtype=float) for p in points_cal]
    counts = np.array([len(p) for p in points_list])
    if (counts == counts[0]).all():
        return np.array(points_list), counts
    points = np.empty((len(points_list), int(counts.max()), 3))
    for i, p in enumerate(points_list):  # padding repeats the image's first point; its rows are not counted
        points[i] = p[0]
        points[i, : len(p)] = p
    return points, counts


def _expected_mark_errors(result, points: np.ndarray, counts: np.ndarray, base_H_tool: np.ndarray) -> list[float]:
    """:func:`expected_mark_errors` of padded points (:func:`_padded`)."""
    if len(result.covariance.parameter_names) > 12:  # refined camera parameters: their columns as well
        return _expected_from_jacobians(result, points, counts, base_H_tool)
    pixel_var, d = _budget_terms(result)
    # Without camera parameters every column is a camera-frame perturbation of the plate pose mapped by a 6 x 6
    # (or 6 x 12) matrix A_i, so sum_rows (J Cov J^T) = tr(A_i Cov A_i^T G_i) with G_i the 6 x 6 Gram matrix of
    # the image's perturbation rows: no (M, 2N, 12) Jacobian (the same sums in another order).
    middles = _rigid_inverses(base_H_tool) if result.setup == "moving" else base_H_tool
    gram, ad_base, ad_x, xa, _ = _perturbation_grams(result, points, counts, middles)
    m = len(gram)
    maps = np.concatenate([ad_base, np.broadcast_to(ad_x, (m, 6, 6))], axis=2)
    robot = np.broadcast_to(-ad_x, (m, 6, 6)) if result.setup == "moving" else adjoints(xa)
    spread = maps @ result.covariance.tangent @ maps.transpose(0, 2, 1)
    total = 2 * counts * pixel_var + (spread * gram).sum(axis=(1, 2))
    if d.any():
        total = total + ((robot * d) @ robot.transpose(0, 2, 1) * gram).sum(axis=(1, 2))
    return [math.sqrt(max(float(t), 0.0) / c) for t, c in zip(total, counts)]


def _expected_square_sum(result, points: np.ndarray, counts: np.ndarray, middles: np.ndarray,
                         base_H_tool: np.ndarray, grams: np.ndarray | None = None, terms: tuple | None = None,
                         information: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:  # fmt: skip
    """The expected squared mark errors (px^2) summed over the marks of the images (padded points, their chain
    middles ``A_i`` and robot poses; ``grams`` their perturbation rows' Gram matrices if known; ``terms``
    :func:`_budget_terms` of the result if known): the :func:`_expected_mark_errors`' ``count x RMS^2`` summed,
    the traces summed over the images before they are taken (12 x 12 sums of the Gram matrices, no per-image
    product); and the chain poses ``X A_i Z`` (M, 4, 4) it formed on the way (None with refined camera
    parameters or ``information``), ``(X @ A_i) @ Z`` as the caller would form them.

    ``information``: (12, 12) the sum of these images' ``J_i' J_i`` over the variables (X's tangent, then Z's),
    pixels, when the caller has it and both unknowns are free Pose3 variables (then the covariance's tangent is
    theirs, plate pose first): the 12 x 12 sum is that matrix permuted, not formed again (the same sums in
    another order)."""
    if len(result.covariance.parameter_names) > 12:
        errors = np.array(_expected_from_jacobians(result, points, counts, base_H_tool))
        return float(np.sum(errors**2 * counts)), None
    pixel_var, d = _budget_terms(result) if terms is None else terms
    if information is not None:
        # sum_i A_i^T G_i A_i is the marks' information over the variables, permuted to the plate pose first
        # (A_i G_i A_i' and T_i' N_i T_i are one image's J' J: J = rows A_i = rows T_i for Pose3 variables).
        s = information[_PLATE_FIRST][:, _PLATE_FIRST]
        total = 2 * int(counts.sum()) * pixel_var + float((result.covariance.tangent * s).sum())
        if d.any():  # the robot error's map: -Ad(X) (moving camera: the camera pose's block), Ad(X T_i)
            robot = (
                s[6:, 6:]
                if result.setup == "moving"
                else summed_sandwich(adjoints(result.camera_pose @ middles), grams)
            )
            total += float(np.diag(robot) @ d)
        return total, None
    if grams is None:
        gram, ad_base, ad_x, xa, base = _perturbation_grams(result, points, counts, middles)
    else:
        x, z = (result.poses[name] for name in result.unknown_names)
        xa = x @ middles
        base = xa @ z
        gram, ad_base, ad_x = grams, adjoints(base), adjoints(x[None])[0]
    g_sum = gram.sum(axis=0)
    camera = ad_x.T @ g_sum @ ad_x  # sum_i Ad(X)^T G_i Ad(X)
    s = np.empty((12, 12))  # sum_i A_i^T G_i A_i, A_i = [Ad(C_i), Ad(X)] (plate pose, camera pose)
    s[:6, :6] = summed_sandwich(ad_base, gram)
    s[:6, 6:] = (ad_base.transpose(0, 2, 1) @ gram).sum(axis=0) @ ad_x
    s[6:, :6] = s[:6, 6:].T
    s[6:, 6:] = camera
    total = 2 * int(counts.sum()) * pixel_var + float((result.covariance.tangent * s).sum())
    if d.any():  # the robot error's map: -Ad(X) (moving camera), Ad(X T_i) (stationary)
        robot = camera if result.setup == "moving" else summed_sandwich(adjoints(xa), gram)
        total += float(np.diag(robot) @ d)
    return total, base


def _perturbation_grams(result, points: np.ndarray, counts: np.ndarray, middles: np.ndarray):
    """Per image, the Gram matrix (M, 6, 6) of its marks' rows ``d pixel / d xi`` for a camera-frame perturbation
    ``xi`` of its plate pose ``C_i = X A_i Z`` (padding rows left out; ``middles`` the A_i), and what maps the
    variables to ``xi`` (as :func:`_mark_jacobians`' columns): ``Ad(C_i)`` (M, 6, 6) for the plate pose,
    ``Ad(X)`` (6, 6) for the camera pose, ``X A_i`` (M, 4, 4), whose adjoint maps a stationary camera's robot
    error, and the chain poses ``C_i`` (M, 4, 4)."""
    x_name, z_name = result.unknown_names
    x, z = result.poses[x_name], result.poses[z_name]
    m, n = points.shape[:2]
    xa = x @ middles
    base = xa @ z
    planes = (base[:, :3, :3] @ points.transpose(0, 2, 1) + base[:, :3, 3:]).transpose(1, 0, 2).reshape(3, -1)
    _, jp, _ = result.camera.project_planes(planes[0], planes[1], planes[2], True)
    rows = left_perturbation_rows(*planes, jp).reshape(2, 6, m, n)
    if not (counts == n).all():
        rows = rows * (np.arange(n)[None, :] < counts[:, None])
    rows = np.ascontiguousarray(rows.transpose(2, 1, 0, 3)).reshape(m, 6, 2 * n)
    gram = rows @ rows.transpose(0, 2, 1)
    return gram, adjoints(base), adjoints(x[None])[0], xa, base


def _expected_from_jacobians(result, points, counts, base_H_tool) -> list[float]:
    """:func:`_expected_mark_errors` from the marks' Jacobians (:func:`_mark_jacobians`): with refined camera
    parameters."""
    j_theta, j_eps = _mark_jacobians(result, points, base_H_tool)
    if not (counts == points.shape[1]).all():
        rows = (np.arange(2 * points.shape[1])[None, :] < 2 * counts[:, None])[:, :, None]
        j_theta, j_eps = np.where(rows, j_theta, 0.0), np.where(rows, j_eps, 0.0)
    pixel_var, d = _budget_terms(result)
    total = 2 * counts * pixel_var
    total = total + np.einsum("mri,mri->m", j_theta @ result.covariance.tangent, j_theta)
    total = total + np.einsum("mri,i,mri->m", j_eps, d, j_eps)
    return [math.sqrt(max(float(t), 0.0) / c) for t, c in zip(total, counts)]


def expected_pose_error(result, base_H_tool: np.ndarray) -> tuple[float, float]:
    """(rotation deg, translation length unit): the RMS angle and distance the calibration expects between a new
    pose observation at robot pose ``base_H_tool`` (4, 4) and its chain ``X A Z``.

    With pose observations the per-image error is their sigmas (``result.pose_sigmas``, per component).
    """
    x, z = (result.poses[n] for n in result.unknown_names)
    anchor_inv = gtsam.Pose3(invert(x @ middle_of(result.setup, base_H_tool) @ z))

    def residual(x, a, z, camera):
        return gtsam.Pose3.Logmap(anchor_inv.compose(gtsam.Pose3(x @ a @ z)))

    j_theta, _ = _chain_jacobians(result, np.zeros((0, 3)), base_H_tool, residual)
    cov = result.covariance.tangent
    rot_sigma, trans_sigma = result.pose_sigmas if result.pose_sigmas is not None else (0.0, 0.0)
    spread = j_theta @ cov @ j_theta.T
    rot = 3 * rot_sigma**2 + float(np.trace(spread[:3, :3]))
    trans = 3 * trans_sigma**2 + float(np.trace(spread[3:, 3:]))
    return math.degrees(math.sqrt(rot)), math.sqrt(trans)


# The variables' order (X's tangent, then Z's) to the covariance's (plate pose Z, then camera pose X).
_PLATE_FIRST = np.r_[6:12, 0:6]


def base_point_error(result, distance: float) -> float:
    """The 1-sigma RMS 3-D error (length unit) of the camera-frame point ``(0, 0, distance)`` mapped into the base.

    Moving camera: ``base_H_tool inv(cam_H_tool) p`` at a new robot pose, so the per-image error of the budget
    (as a robot-pose error) adds to the camera pose's uncertainty; stationary: ``inv(cam_H_base) p``. The error's
    norm does not depend on the robot pose: it is computed in the tool (moving) or base (stationary) frame.
    """
    return _base_point_error(result, distance, _budget_terms(result)[1])


def _base_point_error(result, distance: float, d: np.ndarray) -> float:
    """:func:`base_point_error` with the per-image error's variances ``d`` (6,) of :func:`_budget_terms`.

    Only the trace of the point's 3 x 3 covariance is needed, and each row of its Jacobians has three entries that
    are not zero: the trace is summed from those in Python floats (27 products; numpy's calls on 3 x 6 arrays
    cost more than the arithmetic)."""
    x = result.poses[result.unknown_names[0]]
    (r00, r01, r02, t0), (r10, r11, r12, t1), (r20, r21, r22, t2) = x[:3].tolist()
    u0, u1, u2 = -t0, -t1, float(distance) - t2
    # q = inv(X) (0, 0, distance) = R^T ((0, 0, distance) - t), in the tool (moving) or base (stationary) frame
    q0 = r00 * u0 + r10 * u1 + r20 * u2
    q1 = r01 * u0 + r11 * u1 + r21 * u2
    q2 = r02 * u0 + r12 * u1 + r22 * u2
    c = result.covariance.tangent[6:12, 6:12].tolist()
    # X right-perturbed: inv(X Exp(xi)) p = Exp(-xi) inv(X) p = q + [q]x w - v: the rows of J = [[q]x, -I] by
    # their entries that are not zero, (column, value); the trace of J C J^T is the sum over each row's pairs.
    rows = (((1, -q2), (2, q1), (3, -1.0)), ((0, q2), (2, -q0), (4, -1.0)), ((0, -q1), (1, q0), (5, -1.0)))
    trace = 0.0
    for row in rows:
        for j, a in row:
            cj = c[j]
            for k, b in row:
                trace += a * cj[k] * b
    if result.setup == "moving" and d.any():  # T Exp(eps) q = T (q + w x q + v): J_eps = [-[q]x, I], C_eps = diag(d)
        dd = d.tolist()
        for row in rows:
            for j, a in row[:2]:
                trace += dd[j] * a * a
        trace += dd[3] + dd[4] + dd[5]
    return math.sqrt(max(trace, 0.0))


#: A new image's expected error is averaged over up to this many of the calibration's images, evenly spaced.
PREDICTED_IMAGES = 30


def image_set_predictions(problem, result, grams: np.ndarray | None = None, padded: tuple | None = None,
                          information: np.ndarray | None = None) -> dict:  # fmt: skip
    """What ``result`` predicts for a new image like ``problem``'s (the problem it was computed from), as the
    fields of :class:`graphcal.budget.ErrorBudget`: ``new_image_rms`` (px, pooled over the marks of up to
    :data:`PREDICTED_IMAGES` images), ``base_point_error`` (length unit) at ``plate_distance`` (the median
    distance of the plate's centre from the camera, length unit).

    ``grams``: (M, 6, 6) per image of ``problem.mark_images``, the Gram matrix of its marks' rows ``d pixel /
    d xi`` (pixels; ``xi`` a camera-frame perturbation of its plate pose at ``result``'s poses), when the caller
    has them (the budget's information matrices times the squared pixel sigma, every mark of weight one):
    then they are not formed again. ``padded``: the plate points of ``problem.mark_images`` padded as
    :func:`_padded` pads them and their counts ((M, N, 3), (M,)), when the caller has them (the marks' batch).
    ``information``: with ``grams``, (12, 12) the sum of ``problem.mark_images``' ``J_i' J_i`` over the variables
    (X's right-perturbation tangent, then Z's; pixels: the solve's whitened information times the squared pixel
    sigma), when both unknowns are free Pose3 variables: used where every image is predicted (at most
    :data:`PREDICTED_IMAGES`)."""
    mark_images = problem.mark_images
    every = len(mark_images) <= PREDICTED_IMAGES
    if every and padded is not None and len(mark_images) == problem.num_images:
        # (every image of the problem and of the batch: their arrays as they are, the padding the batch's)
        points, counts = padded
        middles, robot, chosen_grams = problem.chain_middles, problem.base_H_tool, grams
    else:
        marked = np.array(mark_images)
        positions = np.arange(len(marked))
        if not every:
            positions = np.unique(np.linspace(0, len(marked) - 1, PREDICTED_IMAGES).astype(int))
        chosen = marked[positions]
        if padded is None:
            points, counts = _padded([problem.observations[i].points_cal for i in chosen])
        elif every:  # (every image of the batch: its arrays as they are, the padding its longest list's)
            points, counts = padded[0], padded[1]
        else:  # (the chosen images' points, without the padding the others' longest lists add)
            counts = padded[1][positions]
            points = padded[0][positions, : int(counts.max())]
        middles, robot = problem.chain_middles[chosen], problem.base_H_tool[chosen]
        chosen_grams = grams if grams is None or every else grams[positions]
    terms = _budget_terms(result)
    whole = information if grams is not None and every else None  # (the sum over every image)
    square_sum, chain = _expected_square_sum(result, points, counts, middles, robot, chosen_grams, terms, whole)
    if chain is None:
        chain = result.camera_pose @ middles @ result.plate_pose
    # (The sums over each image's points as an einsum: the reduction over the middle axis of an (M, N, 3) array
    # costs numpy's add.reduce a pass per point; the einsum adds them in the same order.)
    if (counts == points.shape[1]).all():
        centres = np.einsum("mnk->mk", points) / counts[:, None]
    else:
        real = (np.arange(points.shape[1])[None, :] < counts[:, None])[:, :, None]
        centres = np.einsum("mnk->mk", np.where(real, points, 0.0)) / counts[:, None]
    offsets = np.einsum("mij,mj->mi", chain[:, :3, :3], centres) + chain[:, :3, 3]
    distances = np.sqrt(np.add.reduce(offsets * offsets, axis=1))  # (np.linalg.norm's steps along an axis)
    distance = _median(distances)
    total = int(np.add.reduce(counts))
    return {
        "new_image_rms": math.sqrt(max(square_sum, 0.0) / total),
        "base_point_error": _base_point_error(result, distance, terms[1]),
        "plate_distance": distance,
    }


def _median(values: np.ndarray) -> float:
    """``np.median`` of a small 1-D array (the same value: the middle one, or the mean of the two middle ones),
    from a sort (np.median's general reduction costs more than the sort of a few dozen values)."""
    ordered = np.sort(values)
    k = len(ordered)
    if k == 0 or math.isnan(ordered[-1]):
        return math.nan
    return float(ordered[k // 2]) if k % 2 else float((ordered[k // 2 - 1] + ordered[k // 2]) / 2.0)
