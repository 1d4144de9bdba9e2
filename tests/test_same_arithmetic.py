"""Functions rewritten for speed (issue 17) compute what their former code computed, bit for bit.

Each former implementation is kept here as it was (the reference); the current one must return the same bytes on
random inputs that cover its branches. No tolerance where the rewrites only drop Python overhead (calls, look-ups,
copies, branches no input needs). Where a rewrite reaches the same quantity by another route (session 9: the
batched plate poses reach the minimum OpenCV's refinement stops short of), the test states its bound and why
(docs/benchmarks.md, "Session 9's changes together").
"""

from __future__ import annotations

import math

import cv2
import gtsam
import numpy as np
import pytest

from graphcal import PinholeCamera, _distributions
from graphcal.synthetic import make_scene
from graphcal.transforms import exp_se3

_TINY, _EPS, _MAX_TERMS = 1e-300, 1e-16, 100_000


def _former_exp_se3(xi: np.ndarray) -> np.ndarray:
    w, v = xi[:, :3], xi[:, 3:]
    th2 = np.einsum("mi,mi->m", w, w)
    small = th2 < 1e-10
    th2_safe = np.where(small, 1.0, th2)
    th = np.sqrt(th2_safe)
    sin = np.sin(th)
    a = np.where(small, 1.0 - th2 / 6.0, sin / th)[:, None, None]
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / th2_safe)[:, None, None]
    c = np.where(small, 1.0 / 6.0 - th2 / 120.0, (th - sin) / (th2_safe * th))[:, None, None]
    skew = np.zeros((len(xi), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    skew2 = skew @ skew
    out = np.zeros((len(xi), 4, 4))
    eye = np.eye(3)
    out[:, :3, :3] = eye + a * skew + b * skew2
    out[:, :3, 3] = ((eye + b * skew + c * skew2) @ v[:, :, None])[:, :, 0]
    out[:, 3, 3] = 1.0
    return out


def _former_beta_fraction(a: float, b: float, x: float) -> float:
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = _TINY if abs(d) < _TINY else d
    d = 1.0 / d
    h = d
    for m in range(1, _MAX_TERMS):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = _TINY if abs(d) < _TINY else d
        c = 1.0 + aa / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = _TINY if abs(d) < _TINY else d
        c = 1.0 + aa / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        step = d * c
        h *= step
        if abs(step - 1.0) < _EPS:
            break
    return h


def _former_log_upper_fraction(a: float, x: float) -> float:
    b = x + 1.0 - a
    c = 1.0 / _TINY
    d = 1.0 / b
    h = d
    for i in range(1, _MAX_TERMS):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = _TINY if abs(d) < _TINY else d
        c = b + an / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        step = d * c
        h *= step
        if abs(step - 1.0) < _EPS:
            break
    return _distributions._log_prefactor(a, x) + math.log(h)


def test_exp_se3_is_the_former_code_bit_for_bit():
    rng = np.random.default_rng(7)
    for trial in range(600):
        m = int(rng.integers(1, 30))
        xi = rng.normal(size=(m, 6)) * 10.0 ** rng.uniform(-9.0, 0.5, size=(m, 1))  # tiny to large angles
        if trial % 5 == 0:
            xi[int(rng.integers(0, m))] = 0.0  # a zero twist among others
        if trial % 7 == 0:
            xi[:, :3] = 0.0  # translations only: every angle tiny
        if trial % 11 == 0:
            xi[0, :3] = -0.0
        assert exp_se3(xi).tobytes() == _former_exp_se3(xi).tobytes(), trial


def test_continued_fractions_are_the_former_code_bit_for_bit():
    rng = np.random.default_rng(3)
    shapes = [0.5, 1.0, 1.5, 2.0, 4.5, 10.0, 54.0, 100.0, 915.5, 920.0, 5000.0, 2e4]
    for _ in range(3000):
        a, b = float(rng.choice(shapes)), float(rng.choice(shapes))
        x = float(rng.random() ** rng.choice([1, 3, 10]))
        assert _distributions._beta_fraction(a, b, x) == _former_beta_fraction(a, b, x), (a, b, x)
        y = a + 1.0 + float(rng.random() * rng.choice([1.0, 10.0, 100.0, 1e4]))
        assert _distributions._log_upper_fraction(a, y) == _former_log_upper_fraction(a, y), (a, y)


def test_camera_gram_is_the_one_of_the_compressing_evaluation():
    """IntrinsicsBatch.gram_at_poses skips the compression and the line-of-sight distances: its Gram matrix is
    the one the full evaluation (compressing, with distances) leaves its rows for."""
    from graphcal.engine import PoseUnknown, Unknowns
    from graphcal.engine.terms.intrinsics_marks import IntrinsicsMarksTerm, IntrinsicsModel
    from graphcal.pose import PoseType

    camera = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1210.0, 512], [0, 0, 1]]), np.zeros(5), 1280, 1024)
    scene = make_scene("moving", camera=camera, num_images=8, seed=4)
    problem = scene.problem
    model = IntrinsicsModel(camera, ("fx", "fy", "cx", "cy", "k1", "k2"))
    term = IntrinsicsMarksTerm(model, problem.chain_middles, [o.points_cal for o in problem.observations],
                               [o.pixels for o in problem.observations])  # fmt: skip
    x_name, z_name = problem.unknown_names
    x, z = scene.truth[x_name], scene.truth[z_name]
    term.bind(Unknowns(PoseUnknown(x_name, x, PoseType()), PoseUnknown(z_name, z, PoseType())))
    batch = term.batch
    poses = batch.chain_matrices(gtsam.Pose3(x), gtsam.Pose3(z))
    gram = batch.gram_at_poses(poses)
    assert np.isnan(batch.a_left).all() and np.isnan(batch.sight_sq).all()  # not computed: marked so
    batch._key = None
    super(type(batch), batch)._evaluate_poses(poses, True)  # the former path: compression and distances
    assert np.isfinite(batch.a_left).all() and np.isfinite(batch.sight_sq).all()
    assert batch._gram().tobytes() == gram.tobytes()


def _former_plate_poses_from_marks(camera, points_cal, pixels) -> np.ndarray:
    poses = []
    for pts, pix in zip(points_cal, pixels):
        _, directions = camera.line_of_sight(np.asarray(pix, dtype=float))
        ideal = 1000.0 * directions[:, :2] / directions[:, 2:3]
        k = np.diag([1000.0, 1000.0, 1.0])
        obj = np.ascontiguousarray(pts, dtype=np.float64)
        img = np.ascontiguousarray(ideal, dtype=np.float64)
        planar = np.ptp(obj[:, 2]) < 1e-12 * max(1.0, float(np.ptp(obj)))
        flags = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_ITERATIVE
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, None, flags=flags)
        if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            ok, rvec, tvec = cv2.solvePnP(obj, img, k, None, flags=cv2.SOLVEPNP_ITERATIVE)
        assert ok and np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, None, rvec, tvec)
        h = np.eye(4)
        h[:3, :3] = cv2.Rodrigues(rvec)[0]
        h[:3, 3] = tvec.ravel()
        poses.append(h)
    return np.array(poses)


@pytest.mark.parametrize("planar", [True, False])
def test_plate_poses_from_marks_is_the_former_code_bit_for_bit(planar):
    """Marks off a plane: the iterative PnP, bit for bit (the planarity test as max - min, not np.ptp).

    A plate (all points in one plane) is no longer solved by OpenCV's IPPE + solvePnPRefineLM but by the batch of
    graphcal/planar_pnp.py, refined to the minimum of the same sum of squares, where OpenCV's LM stops when a step
    is below float epsilon (tests/test_planar_pnp.py): not bit for bit, but a fit at least as close (its sum of
    squares not above the former's beyond rounding) and near the former pose, within 1e-7 m and 1e-5 in the
    rotation's entries (measured 1.3e-8 m and 1.1e-6 on three such scenes).
    """
    from graphcal.initialize import plate_poses_from_marks

    camera = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]]),
                           np.array([-0.1, 0.05, 0.0, 0.0, 0.0]), 1280, 1024)  # fmt: skip
    scene = make_scene("moving", camera=camera, num_images=6, seed=2)
    points = [o.points_cal.copy() for o in scene.problem.observations]
    pixels = [o.pixels for o in scene.problem.observations]
    if not planar:  # the same marks, seen as points 1 mm off the plate's plane (a pose still fits them)
        for p in points:
            p[::3, 2] += 1e-3
    got = plate_poses_from_marks(camera, points, pixels)
    former = _former_plate_poses_from_marks(camera, points, pixels)
    if not planar:
        assert got.tobytes() == former.tobytes()
        return
    assert np.abs(got[:, :3, 3] - former[:, :3, 3]).max() < 1e-7
    assert np.abs(got[:, :3, :3] - former[:, :3, :3]).max() < 1e-5
    for pose, old, pts, pix in zip(got, former, points, pixels):
        d = camera.line_of_sight(pix)[1]
        ideal = d[:, :2] / d[:, 2:3]

        def cost(h, pts=pts, ideal=ideal):
            q = pts @ h[:3, :3].T + h[:3, 3]
            return float(((q[:, :2] / q[:, 2:3] - ideal) ** 2).sum())

        assert cost(pose) <= cost(old) * (1.0 + 1e-12)


def _former_gram(batch) -> np.ndarray:
    """IntrinsicsChainBatch._gram before session 10: the camera's columns laid out per image, scaled, then
    concatenated with the parent's rows."""
    m = batch.mask.shape[0]
    k = batch.model.dim
    gram = np.empty((m, 7 + k, 7 + k))
    for start in range(0, m, 32):
        sl = slice(start, min(m, start + 32))
        jk = batch._intrinsics_columns(sl)  # (laid out per image, then scaled: the same products)
        if jk is None:
            jk = batch._differenced_columns()[sl]
        root = batch._sqrt_weights[sl]
        valid = batch.valid[sl]
        root = root if valid.all() else np.where(valid, root, 0.0)
        if batch.sigma != 1.0:
            root = root / batch.sigma
        jk *= np.concatenate([root, root], axis=1)[:, None, :]
        rows = np.concatenate([batch.rows[sl, :6], jk, batch.rows[sl, 6:]], axis=1)
        np.matmul(rows, rows.transpose(0, 2, 1), out=gram[sl])
    return gram


@pytest.mark.parametrize("kind", ["pinhole", "division"])
def test_camera_gram_is_the_former_concatenated_one(kind):
    """The Gram matrices of [J_L J_K r] written in place (session 10) are those of the former concatenation, bit for
    bit: with a pixel sigma, point weights, a point behind the camera's field and more images than one block."""
    from graphcal.engine import PoseUnknown, Unknowns
    from graphcal.engine.terms.intrinsics_marks import IntrinsicsMarksTerm, IntrinsicsModel, refinable_parameters
    from graphcal.pose import PoseType

    camera = None
    if kind == "pinhole":
        camera = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1210.0, 512], [0, 0, 1]]),
                               np.array([0.05, -0.02, 1e-3, -2e-3, 0.01]), 1280, 1024)  # fmt: skip
    scene = make_scene("moving", camera=camera, num_images=40, seed=6)
    problem = scene.problem
    model = IntrinsicsModel(problem.camera, refinable_parameters(problem.camera))
    rng = np.random.default_rng(6)
    weights = [rng.uniform(0.2, 1.0, len(o.points_cal)) for o in problem.observations]
    term = IntrinsicsMarksTerm(model, problem.chain_middles, [o.points_cal for o in problem.observations],
                               [o.pixels for o in problem.observations], 0.7, weights)  # fmt: skip
    x_name, z_name = problem.unknown_names
    x, z = scene.truth[x_name], scene.truth[z_name]
    term.bind(Unknowns(PoseUnknown(x_name, x, PoseType()), PoseUnknown(z_name, z, PoseType())))
    batch = term.batch
    poses = batch.chain_matrices(gtsam.Pose3(x), gtsam.Pose3(z))
    poses[3, :3, 3] *= 3.0  # (one image's plate farther away)
    gram = batch.gram_at_poses(poses)
    assert gram.tobytes() == _former_gram(batch).tobytes()
