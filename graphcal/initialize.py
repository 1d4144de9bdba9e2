"""Start values: closed form from per-image plate poses, or the seed's recipe from one known pose and one image.

Closed form: each image's plate pose ``cam_H_cal_i`` comes from PnP on the marks' lines of sight (any
perspective camera model: the marks are undistorted by the model, then PnP runs on ideal coordinates, all images
of a planar target at once by :mod:`graphcal.planar_pnp`, any other image by OpenCV);
then ``cam_H_cal_i = X A_i Z`` is an AX = ZB problem, solved by Shah's method (that of OpenCV's
``calibrateRobotWorldHandEye`` SHAH, here in numpy):
linear in the number of images and well inside LM's convergence basin (reference/gtsam-notes.md, 3b).

A telecentric camera has no perspective PnP: give it start poses.
"""

from __future__ import annotations

import math
import statistics
import weakref

import cv2
import numpy as np

from graphcal import _linalg
from graphcal.cameras import CameraModel
from graphcal.errors import DegenerateMotionError, GraphcalError, InputError
from graphcal.planar_pnp import planar_poses
from graphcal.pose import as_transform, invert, project_to_rotation
from graphcal.problem import HandEyeProblem, Observation

__all__ = [
    "plate_poses_from_marks",
    "plate_pose_of",
    "plate_pose_reader",
    "plate_pose_stack_reader",
    "plate_poses",
    "closed_form_start",
    "complete_start",
    "cube_rotations",
    "project_to_rotation",
]

_EYE3 = np.eye(3)
_EYE4 = np.eye(4)
_MINUS_EYE3 = -np.eye(3)
_EYE4.flags.writeable = _MINUS_EYE3.flags.writeable = False  # (copied where a start is written)
_FIVE_DEGREES = float(np.radians(5.0))

# PnP runs on ideal image coordinates scaled by this virtual focal length, for OpenCV's pixel-scale tolerances.
_VIRTUAL_FOCAL = 1000.0


def plate_poses_from_marks(camera: CameraModel, points_cal, pixels) -> np.ndarray:
    """Plate pose in the camera frame for each image, by PnP.

    The images of a planar target (all points in one plane ``z = const`` of the plate frame, at least
    :data:`graphcal.planar_pnp.MIN_POINTS` marks) are solved together (:func:`graphcal.planar_pnp.planar_poses`:
    IPPE's pose, refined to the minimum of the squared distances in ideal image coordinates); the others, and any
    image that batch cannot serve, by OpenCV's ``solvePnP`` (IPPE or iterative) and ``solvePnPRefineLM``.

    Parameters
    ----------
    camera : CameraModel
        A perspective camera model.
    points_cal : sequence of (N_i, 3) float
        Plate points, plate frame.
    pixels : sequence of (N_i, 2) float
        Marks, pixels (x = column, y = row).

    Returns
    -------
    (M, 4, 4) float
        ``cam_H_cal`` per image, in the plate points' length unit.

    Raises
    ------
    InputError
        A telecentric camera; an image for which no PnP finds a pose (``observations[i]``); a mark without a line
        of sight (:class:`graphcal.errors.ProjectionError`).
    """
    if camera.is_telecentric:
        raise InputError("start", "a telecentric camera needs start poses: perspective PnP is undefined for it")
    points = [np.asarray(p, dtype=float) for p in points_cal]
    if not points:
        return np.empty((0, 4, 4))
    ideal = _ideal_coordinates(camera, pixels)
    usable = [i for i, uv in enumerate(ideal) if uv is not None]
    poses = np.empty((len(points), 4, 4))
    served = np.zeros(len(points), dtype=bool)
    if usable:
        found, ok = planar_poses([points[i] for i in usable], [ideal[i] for i in usable])
        poses[usable] = found
        served[usable] = ok
    for i in np.flatnonzero(~served).tolist():
        poses[i] = _opencv_pose(camera, points[i], pixels[i], i)
    return poses


def _ideal_coordinates(camera: CameraModel, pixels) -> list:
    """Per image, its marks' ideal image coordinates ``x / z, y / z`` of their lines of sight ((N_i, 2)), or None
    where some mark has none (that image goes to OpenCV's path, which raises the camera's error): the lines of
    sight of all images in one call."""
    arrays = [np.asarray(p, dtype=float) for p in pixels]
    try:
        _, directions = camera.line_of_sight(np.concatenate(arrays) if len(arrays) > 1 else arrays[0])
    except GraphcalError:
        parts: list[np.ndarray | None] = []
        for a in arrays:
            try:
                parts.append(camera.line_of_sight(a)[1])
            except GraphcalError:
                parts.append(None)
        return [None if d is None else d[:, :2] / d[:, 2:3] for d in parts]
    # (x / z and y / z as 1-D divisions of the directions' columns: a broadcast division of the (K, 2) block by the
    # (K, 1) column runs numpy's inner loop once per row, three times as long here; the same quotients)
    ideal = np.empty((len(directions), 2))
    columns = directions.T
    np.divide(columns[0], columns[2], out=ideal[:, 0])
    np.divide(columns[1], columns[2], out=ideal[:, 1])
    if len({len(a) for a in arrays}) == 1:  # (as a rule: every image as many marks, one reshape for the split)
        return list(ideal.reshape(len(arrays), len(arrays[0]), 2))
    return np.split(ideal, np.cumsum([len(a) for a in arrays])[:-1])


def _collinear(points: np.ndarray) -> bool:
    """Whether the (N, 3) plate points lie on one line (or one point): the second singular value of the centred
    points below 1e-9 of the first."""
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return bool(len(spread) < 2 or spread[1] <= 1e-9 * spread[0])


def _opencv_pose(camera: CameraModel, points: np.ndarray, pixels, i: int) -> np.ndarray:
    """(4, 4) plate pose of one image by OpenCV: ``solvePnP`` (IPPE for a planar target, else iterative) and
    ``solvePnPRefineLM`` on ideal coordinates scaled by a virtual focal length."""
    _, directions = camera.line_of_sight(np.asarray(pixels, dtype=float))
    ideal = _VIRTUAL_FOCAL * directions[:, :2] / directions[:, 2:3]
    obj = np.ascontiguousarray(points, dtype=np.float64)
    img = np.ascontiguousarray(ideal, dtype=np.float64)
    if _collinear(obj):  # (OpenCV returns some pose for 6 or more: wrong, and later blamed on the robot pose)
        raise InputError(f"observations[{i}]", f"this image's {len(obj)} marks lie on one line of the plate: they "
                         "determine no plate pose (a pose needs marks off one line)")  # fmt: skip
    depth = obj[:, 2]
    planar = depth.max() - depth.min() < 1e-12 * max(1.0, float(obj.max() - obj.min()))
    flags = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_ITERATIVE
    try:
        ok, rvec, tvec = cv2.solvePnP(obj, img, _VIRTUAL_K, None, flags=flags)
        # IPPE can report success with a NaN pose (a plate turned about one camera axis): fall back.
        if not ok or not _finite_pose(rvec, tvec):
            ok, rvec, tvec = cv2.solvePnP(obj, img, _VIRTUAL_K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    except cv2.error:  # (the iterative PnP refuses fewer than 6 marks where IPPE found none: marks in a line)
        ok = False
    if not ok or not _finite_pose(rvec, tvec):
        raise InputError(f"observations[{i}]", f"PnP found no plate pose for this image's {len(obj)} marks")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, _VIRTUAL_K, None, rvec, tvec)
    h = np.eye(4)
    h[:3, :3] = cv2.Rodrigues(rvec)[0]
    h[:3, 3] = tvec.ravel()
    return h


# PnP's camera matrix for those ideal coordinates (read-only: OpenCV only reads it).
_VIRTUAL_K = np.diag([_VIRTUAL_FOCAL, _VIRTUAL_FOCAL, 1.0])
_VIRTUAL_K.flags.writeable = False


def _finite_pose(rvec: np.ndarray, tvec: np.ndarray) -> bool:
    """Whether PnP's rotation and translation vectors (3 values each) are all finite."""
    return all(map(math.isfinite, rvec.ravel().tolist() + tvec.ravel().tolist()))


# The PnP pose of each Observation, computed once: {id(observation): (camera, its parameters, pose, a weak reference
# to the observation)}. The start values, the gross-mark screen, the quality outputs, the input check, the chain test
# and the cross-check's refits all ask for the same poses (issue 17). An entry holds its camera, so that ``is`` cannot
# match a new camera at a reused address, and goes when its observation does (the reference's callback: a plain weak
# reference, cheaper than weakref.finalize); an observation's arrays are read-only.
_PNP_POSES: dict[int, tuple[CameraModel, object, np.ndarray, weakref.ref]] = {}


def _camera_state(camera: CameraModel) -> object:
    """What a cached pose depends on besides the camera's identity: its parameters (a camera changed in place)."""
    try:
        return camera.parameters()
    except GraphcalError:  # a camera model that does not list its parameters: its identity alone
        return None


def plate_pose_of(camera: CameraModel, observation: Observation) -> np.ndarray:
    """(4, 4) plate pose ``cam_H_cal`` of one image's marks by PnP (:func:`plate_poses_from_marks`), computed once
    per observation and camera; a fresh array each call, bit for bit the first computation.

    Parameters
    ----------
    camera : CameraModel
        A perspective camera model.
    observation : Observation
        The image's marks (plate points in the plate frame, pixels).

    Raises
    ------
    InputError
        As :func:`plate_poses_from_marks` (telecentric camera, no PnP solution); a failure is not cached.
    """
    return _plate_pose(camera, _camera_state(camera), observation)


def plate_pose_reader(camera: CameraModel, observations=()):
    """:func:`plate_pose_of` of ``camera`` as a function of the observation, the camera's parameters read once (for
    the images of one camera, one after the other: the camera does not change between them). The poses of
    ``observations`` (mark observations) not yet computed are computed first, all in one batch
    (:func:`plate_poses_from_marks`)."""
    state = _camera_state(camera)
    if observations and not camera.is_telecentric:
        _compute_missing(camera, state, observations)
    return lambda observation: _plate_pose(camera, state, observation)


def _compute_missing(camera: CameraModel, state: object, observations) -> None:
    """Cache the poses of the ``observations`` not cached for ``camera`` yet, in one batch; an image the batch
    cannot serve is left for :func:`_plate_pose` (which raises its error when asked)."""
    missing, seen = [], set()
    for obs in observations:
        cached = _PNP_POSES.get(id(obs))
        if (cached is None or cached[0] is not camera or cached[1] != state) and id(obs) not in seen:
            seen.add(id(obs))
            missing.append(obs)
    if len(missing) < 2:  # (one image: as it is asked)
        return
    points = [np.asarray(o.points_cal, dtype=float) for o in missing]
    ideal = _ideal_coordinates(camera, [o.pixels for o in missing])
    usable = [i for i, uv in enumerate(ideal) if uv is not None]
    if not usable:
        return
    found, ok = planar_poses([points[i] for i in usable], [ideal[i] for i in usable])
    found.flags.writeable = False  # (planar_poses' own array: each entry a read-only view of it, no copies)
    for k, (i, served) in enumerate(zip(usable, ok.tolist())):
        if served:
            _keep(missing[i], camera, state, found[k])


def _plate_pose(camera: CameraModel, state: object, observation: Observation) -> np.ndarray:
    return _cached_pose(camera, state, observation).copy()


def _cached_pose(camera: CameraModel, state: object, observation: Observation) -> np.ndarray:
    """The cache's own (read-only) pose of ``observation`` for ``camera`` in ``state``, computed first if missing
    (for callers that copy it anyway: a stack of poses)."""
    cached = _PNP_POSES.get(id(observation))
    if cached is not None and cached[0] is camera and cached[1] == state:
        return cached[2]
    pose = plate_poses_from_marks(camera, [observation.points_cal], [observation.pixels])[0]
    return _store(observation, camera, state, pose)


def plate_pose_stack_reader(camera: CameraModel, observations: list):
    """``k -> (4, 4)`` plate pose of ``observations[k]`` (mark observations), those not computed yet in one batch
    first (:func:`plate_pose_reader`): the cache's own read-only array, not a copy (for a caller that stacks the
    poses into an array of its own: the gross-mark screen). Raises as :func:`plate_pose_of`."""
    state = _camera_state(camera)
    if observations and not camera.is_telecentric:
        _compute_missing(camera, state, observations)
    return lambda k: _cached_pose(camera, state, observations[k])


def _store(observation: Observation, camera: CameraModel, state: object, pose: np.ndarray) -> np.ndarray:
    """Keep ``pose`` (read-only) as ``observation``'s for ``camera`` in the state ``state``; it goes when the
    observation does."""
    pose = np.array(pose)
    pose.flags.writeable = False
    return _keep(observation, camera, state, pose)


def _keep(observation: Observation, camera: CameraModel, state: object, pose: np.ndarray) -> np.ndarray:
    """:func:`_store` of a read-only ``pose`` as it is."""
    key = id(observation)
    cached = _PNP_POSES.get(key)
    # (The entry's reference calls back when the observation goes, before its address can be reused.)
    ref = weakref.ref(observation, lambda _, key=key: _PNP_POSES.pop(key, None)) if cached is None else cached[3]
    _PNP_POSES[key] = (camera, state, pose, ref)
    return pose


def plate_poses(problem: HandEyeProblem, images=None) -> np.ndarray:
    """(K, 4, 4) plate pose ``cam_H_cal`` of each image listed (default all): PnP of its marks (once per
    observation, :func:`plate_pose_of`; those not computed yet in one batch), or as measured."""
    idx = range(problem.num_images) if images is None else images
    obs = [problem.observations[i] for i in idx]
    cached = _all_cached(problem.camera, obs)
    if cached is not None:  # (the usual case after the screen: the same values, stacked once)
        return np.array(cached)
    marks = [o for o in obs if isinstance(o, Observation)]
    camera = problem.camera
    if marks:  # (all marks' poses in one batch)
        state = _camera_state(camera)
        if not camera.is_telecentric:
            _compute_missing(camera, state, marks)
    out = []
    for i, o in zip(idx, obs):
        if isinstance(o, Observation):
            cached = _PNP_POSES.get(id(o))  # (the cache's arrays as they are: the stack below is the copy)
            if cached is not None and cached[0] is camera and cached[1] == state:
                out.append(cached[2])
                continue
            try:
                out.append(_cached_pose(camera, state, o))
            except InputError as exc:  # (a single image's PnP names it observations[0]: the problem's index)
                if exc.parameter != "observations[0]":
                    raise
                raise InputError(f"observations[{i}]", exc.problem) from None
        else:
            out.append(np.array(o.cam_H_cal))
    return np.array(out)


def _all_cached(camera: CameraModel | None, observations) -> list | None:
    """The plate poses of ``observations`` as :func:`plate_poses` would stack them, where every mark observation's is
    cached for ``camera`` in its current state (the cached arrays themselves, read-only; a pose observation's
    measured pose); else None."""
    if camera is None:
        return None
    state = _camera_state(camera)
    out = []
    for o in observations:
        if isinstance(o, Observation):
            entry = _PNP_POSES.get(id(o))
            if entry is None or entry[0] is not camera or entry[1] != state:
                return None
            out.append(entry[2])
        else:
            out.append(o.cam_H_cal)
    return out


def closed_form_start(middles: np.ndarray, cam_H_cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X and Z of ``cam_H_cal_i = X A_i Z`` in closed form (Shah's method, as OpenCV's calibrateRobotWorldHandEye
    SHAH; :func:`_kronecker_start`), or by fitting the pose chain where that does not reproduce the plate poses.

    Parameters
    ----------
    middles : (M, 4, 4) float
        The chain constants ``A_i`` (moving camera: tool_H_base; stationary: base_H_tool).
    cam_H_cal : (M, 4, 4) float
        Plate poses in the camera frame.

    Returns
    -------
    (X, Z) : two (4, 4) float
        The camera's and the plate's pose (moving: cam_H_tool, base_H_cal; stationary: cam_H_base, tool_H_cal).
    """
    if len(middles) < 3:
        raise InputError("observations", f"the closed-form start needs at least 3 images, got {len(middles)}")
    try:
        x, z = _kronecker_start(np.asarray(middles, dtype=float), np.asarray(cam_H_cal, dtype=float))
        if _chain_fits(middles, cam_H_cal, x, z):
            return x, z
    except np.linalg.LinAlgError:
        pass
    # SHAH solves the rotations from rotations alone: with single-axis motion (SCARA) they are ambiguous there
    # and only the translations pin them down. Fit the whole pose chain instead, from several starts.
    return _pose_chain_fit(middles, cam_H_cal)


def _kronecker_start(middles: np.ndarray, cam_H_cal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X and Z of ``C_i = X A_i Z`` by Shah's method (the one of OpenCV's ``calibrateRobotWorldHandEye`` SHAH), in
    numpy: the rotations from the sum of Kronecker products, the translations by linear least squares.

    ``R_C = R_X R_A R_Z`` gives ``vec(R_X) = (R_A kron R_C) vec(R_Z^T)`` (vec stacking columns) for every image, so
    ``vec(R_X)`` and ``vec(R_Z^T)`` are the leading singular vectors of ``T = sum_i R_A_i kron R_C_i`` (singular
    value M without noise), each scaled to a unit determinant and projected onto the rotations; then
    ``C_i Z^-1 = X A_i`` is linear in the translations of X and Z^-1.
    """
    r_a, r_c = middles[:, :3, :3], cam_H_cal[:, :3, :3]
    # sum_i (R_A kron R_C)[3 i + k, 3 j + l] = sum_i R_A[i, j] R_C[k, l]: one (9, M) x (M, 9) product, reordered
    m = len(middles)
    t = (r_a.reshape(m, 9).T @ r_c.reshape(m, 9)).reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)
    u, _, vt = _linalg.svd(t)  # (numpy.linalg's LAPACK calls without their wrappers: the same bits)
    r_x = u[:, 0].reshape(3, 3, order="F")
    w = vt[0].reshape(3, 3, order="F")
    # The singular vectors' common sign and scale: each a rotation up to a factor, det(factor R) = factor^3
    r_x = _nearest_rotation(r_x / np.cbrt(_linalg.det(r_x)))
    r_z = _nearest_rotation(w / np.cbrt(_linalg.det(w))).T
    # Translations as Shah (and OpenCV) solve them, from C_i Z^-1 = X A_i: R_C_i s - t_X = R_X t_A_i - t_C_i with s
    # the translation of Z^-1, by linear least squares over all images
    a = np.empty((m, 3, 6))
    a[:, :, :3] = r_c
    a[:, :, 3:] = _MINUS_EYE3
    b = middles[:, :3, 3] @ r_x.T - cam_H_cal[:, :3, 3]
    solution = _linalg.lstsq(a.reshape(3 * m, 6), b.reshape(3 * m))
    x, z_inv = _EYE4.copy(), _EYE4.copy()
    x[:3, :3], x[:3, 3] = r_x, solution[3:]
    z_inv[:3, :3], z_inv[:3, 3] = r_z.T, solution[:3]
    r = z_inv[:3, :3]
    if float(np.abs(r.T @ r - _EYE3).max()) > 1e-13:
        return x, invert(z_inv)  # (re-orthonormalised first)
    # invert's arithmetic without its checks (a rotation from project_to_rotation passes them)
    z = _EYE4.copy()
    z[:3, :3] = r.T
    z[:3, 3] = -r.T @ z_inv[:3, 3]
    return x, z


def _nearest_rotation(m: np.ndarray) -> np.ndarray:
    """:func:`project_to_rotation` of a float64 (3, 3) matrix (the closed form's singular vectors, scaled), its
    arithmetic without its checks and numpy.linalg's wrappers: ``U V^T`` when ``det(U V^T) > 0`` (``U diag(1, 1, 1)
    V^T``'s products, the ones by 1 and 0 exact), else the general product; a matrix with a NaN or inf entry goes to
    project_to_rotation itself (its error)."""
    if not np.isfinite(m).all():
        return project_to_rotation(m)
    u, _, vt = _linalg.svd(m)
    d = np.sign(_linalg.det(u @ vt))
    return u @ vt if d == 1.0 else u @ np.diag([1.0, 1.0, d]) @ vt


def _chain_residuals(middles, cam_H_cal, x, z) -> tuple[np.ndarray, np.ndarray]:
    """Per image, rotation angle (rad) and translation distance between X A_i Z and the measured plate pose."""
    chain = x @ middles @ z
    rel = np.einsum("mji,mjk->mik", cam_H_cal[:, :3, :3], chain[:, :3, :3])
    # (np.clip's and np.linalg.norm's arithmetic, without their wrappers)
    cos = np.minimum(np.maximum((rel.trace(axis1=1, axis2=2) - 1.0) / 2.0, -1.0), 1.0)
    d = chain[:, :3, 3] - cam_H_cal[:, :3, 3]
    return np.arccos(cos), np.sqrt((d * d).sum(axis=1))


def _median(values: np.ndarray) -> float:
    """np.median of a few values (NaN if one is), from the list: the two middle values' mean as np.median's."""
    listed = values.tolist()
    return math.nan if any(map(math.isnan, listed)) else float(statistics.median(listed))


def _chain_fits(middles, cam_H_cal, x, z) -> bool:
    """A start is usable when the chain reproduces the plate poses to a few degrees and a few % of their depth."""
    if not (np.isfinite(x).all() and np.isfinite(z).all()):
        return False
    rot, trans = _chain_residuals(middles, cam_H_cal, x, z)
    t = cam_H_cal[:, :3, 3]
    depth = _median(np.sqrt((t * t).sum(axis=1)))
    return _median(rot) < _FIVE_DEGREES and _median(trans) < 0.05 * depth


def cube_rotations() -> list[np.ndarray]:
    """The 24 rotations of the cube: start orientations spread evenly over SO(3)."""
    out = []
    for perm in ([0, 1, 2], [1, 2, 0], [2, 0, 1], [1, 0, 2], [0, 2, 1], [2, 1, 0]):
        for signs in (
            [1, 1, 1],
            [1, -1, -1],
            [-1, 1, -1],
            [-1, -1, 1],
            [-1, -1, -1],
            [-1, 1, 1],
            [1, -1, 1],
            [1, 1, -1],
        ):
            r = np.eye(3)[perm] * np.array(signs)[:, None]
            if np.linalg.det(r) > 0:
                out.append(r)
    return out


def _pose_chain_fit(middles, cam_H_cal) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares fit of X, Z to ``cam_H_cal_i = X A_i Z`` over rotation and translation residuals."""
    from scipy.optimize import least_squares

    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1)))

    def compose(params, x0, z0):
        x, z = x0.copy(), z0.copy()
        x[:3, :3] = x0[:3, :3] @ cv2.Rodrigues(params[0:3])[0]
        x[:3, 3] = x0[:3, 3] + params[3:6]
        z[:3, :3] = z0[:3, :3] @ cv2.Rodrigues(params[6:9])[0]
        z[:3, 3] = z0[:3, 3] + params[9:12]
        return x, z

    def residuals(params, x0, z0):
        x, z = compose(params, x0, z0)
        chain = x @ middles @ z
        rel = np.einsum("mji,mjk->mik", cam_H_cal[:, :3, :3], chain[:, :3, :3])
        rot = np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], 1)
        # A weak pull of the translations towards the start keeps an unobservable direction (single-axis motion)
        # from drifting: it picks the smallest translations among the equally good ones.
        damping = 1e-3 * np.r_[params[3:6], params[9:12]] / depth
        return np.concatenate([rot.ravel() / 2.0, ((chain[:, :3, 3] - cam_H_cal[:, :3, 3]) / depth).ravel(), damping])

    best = None
    for rot in cube_rotations():
        x0 = np.eye(4)
        x0[:3, :3] = rot
        # Given X's rotation, Z's rotation is the chordal mean of inv(R_A_i) inv(R_X) R_C_i.
        z0 = np.eye(4)
        z0[:3, :3] = project_to_rotation(np.einsum("mji,jk,mkl->il", middles[:, :3, :3], rot.T, cam_H_cal[:, :3, :3]))
        fit = least_squares(residuals, np.zeros(12), args=(x0, z0), method="trf", x_scale="jac")
        if best is None or fit.cost < best[0]:
            best = (fit.cost, compose(fit.x, x0, z0))
    x, z = best[1]
    if not _chain_fits(middles, cam_H_cal, x, z):
        raise DegenerateMotionError(
            "no start values reproduce the per-image plate poses: check that the robot poses belong to the images "
            "and are base_H_tool (the tool in the base frame)"
        )
    return x, z


def complete_start(
    problem: HandEyeProblem,
    *,
    camera_pose=None,
    plate_pose=None,
    image: int = 0,
    cam_H_cal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The seed's recipe: compute one unknown from the other and one image's plate pose.

    Give exactly one of ``camera_pose`` (moving: cam_H_tool; stationary: cam_H_base) and ``plate_pose``
    (moving: base_H_cal; stationary: tool_H_cal), as (4, 4) or gtsam.Pose3 in metres. With
    ``cam_H_cal_k = X A_k Z`` for the chosen image ``k``:

        Z = inv(X A_k) cam_H_cal_k        (moving camera: base_H_cal = base_H_tool_k tool_H_cam cam_H_cal_k)
        X = cam_H_cal_k inv(A_k Z)        (stationary camera: cam_H_base = cam_H_cal_k cal_H_tool tool_H_base_k)

    Parameters
    ----------
    problem : HandEyeProblem
    camera_pose, plate_pose : (4, 4) float, one of them
    image : int
        Which image's plate pose to use.
    cam_H_cal : (4, 4) float, optional
        That image's plate pose; by default from PnP on its marks (or its PoseObservation).

    Returns
    -------
    (X, Z) : two (4, 4) float
    """
    if (camera_pose is None) == (plate_pose is None):
        raise InputError("camera_pose / plate_pose", "give exactly one of them")
    if not 0 <= image < problem.num_images:
        raise InputError("image", f"must be in 0..{problem.num_images - 1}, got {image}")
    if cam_H_cal is None:
        cam_H_cal = plate_poses(problem, [image])[0]
    else:
        cam_H_cal = as_transform(cam_H_cal, "cam_H_cal")
    middle = problem.chain_middles[image]
    if camera_pose is not None:
        x = as_transform(camera_pose, "camera_pose")
        return x, invert(x @ middle) @ cam_H_cal
    z = as_transform(plate_pose, "plate_pose")
    return cam_H_cal @ invert(middle @ z), z
