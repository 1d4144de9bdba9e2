"""The solve's speed-ups of session 10 (issue 17, branch s10-solve) compute what the former code computed, bit for bit.

None of them changes a floating-point operation or its order; they drop work or wrappers:

* an LM trial's cost projects the marks once and keeps the rows' inputs; the compressed Jacobians and the
  line-of-sight distances follow only when asked for (an accepted step), never for a rejected trial
  (:meth:`graphcal.engine.chain_batch.ChainBatch.ensure`);
* numpy.linalg's cholesky, solve, inv, eigh, svd, det and lstsq gufuncs are called without their wrappers
  (:mod:`graphcal._linalg`);
* the loop takes the plain problem's cost from the batch optimiser (twice its error: 0.5 and 2 scale exactly);
  the damped system adds the damping on the diagonal instead of adding a diagonal matrix;
* the closed-form start's chain check takes medians from the list and np.clip's / np.linalg.norm's arithmetic
  without the wrappers, the plate pose's rigid inverse without as_transform's checks;
* check_observable compares the eigenvalues as a list; a free pose's parameters are converted once per value.

Each is compared with the former code (kept here) or with the batch evaluated eagerly (a ChainBatch subclass: the
deferral is the plain class's only).
"""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from graphcal import PinholeCamera, _linalg
from graphcal.engine import EngineChoice, PoseUnknown, SolveInput, StopRule, Unknowns, solve
from graphcal.engine.chain_batch import ChainBatch
from graphcal.engine.observability import UNOBSERVABLE_RATIO, WEAK_RATIO, check_observable
from graphcal.engine.optimizer import DenseLinearization
from graphcal.engine.terms.marks import MarksTerm
from graphcal.errors import DegenerateMotionError
from graphcal.initialize import _chain_fits, _chain_residuals, _kronecker_start, closed_form_start, plate_poses
from graphcal.pose import PoseType, invert, project_to_rotation
from graphcal.synthetic import make_scene

_CAMERAS = {
    "pinhole": PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]]), np.zeros(5), 1280, 1024),
    "distorted": PinholeCamera(
        np.array([[1500.0, 0, 630], [0, 1490.0, 520], [0, 0, 1]]), np.array([-0.1, 0.05, 1e-3, -5e-4, 0.0]), 1280, 1024
    ),  # fmt: skip
}


class _EagerBatch(ChainBatch):
    """The batch as it was: a cost-only evaluation computes the Jacobians and line-of-sight distances with it."""


class _EagerMarks(MarksTerm):
    def _make_batch(self, unknowns):
        return _EagerBatch(
            self._camera, self._middles, self.points_cal, self.pixels, unknowns.x, unknowns.z, self.pixel_sigma
        )


def _scene(setup, camera, num_images, seed, uneven=False):
    scene = make_scene(setup, camera=camera, num_images=num_images, seed=seed)
    problem = scene.problem
    points = [o.points_cal for o in problem.observations]
    pixels = [o.pixels for o in problem.observations]
    if uneven:  # images with fewer marks: the padded layout
        points = [p[: len(p) - (i % 5)] for i, p in enumerate(points)]
        pixels = [p[: len(p) - (i % 5)] for i, p in enumerate(pixels)]
    x_name, z_name = problem.unknown_names
    truth = scene.truth
    return problem, points, pixels, x_name, z_name, truth


def _bound(term_class, camera, num_images, seed, sigma, uneven):
    problem, points, pixels, x_name, z_name, truth = _scene("moving", camera, num_images, seed, uneven)
    term = term_class(camera, problem.chain_middles, points, pixels, sigma)
    unknowns = Unknowns(PoseUnknown(x_name, truth[x_name], PoseType()), PoseUnknown(z_name, truth[z_name], PoseType()))
    term.bind(unknowns)
    return term


@pytest.mark.parametrize("camera", list(_CAMERAS))
@pytest.mark.parametrize(("sigma", "uneven"), [(1.0, False), (0.3, True)])
def test_a_cost_only_evaluation_completes_to_the_eager_one_bit_for_bit(camera, sigma, uneven):
    lazy = _bound(MarksTerm, _CAMERAS[camera], 14, 4, sigma, uneven).batch
    eager = _bound(_EagerMarks, _CAMERAS[camera], 14, 4, sigma, uneven).batch
    weights = np.random.default_rng(2).uniform(0.2, 1.0, size=lazy.mask.shape)
    lazy.set_point_weights(weights)
    eager.set_point_weights(weights)
    x = gtsam.Pose3(lazy.x.start).retract(np.full(6, 2e-3))
    z = gtsam.Pose3(lazy.z.start).retract(np.full(6, -3e-3))
    for batch in (lazy, eager):
        batch.ensure(x, z, False)
    assert lazy._pending is not None and eager._pending is None  # (the plain class defers, the subclass not)
    # What a trial reads: the residuals and the cost; the factors' error vectors.
    assert lazy.sq_norms.tobytes() == eager.sq_norms.tobytes()
    assert lazy._residuals.tobytes() == eager._residuals.tobytes()
    assert lazy.error_only.tobytes() == eager.error_only.tobytes()
    assert lazy.valid.tobytes() == eager.valid.tobytes()
    # An accepted step: the distances and the rows, from the kept inputs.
    assert lazy.sight_sq.tobytes() == eager.sight_sq.tobytes()
    for batch in (lazy, eager):
        batch.ensure(x, z, True)
    for name in ("a_left", "b", "jac_x", "jac_z", "ad_c", "ad_x"):
        assert getattr(lazy, name).tobytes() == getattr(eager, name).tobytes(), name
    for a, b in zip(lazy.normal_equations(), eager.normal_equations()):
        assert a.tobytes() == b.tobytes()
    # Another point: the stash is dropped, the next evaluation is new.
    x2 = x.retract(np.full(6, 1e-4))
    for batch in (lazy, eager):
        batch.ensure(x2, z, True)
    assert lazy._pending is None
    assert lazy.a_left.tobytes() == eager.a_left.tobytes() and lazy.sight_sq.tobytes() == eager.sight_sq.tobytes()


def _solution_bytes(solution):
    return (
        solution.x_matrix.tobytes(),
        solution.z_matrix.tobytes(),
        solution.history_cost,
        solution.history_pixels,
        solution.history_sight,
        solution.history_damping,
        solution.history_accepted,
        solution.iterations,
        solution.stop_reason,
        solution.information.tobytes(),
        solution.newton_decrement,
        solution.cost,
    )


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize(("camera", "seed", "optimizer"), [("pinhole", 3, "lm"), ("distorted", 5, "lm"),
                                                            ("distorted", 6, "gauss-newton")])  # fmt: skip
def test_the_solve_is_the_eager_batchs_bit_for_bit(setup, camera, seed, optimizer):
    """The whole solve (LM with rejected trials, Gauss-Newton) with the deferring batch and with the eager one."""
    cam = _CAMERAS[camera]
    problem, points, pixels, x_name, z_name, truth = _scene(setup, cam, 12, seed)
    start = {n: truth[n] @ gtsam.Pose3(gtsam.Rot3.Expmap([0.01, -0.02, 0.015]), [0.004, -0.003, 0.002]).matrix()
             for n in (x_name, z_name)}  # fmt: skip
    out = []
    for term_class in (MarksTerm, _EagerMarks):
        term = term_class(cam, problem.chain_middles, points, pixels, 0.5)
        unknowns = (PoseUnknown(x_name, start[x_name], PoseType()), PoseUnknown(z_name, start[z_name], PoseType()))
        out.append(_solution_bytes(solve(SolveInput(unknowns, [term], StopRule(), EngineChoice(optimizer)))))
    assert out[0] == out[1]
    assert out[0][7] >= 2  # (iterations: the comparison covers steps)


def test_the_gufuncs_are_numpys_bit_for_bit_with_its_errors():
    rng = np.random.default_rng(7)
    for n in (6, 7, 12):
        j = rng.normal(size=(40, n))
        h = j.T @ j
        g = rng.normal(size=n)
        assert _linalg.cholesky(h).tobytes() == np.linalg.cholesky(h).tobytes()
        assert _linalg.solve(h, g).tobytes() == np.linalg.solve(h, g).tobytes()
    grams = rng.normal(size=(20, 7, 30))
    grams = grams @ grams.transpose(0, 2, 1)
    assert _linalg.cholesky(grams).tobytes() == np.linalg.cholesky(grams).tobytes()
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        _linalg.cholesky(-np.eye(3))
    with pytest.raises(np.linalg.LinAlgError, match="Singular"):
        _linalg.solve(np.zeros((3, 3)), np.ones(3))
    for m in (9, 60, 300):  # the closed-form start's least squares (3 M x 6), SVD (9 x 9) and determinants
        a, b = rng.normal(size=(m, 6)), rng.normal(size=m)
        assert _linalg.lstsq(a, b).tobytes() == np.linalg.lstsq(a, b, rcond=None)[0].tobytes()
        t = rng.normal(size=(9, 9))
        assert [v.tobytes() for v in _linalg.svd(t)] == [v.tobytes() for v in np.linalg.svd(t)]
        assert float(_linalg.det(t[:3, :3])) == float(np.linalg.det(t[:3, :3]))
        sym = t @ t.T  # (the motion analysis' and the observability check's)
        assert [v.tobytes() for v in _linalg.eigh(sym)] == [v.tobytes() for v in np.linalg.eigh(sym)]
        stack = rng.normal(size=(8, 4, 4))
        assert _linalg.inv(stack).tobytes() == np.linalg.inv(stack).tobytes()
    with pytest.raises(np.linalg.LinAlgError, match="Singular"):
        _linalg.inv(np.zeros((2, 3, 3)))
    nan = np.full((3, 3), np.nan)  # (numpy does not raise for NaN: neither do these)
    assert _linalg.cholesky(nan).tobytes() == np.linalg.cholesky(nan).tobytes()


def test_the_damped_step_is_the_former_one_bit_for_bit():
    rng = np.random.default_rng(11)
    j = rng.normal(size=(50, 12))
    lin = DenseLinearization(j.T @ j, j.T @ rng.normal(size=50), [(0, 6), (1, 6)])
    damping = 1e-3 * rng.uniform(0.5, 2.0, size=12)
    delta, change = lin.step(damping)
    former = np.linalg.solve(lin.h + np.diag(damping), -lin.g)
    assert np.concatenate([delta.at(0), delta.at(1)]).tobytes() == former.tobytes()
    assert change == -float(lin.g @ former) - 0.5 * float(former @ lin.h @ former)
    assert lin.diagonal().tobytes() == np.diag(lin.h).tobytes()


def _former_kronecker_start(middles, cam_H_cal):
    r_a, r_c = middles[:, :3, :3], cam_H_cal[:, :3, :3]
    m = len(middles)
    t = (r_a.reshape(m, 9).T @ r_c.reshape(m, 9)).reshape(3, 3, 3, 3).transpose(0, 2, 1, 3).reshape(9, 9)
    u, _, vt = np.linalg.svd(t)
    r_x = u[:, 0].reshape(3, 3, order="F")
    w = vt[0].reshape(3, 3, order="F")
    r_x = project_to_rotation(r_x / np.cbrt(np.linalg.det(r_x)))
    r_z = project_to_rotation(w / np.cbrt(np.linalg.det(w))).T
    a = np.empty((m, 3, 6))
    a[:, :, :3] = r_c
    a[:, :, 3:] = -np.eye(3)
    b = middles[:, :3, 3] @ r_x.T - cam_H_cal[:, :3, 3]
    solution = np.linalg.lstsq(a.reshape(3 * m, 6), b.reshape(3 * m), rcond=None)[0]
    x, z_inv = np.eye(4), np.eye(4)
    x[:3, :3], x[:3, 3] = r_x, solution[3:]
    z_inv[:3, :3], z_inv[:3, 3] = r_z.T, solution[:3]
    return x, invert(z_inv)


def _former_chain_residuals(middles, cam_H_cal, x, z):
    chain = x @ middles @ z
    rel = np.einsum("mji,mjk->mik", cam_H_cal[:, :3, :3], chain[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(cos), np.linalg.norm(chain[:, :3, 3] - cam_H_cal[:, :3, 3], axis=1)


def _former_chain_fits(middles, cam_H_cal, x, z) -> bool:
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        return False
    rot, trans = _former_chain_residuals(middles, cam_H_cal, x, z)
    depth = float(np.median(np.linalg.norm(cam_H_cal[:, :3, 3], axis=1)))
    return float(np.median(rot)) < np.radians(5.0) and float(np.median(trans)) < 0.05 * depth


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_the_closed_form_start_is_the_former_one_bit_for_bit(setup):
    for seed, m in ((0, 3), (1, 4), (2, 9), (3, 20), (4, 31)):
        problem = make_scene(setup, camera=_CAMERAS["distorted"], num_images=m, seed=seed).problem
        middles, poses = problem.chain_middles, plate_poses(problem)
        x, z = closed_form_start(middles, poses)
        fx, fz = _former_kronecker_start(middles, poses)
        assert (x.tobytes(), z.tobytes()) == (fx.tobytes(), fz.tobytes())  # (the chain fits: the Kronecker start)
        assert all(a.tobytes() == b.tobytes() for a, b in zip(_kronecker_start(middles, poses), (fx, fz)))
        for a, b in zip(_chain_residuals(middles, poses, x, z), _former_chain_residuals(middles, poses, x, z)):
            assert a.tobytes() == b.tobytes()
        assert _chain_fits(middles, poses, x, z) is _former_chain_fits(middles, poses, x, z) is True
        bad = poses.copy()
        bad[1, 0, 3] = np.nan  # a NaN: np.median's NaN, the chain does not fit
        assert _chain_fits(middles, bad, x, z) is _former_chain_fits(middles, bad, x, z) is False
        far = poses.copy()
        far[: m // 2 + 1, :3, 3] *= 1.2  # most plate poses off by 20 % of their depth
        assert _chain_fits(middles, far, x, z) == _former_chain_fits(middles, far, x, z)


def _former_check(information, d):
    scaled = information * np.outer(d, d)
    lam, _ = np.linalg.eigh(scaled)
    return (np.flatnonzero(lam < UNOBSERVABLE_RATIO * lam[-1]).tolist(),
            np.flatnonzero(lam < WEAK_RATIO * lam[-1]).tolist())  # fmt: skip


def test_check_observable_finds_the_former_directions():
    rng = np.random.default_rng(5)
    x = PoseUnknown("cam_H_tool", np.eye(4), PoseType())
    z = PoseUnknown("base_H_cal", np.eye(4), PoseType())
    length = 0.7
    d = np.concatenate([x.variable_scales(length), z.variable_scales(length)])
    for scale_of_weak in (1.0, 1e-8, 1e-12):
        basis, _ = np.linalg.qr(rng.normal(size=(12, 12)))
        lam = rng.uniform(1.0, 10.0, size=12)
        lam[3] *= scale_of_weak
        information = (basis * lam) @ basis.T / np.outer(d, d)
        null, weak = _former_check(information, d)
        if null:
            with pytest.raises(DegenerateMotionError, match=f"{len(null)} direction"):
                check_observable(information, x, z, length)
        else:
            found = check_observable(information, x, z, length)
            assert len(found) == len(weak) and all(f.code == "weak-direction" for f in found)


def test_a_free_poses_parameters_are_converted_once_and_handed_out_as_copies():
    start = gtsam.Pose3(gtsam.Rot3.Expmap([0.1, 0.2, -0.3]), [0.1, -0.2, 0.5])
    unknown = PoseUnknown("cam_H_tool", start.matrix(), PoseType())
    value = start.retract(np.full(6, 1e-3))
    first = unknown.params(value)
    first[:] = -1.0  # (the caller's copy)
    again = unknown.params(gtsam.Pose3(value))
    from graphcal.pose import matrix_to_pose_params

    assert again.tobytes() == matrix_to_pose_params(value.matrix(), PoseType()).tobytes()
    other = value.retract(np.full(6, 1e-3))
    assert unknown.params(other).tobytes() == matrix_to_pose_params(other.matrix(), PoseType()).tobytes()


def _former_pose_chain_errors(chain_poses, plate_poses):
    from graphcal.transforms import angle_between

    trans = np.linalg.norm(chain_poses[:, :3, 3] - plate_poses[:, :3, 3], axis=1)
    rot = np.array([np.degrees(angle_between(c[:3, :3], p[:3, :3])) for c, p in zip(chain_poses, plate_poses)])
    return trans, rot


def test_the_pose_chain_errors_are_the_former_per_image_ones_bit_for_bit():
    """The result's 'error_pose': all images' angles at once (the same products and formula per image)."""
    from graphcal.quality import pose_chain_errors

    rng = np.random.default_rng(13)

    def poses(rotvecs):
        return np.array([gtsam.Pose3(gtsam.Rot3.Expmap(w), rng.normal(size=3)).matrix() for w in rotvecs])

    for m, spread in ((1, 1.0), (7, 1e-3), (20, 1e-6), (57, 0.3)):
        chain = poses(rng.normal(size=(m, 3)))
        plate = chain @ poses(rng.normal(size=(m, 3)) * spread)
        plate[0] = chain[0]  # no angle at all
        if m > 2:  # a half turn
            plate[1] = chain[1] @ gtsam.Pose3(gtsam.Rot3.Expmap([np.pi, 0.0, 0.0]), [0.0, 0.0, 0.0]).matrix()
        got = pose_chain_errors(chain, plate)
        trans, rot = _former_pose_chain_errors(chain, plate)
        assert got.translation.tobytes() == trans.tobytes() and got.rotation_deg.tobytes() == rot.tobytes()


@pytest.mark.parametrize("moved", [0, 6, 40])
def test_the_records_outlier_flags_are_flag_points_and_flag_images(moved):
    """The record's shortcut (no mark beyond the threshold: nothing flagged) and the full pass find the same."""
    from dataclasses import replace

    from graphcal import calibrate
    from graphcal.problem import Observation
    from graphcal.robust import flag_images, flag_points, robust_scale

    problem = make_scene("moving", camera=_CAMERAS["pinhole"], num_images=12, seed=9).problem
    obs = list(problem.observations)
    rng = np.random.default_rng(moved)
    for image in (2, 7):  # marks moved by 3 px: flagged (not screened as gross)
        o = obs[image]
        pixels = np.array(o.pixels, dtype=float)
        rows = rng.choice(len(pixels), size=moved, replace=False)
        pixels[rows] += rng.normal(size=(moved, 2)) * 3.0
        obs[image] = Observation(o.points_cal, pixels)
    result = calibrate(replace(problem, observations=tuple(obs)))
    norms = [np.sqrt(r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1]) for r in result.residuals]
    scale = robust_scale(np.concatenate(norms))
    assert [p.tolist() for p in result.outlier_points] == [p.tolist() for p in flag_points(norms, scale)]
    assert all(p.dtype == np.intp for p in result.outlier_points)
    assert [(f.image, f.rms_px, f.outlier_fraction) for f in result.outlier_images] == [
        (f.image, f.rms_px, f.outlier_fraction) for f in flag_images(norms, scale, False)
    ]
    assert sum(len(p) for p in result.outlier_points) >= min(moved, 1)


def test_the_outlier_flags_shortcut_is_flag_points_and_flag_images():
    from graphcal.fitting import _outlier_flags
    from graphcal.robust import flag_images, flag_points

    rng = np.random.default_rng(21)
    for trial in range(60):
        m = int(rng.integers(1, 25))
        norms = [np.abs(rng.normal(size=int(rng.integers(0, 60)))) * 0.2 for _ in range(m)]
        for k in rng.choice(m, size=min(m, int(rng.integers(0, 4))), replace=False):
            n = norms[k]
            if len(n):  # some marks far, in some images most of them
                far = rng.random(len(n)) < rng.choice([0.05, 0.5, 0.9])
                n[far] += 3.0
        mark_images = [i for i, n in enumerate(norms) if len(n) or trial % 2]  # (images without marks: pose pairs)
        mark_norms = [norms[i] for i in mark_images]
        if not mark_norms:
            continue
        all_norms = np.concatenate(mark_norms)
        for robust in (False, True):
            points, flags = _outlier_flags(norms, mark_norms, mark_images, all_norms, 0.2, robust)
            assert [(p.dtype, p.tolist()) for p in points] == [(p.dtype, p.tolist()) for p in flag_points(norms, 0.2)]
            assert flags == flag_images(mark_norms, 0.2, robust)
