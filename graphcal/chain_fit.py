"""The pose chain ``cam_H_cal_i = X A_i Z`` fitted to per-image plate poses, and how well it closes.

The measure :mod:`graphcal.mistakes` compares readings of the data by. Rotations come from OpenCV's SHAH closed form
(AX = ZB), translations (and, if asked, a scale on the robot's translations) from linear least squares; then
Levenberg-Marquardt (:func:`levenberg_marquardt`, numpy: no scipy.optimize to import) refines all of them on the
rotation residuals (the rotation vector of ``R_C^T R_chain``, rad) and the translation residuals (m), the rotation
weighted by the ratio of the two RMS values (re-weighted between rounds, so that each kind counts by its own size).
Where the closed form fails (single-axis rotations, no rotation), 24 starts spread over SO(3) are tried. A weak pull
of the translations towards zero picks the shortest of equally good solutions where the motion leaves a direction
open.

Frames: ``middles`` (M, 4, 4) are the chain constants A_i (moving camera: tool_H_base, stationary: base_H_tool),
``cam_H_cal`` (M, 4, 4) the plate in the camera frame; metres and radians.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import cv2
import numpy as np

from graphcal.errors import InputError
from graphcal.initialize import cube_rotations
from graphcal.transforms import project_to_rotation

__all__ = [
    "ROTATION_EPS",
    "TRANSLATION_EPS",
    "Closure",
    "fit_chain",
    "fit_as_given",
    "closed_form",
    "levenberg_marquardt",
    "rms",
    "chain_middles",
    "invert_each",
    "rotation_angle_of",
    "rotation_floor",
    "fit_unless_rotations_above",
    "number_words",
]

#: Closures below these (rad, m) count as these: noise-free synthetic data would otherwise give infinite ratios.
ROTATION_EPS = 1e-7
TRANSLATION_EPS = 1e-7
# The weight of the pull of the fitted translations towards zero (per metre, against per-image residuals in metres).
_PULL = 1e-3


@dataclass(frozen=True)
class Closure:
    """How well ``cam_H_cal_i = X A_i Z`` closes under one reading of the data.

    Attributes
    ----------
    rotation, translation : float
        RMS over the images of the rotation angle (rad) and the translation distance (m) between the chain and the
        plate poses, corrected for the parameters fitted.
    image_rotation, image_translation : (K,) float
        Per image of the fit, rad and m.
    x, z : (4, 4) float
        The fitted unknowns (moving: cam_H_tool, base_H_cal; stationary: cam_H_base, tool_H_cal), metres.
    scale : float
        The factor fitted on the robot's translations (1 when not fitted).
    """

    rotation: float
    translation: float
    image_rotation: np.ndarray
    image_translation: np.ndarray
    x: np.ndarray
    z: np.ndarray
    scale: float = 1.0

    def ratios(self, given: Closure) -> tuple[float, float]:
        """How many times better than ``given`` this closes: (rotation, translation)."""
        return (
            (given.rotation + ROTATION_EPS) / (self.rotation + ROTATION_EPS),
            (given.translation + TRANSLATION_EPS) / (self.translation + TRANSLATION_EPS),
        )

    def words(self, lengths: float = 1.0) -> str:
        """``'0.02 deg / 0.3 mm'`` (the translation times ``lengths``)."""
        return f"{number_words(math.degrees(self.rotation))} deg / {number_words(1e3 * self.translation * lengths)} mm"

    def as_dict(self) -> dict:
        return {
            "rotation_deg": math.degrees(self.rotation),
            "translation_mm": 1e3 * self.translation,
            "scale": self.scale,
        }


def fit_as_given(middles, cam_H_cal) -> Closure | None:
    """The as-given fit: the closed form refined; when that does not close, the best of 24 starts as well (a
    mistake must not be named because the closed form missed the as-given minimum)."""
    closure = fit_chain(middles, cam_H_cal)
    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1)))
    if closure is not None and (
        float(np.median(closure.image_rotation)) < math.radians(5.0)
        and float(np.median(closure.image_translation)) < 0.05 * depth
    ):
        return closure
    other = _spread_starts(middles, cam_H_cal, False)
    if closure is None or (other is not None and _size(other, depth) < _size(closure, depth)):
        return other
    return closure


def _spread_starts(middles, cam_H_cal, scale: bool) -> Closure | None:
    """The best fit from 24 start orientations of X spread over SO(3) (the cube's rotations), refined: for motion
    the closed form cannot solve (single-axis rotations, as a SCARA's, or none)."""
    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1)))
    candidates = []
    for rx in cube_rotations():
        # Given X's rotation, Z's is the chordal mean of inv(R_A_i) inv(R_X) R_C_i; translations linear.
        rz = project_to_rotation(np.einsum("mji,jk,mkl->il", middles[:, :3, :3], rx.T, cam_H_cal[:, :3, :3]))
        start = _translations(middles, cam_H_cal, rx, rz, scale)
        if start is not None:
            candidates.append(fit_chain(middles, cam_H_cal, scale=scale, start=start, rounds=1, evaluations=20))
    candidates = [c for c in candidates if c is not None]
    if not candidates:
        return None
    best = min(candidates, key=lambda c: _size(c, depth))
    start = (best.x, best.z, best.scale) if scale else (best.x, best.z)
    return fit_chain(middles, cam_H_cal, scale=scale, start=start) or best


def _size(closure: Closure, depth: float) -> float:
    """A closure in one number (metres): the translation RMS plus the rotation RMS at the plate's distance."""
    return closure.rotation * depth + closure.translation


# A set whose chain closes badly is tested twice in one `graphcal calibrate`: by the command's chain test and by
# calibrate() itself (which names a mistake in the library's words). The fits of the same pairs are kept, keyed by a
# digest of their bytes, so that the second test repeats none of them (a fit is a few small arrays; oldest go first).
_FITS: dict = {}
_FITS_KEPT = 128


def fit_chain(
    middles, cam_H_cal, *, scale: bool = False, start=None, rounds: int = 3, evaluations: int = 60, give_up=None
):
    """The chain fitted to these pairs: the closed form (or ``start``: (X, Z) or (X, Z, s)), then ``rounds`` of
    Levenberg-Marquardt (at most ``evaluations`` each) with the rotation residual weighted by the ratio of the two
    RMS values (re-centred and re-weighted between rounds). Where the closed form fails, the best of spread
    starts; None when nothing can be fitted. The same inputs give the same :class:`Closure` object (kept; its
    arrays are read-only).

    ``give_up``: (rotation rad, translation m) or None: a fit that after its first round closes worse than that,
    by the first round's own measure (the rotation RMS at the plate's distance and the translation RMS, added in
    squares, as that round weighs them), is not refined further (:data:`graphcal.explanations.HOPELESS`: a reading
    that far from closing cannot be named)."""
    middles, cam_H_cal = np.asarray(middles, dtype=float), np.asarray(cam_H_cal, dtype=float)
    digest = hashlib.blake2b(middles.tobytes(), digest_size=16)
    digest.update(cam_H_cal.tobytes())
    for v in start or ():
        digest.update(np.asarray(v, dtype=float).tobytes())
    limits = None if give_up is None else (float(give_up[0]), float(give_up[1]))
    key = (middles.shape, cam_H_cal.shape, digest.digest(), bool(scale), start is None, rounds, evaluations, limits)
    if key in _FITS:
        return _FITS[key]
    closure = _fit_chain(middles, cam_H_cal, scale, start, rounds, evaluations, limits)
    if closure is not None:
        for a in (closure.image_rotation, closure.image_translation, closure.x, closure.z):
            a.setflags(write=False)
    while len(_FITS) >= _FITS_KEPT:
        del _FITS[next(iter(_FITS))]
    _FITS[key] = closure
    return closure


def _fit_chain(middles, cam_H_cal, scale: bool, start, rounds: int, evaluations: int, give_up=None):
    """:func:`fit_chain`, computed."""
    if start is None:
        start = closed_form(middles, cam_H_cal, scale)
        if start is None:
            return _spread_starts(middles, cam_H_cal, scale)
    x, z, s = (*start, 1.0) if len(start) == 2 else start
    if not (s > 0 and math.isfinite(s)):
        s = 1.0
    n_params = 13 if scale else 12
    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1))) or 1.0
    weight = depth  # metres per radian
    m = len(middles)
    pair = _Pairs(middles, cam_H_cal)
    r_a, t_a = pair.r_a, pair.t_a
    r_a_t = np.transpose(r_a, (0, 2, 1))
    # The Jacobian's rows (all rotation residuals, then all translation residuals, then the pull, as residuals()
    # orders them) filled in place; the blocks that do not change between evaluations written once.
    jac = np.zeros((6 * m + 6, n_params))
    jac_rot, jac_trans = jac[: 3 * m].reshape(m, 3, n_params), jac[3 * m : 6 * m].reshape(m, 3, n_params)
    jac_trans[:, :, 3:6] = np.eye(3)
    jac[6 * m : 6 * m + 3, 3:6], jac[6 * m + 3 :, 9:12] = _PULL * np.eye(3), _PULL * np.eye(3)
    jac_weight = [None]  # the weight the rotation rows' constant block was written with

    last: list = [None, None, None]  # the last point unpacked, its base and (X, Z, s): the Jacobian is taken at
    # the point whose residuals were just computed (levenberg_marquardt makes a new array for every point)

    def unpack(p, x0, z0, s0):
        if p is last[0] and x0 is last[1]:
            return last[2]
        x, z = x0.copy(), z0.copy()
        x[:3, :3] = x0[:3, :3] @ _exp(p[0:3])
        x[:3, 3] = x0[:3, 3] + p[3:6]
        z[:3, :3] = z0[:3, :3] @ _exp(p[6:9])
        z[:3, 3] = z0[:3, 3] + p[9:12]
        last[:] = p, x0, (x, z, (s0 * math.exp(min(max(p[12], -30.0), 30.0)) if scale else s0))
        return last[2]

    def residuals(p, *base):
        x, z, s_ = unpack(p, *base)
        rot, trans = pair.residuals(x, z, s_)
        # A weak pull of both translations towards zero picks the shortest among equally good ones where the
        # motion leaves a direction open (single-axis rotations): the flip's reading depends on their lengths.
        return np.concatenate([weight * rot.ravel(), trans.ravel(), _PULL * x[:3, 3], _PULL * z[:3, 3]])

    def jacobian(p, *base):
        # Right perturbations, the SO(3) Jacobians taken as the identity (exact at the start of each round).
        x, z, s_ = unpack(p, *base)
        # (matmul on the stacks: a third of einsum's cost on these 3 x 3 blocks; the fits run ~250 of these)
        r_x = x[:3, :3]
        u = r_a @ z[:3, 3] + s_ * t_a
        if jac_weight[0] != weight:
            jac_rot[:, :, 6:9] = weight * np.eye(3)
            jac_weight[0] = weight
        jac_rot[:, :, 0:3] = weight * (z[:3, :3].T @ r_a_t)  # R_Z^T R_A^T
        jac_trans[:, :, 0:3] = -(r_x @ _hat(u))
        jac_trans[:, :, 9:12] = r_x @ r_a
        if scale:
            jac_trans[:, :, 12] = s_ * (t_a @ r_x.T)
        return jac  # (levenberg_marquardt reads each Jacobian only until it asks for the next)

    # The first round weighs the rotation at the plate's distance: this measure of its closure is what it minimised.
    limit = math.inf if give_up is None else math.hypot(give_up[0] * depth, give_up[1])
    try:
        for round_ in range(rounds):
            base = (x, z, s)
            p = levenberg_marquardt(lambda p, b=base: residuals(p, *b), lambda p, b=base: jacobian(p, *b),
                                    n_params, evaluations)  # fmt: skip
            x, z, s = unpack(p, *base)
            rot_i, trans_i = pair.residuals(x, z, s)
            rot, trans = _rms_of(rot_i, trans_i, n_params)
            if round_ == 0 and math.hypot(rot * depth, trans) > limit:
                break  # too far from closing to matter: the caller only asks whether it closes nearly as well
            # Each kind weighted by its own RMS: the rotation residual in metres at the translations' scale.
            weight = min(max(trans / max(rot, ROTATION_EPS), depth / 100), depth * 100)
        if rounds < 1:
            rot_i, trans_i = pair.residuals(x, z, s)
            rot, trans = _rms_of(rot_i, trans_i, n_params)
    except (ValueError, OverflowError, np.linalg.LinAlgError):
        return None
    if not (math.isfinite(rot) and math.isfinite(trans)):
        return None
    return Closure(rot, trans, _row_norms(rot_i), _row_norms(trans_i), x, z, s)


def levenberg_marquardt(residuals, jacobian, n_params: int, evaluations: int) -> np.ndarray:
    """The parameters (n_params,) from zero that minimise ``|residuals(p)|^2``, by Levenberg-Marquardt with the
    damping scaled by the normal matrix's diagonal (the largest seen, as MINPACK's ``lmder`` scales) and Nielsen's
    update of the damping; at most ``evaluations`` evaluations of the residuals.

    Stops when the cost falls by less than 1e-8 of itself, the step is below 1e-8 of the parameters' size or the
    gradient vanishes (the fits here are 12 or 13 parameters; ``scipy.optimize.least_squares`` would cost a third
    of a second to import, more than the chain test itself).
    """
    p = np.zeros(n_params)
    r = residuals(p)
    cost = float(r @ r)
    jac = jacobian(p)
    scale = np.zeros(n_params)
    damping, grow = 1e-3, 2.0
    fresh = True  # the normal equations are of the current point (a rejected step leaves them as they were)
    for _ in range(evaluations - 1):
        if not math.isfinite(cost):
            raise ValueError("the residuals are not finite")
        if fresh:
            normal, gradient = jac.T @ jac, jac.T @ r
            scale = np.maximum(scale, normal.diagonal())
            diag = np.where(scale > 0, scale, 1.0)
            root = np.sqrt(diag)
            fresh = False
        if float(np.abs(gradient).max()) <= 1e-15 * max(cost, 1e-300) or cost == 0.0:
            break
        step = np.linalg.solve(normal + damping * np.diag(diag), -gradient)
        trial = p + step
        r_trial = residuals(trial)
        cost_trial = float(r_trial @ r_trial)
        predicted = float(-(step @ gradient) * 2.0 - step @ normal @ step)  # the linear model's reduction
        if math.isfinite(cost_trial) and cost_trial < cost:
            gain = (cost - cost_trial) / predicted if predicted > 0 else 0.0
            damping *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            grow = 2.0
            scaled_step, scaled_trial = step * root, trial * root
            small_step = math.sqrt(float(scaled_step.dot(scaled_step))) <= 1e-8 * (
                math.sqrt(float(scaled_trial.dot(scaled_trial))) + 1e-8
            )
            reduced = cost - cost_trial
            p, r, cost = trial, r_trial, cost_trial
            if reduced <= 1e-8 * cost or small_step:
                break
            jac = jacobian(p)
            fresh = True
        else:
            damping *= grow
            grow *= 2.0
            if damping > 1e16:
                break
    return p


def closed_form(middles, cam_H_cal, scale: bool):
    """(X, Z) or (X, Z, s): rotations by SHAH, translations (and the robot's scale) by linear least squares."""
    try:
        r_b2w, _, r_g2c, _ = cv2.calibrateRobotWorldHandEye(
            [np.ascontiguousarray(c[:3, :3]) for c in cam_H_cal],
            [np.ascontiguousarray(c[:3, 3:4]) for c in cam_H_cal],
            [np.ascontiguousarray(a[:3, :3]) for a in middles],
            [np.ascontiguousarray(a[:3, 3:4]) for a in middles],
            method=cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
        )
        rx, rz = project_to_rotation(r_g2c), project_to_rotation(r_b2w).T
    except (cv2.error, np.linalg.LinAlgError, ValueError, InputError):
        return None
    return _translations(middles, cam_H_cal, rx, rz, scale)


def _translations(middles, cam_H_cal, rx, rz, scale: bool):
    """Given the rotations, the translations of X and Z (and the robot's scale s) by linear least squares of
    ``t_C_i = R_X R_A_i t_Z + t_X + s R_X t_A_i``; (X, Z) or (X, Z, s), None when it cannot be solved."""
    m = len(middles)
    rows = [np.einsum("ij,mjk->mik", rx, middles[:, :3, :3]), np.broadcast_to(np.eye(3), (m, 3, 3))]
    moved = np.einsum("ij,mj->mi", rx, middles[:, :3, 3])
    rhs = cam_H_cal[:, :3, 3]
    if scale:
        rows.append(moved[:, :, None])
    else:
        rhs = rhs - moved
    try:
        sol = np.linalg.lstsq(np.concatenate(rows, axis=2).reshape(3 * m, -1), rhs.reshape(-1), rcond=None)[0]
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    x, z = np.eye(4), np.eye(4)
    x[:3, :3], z[:3, :3] = rx, rz
    z[:3, 3], x[:3, 3] = sol[0:3], sol[3:6]
    return (x, z, abs(float(sol[6])) or 1.0) if scale else (x, z)


class _Pairs:
    """The chain's constants of one set of pairs, sliced once: the middles' rotations and translations, the plate
    poses' rotations transposed and translations (views of the arrays given)."""

    def __init__(self, middles, cam_H_cal):
        self.r_a, self.t_a = middles[:, :3, :3], middles[:, :3, 3]
        self.r_c_t, self.t_c = np.transpose(cam_H_cal[:, :3, :3], (0, 2, 1)), cam_H_cal[:, :3, 3]

    def residuals(self, x, z, s=1.0) -> tuple[np.ndarray, np.ndarray]:
        """:func:`_residuals` of these pairs."""
        r_a, r_x = self.r_a, x[:3, :3]
        r_chain = r_x @ r_a @ z[:3, :3]
        t_chain = (r_a @ z[:3, 3] + s * self.t_a) @ r_x.T + x[:3, 3]
        return _log(self.r_c_t @ r_chain), t_chain - self.t_c


def _residuals(middles, cam_H_cal, x, z, s=1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per image, the rotation vector (rad) of ``R_C^T R_chain`` and the translation difference (m), (M, 3) each;
    the chain ``X A_i Z`` with the robot's translations times ``s``."""
    return _Pairs(middles, cam_H_cal).residuals(x, z, s)


def rms(middles, cam_H_cal, x, z, s, n_params: int = 12) -> tuple[float, float]:
    """The rotation (rad) and translation (m) RMS per image, corrected for ``n_params`` fitted parameters."""
    return _rms_of(*_residuals(middles, cam_H_cal, x, z, s), n_params)


def _rms_of(rot, trans, n_params: int) -> tuple[float, float]:
    """:func:`rms` of the residuals (M, 3) each."""
    dof = max(3 * len(rot) - n_params / 2, 1.0)
    return math.sqrt(float(np.sum(rot**2)) / dof * 3), math.sqrt(float(np.sum(trans**2)) / dof * 3)


def _row_norms(v) -> np.ndarray:
    """The Euclidean norm of each row of (M, 3) ``v`` (as ``np.linalg.norm(v, axis=1)`` computes it)."""
    return np.sqrt(np.add.reduce(v * v, axis=1))


def _exp(w) -> np.ndarray:
    """The rotation matrix of a rotation vector (rad)."""
    return cv2.Rodrigues(np.asarray(w, dtype=float))[0]


def _hat(v) -> np.ndarray:
    """(M, 3, 3) cross-product matrices of (M, 3) vectors."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return out


def _log(r) -> np.ndarray:
    """(M, 3) rotation vectors (rad) of (M, 3, 3) rotation matrices."""
    cos = np.add.reduce(r.reshape(len(r), 9)[:, ::4], axis=1)  # the trace, summed r00 + r11 + r22 in that order
    cos -= 1.0
    cos /= 2.0
    theta = np.arccos(np.minimum(np.maximum(cos, -1.0, out=cos), 1.0, out=cos))
    # (r21 - r12, r02 - r20, r10 - r01) / 2, in C order (as np.stack made it: the sums below run in memory order)
    v = 0.5 * (r - np.transpose(r, (0, 2, 1))).reshape(len(r), 9).take((7, 2, 3), axis=1)
    sin = _row_norms(v)
    # (sin is 0 only where theta is: the division never meets 0 / 0)
    factor = np.where(theta < 1e-6, 1.0 + theta**2 / 6.0, theta / np.where(sin > 0, sin, 1.0))
    out = v * factor[:, None]
    near_half_turn = theta > math.pi - 1e-3
    if near_half_turn.any():
        for i in np.flatnonzero(near_half_turn):
            # Near a half turn the skew part vanishes: the axis is the symmetric part's dominant column.
            b = (r[i] + np.eye(3)) / 2.0
            k = int(np.argmax(np.diag(b)))
            axis = b[:, k] / math.sqrt(max(b[k, k], 1e-300))
            if float(axis @ v[i]) < 0:
                axis = -axis
            out[i] = axis / np.linalg.norm(axis) * theta[i]
    return out


def chain_middles(setup: str, base_H_tool) -> np.ndarray:
    """The chain constants A_i: tool_H_base (moving camera) or base_H_tool (stationary)."""
    return invert_each(base_H_tool) if setup == "moving" else np.asarray(base_H_tool)


def invert_each(h) -> np.ndarray:
    """Each (4, 4) rigid transform of an (M, 4, 4) stack inverted."""
    h = np.asarray(h, dtype=float)
    out = np.zeros_like(h)
    rt = np.transpose(h[:, :3, :3], (0, 2, 1))
    out[:, :3, :3] = rt
    out[:, :3, 3] = -np.einsum("mij,mj->mi", rt, h[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


# Up to this many pairs every two images are compared (rotation_floor); beyond, each image with a few others.
_ALL_PAIRS = 64
_OFFSETS = (1, 2, 3, 4, 8, 16, 32)


def rotation_floor(middles, cam_H_cal, n_params: int = 12) -> float:
    """A lower bound (rad) on the rotation RMS (:func:`rms`) of every fit of the chain to these pairs, whatever X and
    Z: no fit, however found, closes the rotations better.

    The chain ``X A_i Z`` turns by as much between two images as the robot: the angle of ``F_i F_j^-1 = X A_i
    A_j^-1 X^-1`` is the angle ``a_ij`` of ``A_i A_j^-1``. The plate poses turn by ``c_ij``, the angle of ``C_i
    C_j^-1``. With ``e_i`` the angle between ``F_i`` and ``C_i`` (the rotation residual), the triangle inequality of
    the rotation angle gives ``|a_ij - c_ij| <= e_i + e_j``; summed in squares over pairs in which each image
    appears at most ``q`` times, ``sum_i e_i^2 >= sum (a_ij - c_ij)^2 / (2 q)``. Every pair is compared up to
    :data:`_ALL_PAIRS` images, each image with those a few places on beyond.
    """
    r_a, r_c = np.asarray(middles)[:, :3, :3], np.asarray(cam_H_cal)[:, :3, :3]
    m = len(r_a)
    if m < 2:
        return 0.0
    if m <= _ALL_PAIRS:
        i, j = np.triu_indices(m, 1)
        q = m - 1
    else:
        offsets = sorted({k for k in (*_OFFSETS, m // 4, m // 2) if 0 < k < m})
        i = np.concatenate([np.arange(m - k) for k in offsets])
        j = np.concatenate([np.arange(k, m) for k in offsets])
        q = 2 * len(offsets)

    def angles(r):  # of r_i r_j^T: its trace is the sum of the element-wise products
        cos = (np.einsum("pkl,pkl->p", r[i], r[j]) - 1.0) / 2.0
        return np.arccos(np.clip(cos, -1.0, 1.0))

    gaps = angles(r_a) - angles(r_c)
    dof = max(3 * m - n_params / 2, 1.0)
    return math.sqrt(float(gaps @ gaps) / (2 * q) / dof * 3)


def fit_unless_rotations_above(limit: float):
    """:func:`fit_chain`, except that pairs whose :func:`rotation_floor` is above ``limit`` (rad) are not fitted
    (None, as for pairs that cannot be fitted): no fit of them closes the rotations to ``limit`` or better."""

    def fit(middles, cam_H_cal, **options):
        if rotation_floor(middles, cam_H_cal) > limit:
            return None
        return fit_chain(middles, cam_H_cal, **options)

    return fit


def rotation_angle_of(r) -> float:
    return float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


def number_words(value: float) -> str:
    """A length or angle for a message: two significant digits (one decimal from 1 to 10, none above)."""
    value = float(value)
    if not math.isfinite(value):
        return str(value)
    a = abs(value)
    if a >= 10:
        return f"{value:.0f}"
    if a >= 1:
        return f"{value:.1f}"
    return f"{value:.2g}"
