"""The solve's changes of session 11 (issue 17, branch s11-solve): the loop's last iteration, the kept evaluation and
the closed-form start's rotations.

* When an LM trial replaces a complete evaluation of the plain batch (a linearisation point, its rows and distances
  done), the batch keeps that evaluation; when the loop asks at that point again (the trials were rejected), it is
  restored instead of evaluated anew: the same arrays, bit for bit, as a new evaluation there.
* When the stop rule's Gauss-Newton decrement is at most half the tolerance times the cost, the next iteration
  settles whatever it does, and LM's first trial decides it (``BatchOptimizer.iterate(single_trial=True)``): where
  the former rule's further trials took a step of rounding size, the result differs from the former one by that
  step. The bound tested: the difference ``e`` (X then Z, gtsam tangents) has ``e^T H e <= 0.5 tol cost`` (``H``
  the information at the former result: the decrement's own bound, the cost decrease a full step could still
  bring), with a 1 % margin for the model's curvature; the iteration counts, stop reasons and convergence are
  the same, and the information (the covariance's inverse) agrees within 1e-6 of its largest entry (the
  linearisation point moves by that step: measured up to 5e-9 relative in the sigmas on 62 synthetic scenes,
  docs/benchmarks.md, s11-solve).
"""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from graphcal import PinholeCamera
from graphcal.engine import PoseUnknown, SolveInput, StopRule, Unknowns, solve
from graphcal.engine.optimizer import BatchOptimizer
from graphcal.engine.terms.marks import MarksTerm
from graphcal.errors import InputError
from graphcal.initialize import _nearest_rotation
from graphcal.pose import PoseType, project_to_rotation
from graphcal.synthetic import make_scene

_PINHOLE = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]]), np.zeros(5), 1280, 1024)


def _term_and_start(setup, camera, num_images, seed, far=False):
    scene = make_scene(setup, camera=camera, num_images=num_images, seed=seed)
    problem = scene.problem
    points = [o.points_cal for o in problem.observations]
    pixels = [o.pixels for o in problem.observations]
    x_name, z_name = problem.unknown_names
    # (a start off the truth by a few mrad and mm: the loop takes a few iterations)
    scale = 20.0 if far else 1.0  # (far: 0.5 rad and 10 cm off: LM rejects trials before the last iteration)
    off = gtsam.Pose3(
        gtsam.Rot3.Expmap(scale * np.array([0.01, -0.02, 0.015])), scale * np.array([0.004, -0.003, 0.002])
    )
    off = off.matrix()
    start = {n: scene.truth[n] @ off for n in (x_name, z_name)}
    term = MarksTerm(problem.camera, problem.chain_middles, points, pixels, 0.2)
    return term, (PoseUnknown(x_name, start[x_name], PoseType()), PoseUnknown(z_name, start[z_name], PoseType()))


def _arrays(batch) -> dict:
    out = {}
    for name, value in vars(batch).items():
        if isinstance(value, np.ndarray):
            out[name] = value.tobytes()
        elif isinstance(value, tuple) and value and all(isinstance(v, np.ndarray) for v in value):
            out[name] = tuple(v.tobytes() for v in value)
    return out


@pytest.mark.parametrize("camera", ["pinhole", "division"])
def test_a_rejected_trial_gives_back_the_kept_evaluation_bit_for_bit(camera):
    cam = _PINHOLE if camera == "pinhole" else None
    kept_term, unknowns = _term_and_start("moving", cam, 12, 3)
    new_term, _ = _term_and_start("moving", cam, 12, 3)
    bound = Unknowns(*unknowns)
    kept_term.bind(bound)
    new_term.bind(bound)
    kept, new = kept_term.batch, new_term.batch
    x, z = gtsam.Pose3(unknowns[0].start), gtsam.Pose3(unknowns[1].start)
    kept.ensure(x, z, True)
    assert kept.sight_sq.size  # (the distances: a complete evaluation, as the loop leaves it after measuring a step)
    kept.ensure(x.retract(np.full(6, 1e-3)), z, False)  # an LM trial elsewhere (cost only)
    kept.ensure(x.retract(np.full(6, 1e-4)), z, False)  # another (the kept evaluation stays the first's)
    assert kept._kept is not None and kept._pending is not None
    kept.ensure(x, z, False)  # the loop's measurement at the point that did not move
    assert kept._kept is None and kept._pending is None
    kept.ensure(x, z, True)  # the information there: a cache hit
    new.ensure(x, z, True)
    assert new.sight_sq.size
    assert _arrays(kept) == _arrays(new)
    for a, b in zip(kept.normal_equations(), new.normal_equations()):
        assert a.tobytes() == b.tobytes()


def test_new_weights_drop_the_kept_evaluation():
    term, unknowns = _term_and_start("moving", _PINHOLE, 8, 1)
    term.bind(Unknowns(*unknowns))
    batch = term.batch
    x, z = gtsam.Pose3(unknowns[0].start), gtsam.Pose3(unknowns[1].start)
    batch.ensure(x, z, True)
    assert batch.sight_sq.size
    batch.ensure(x.retract(np.full(6, 1e-3)), z, False)
    assert batch._kept is not None
    batch.set_point_weights(np.full(batch.mask.shape, 0.5))
    assert batch._kept is None  # (its residuals were weighted by the former weights)
    batch.ensure(x, z, True)
    assert float(np.add.reduce(batch.sq_norms)) > 0 and batch._pending is None


def _solve(term, unknowns, every_trial: bool, monkeypatch):
    trials = []
    original = BatchOptimizer.iterate

    def iterate(self, single_trial=False):
        before = self.inner_iterations()
        original(self, single_trial=single_trial and not every_trial)
        trials.append(self.inner_iterations() - before)

    with monkeypatch.context() as m:
        m.setattr(BatchOptimizer, "iterate", iterate)
        solution = solve(SolveInput(unknowns, (term,), StopRule()))
    return solution, trials


_SCENES = [(setup, camera, n, seed, False) for setup in ("moving", "stationary") for camera in ("pinhole", "division")
           for n, seed in ((8, 0), (8, 1), (20, 0), (20, 1), (20, 11))]  # fmt: skip
_SCENES += [("stationary", "pinhole", 12, 1, True), ("stationary", "division", 12, 2, True)]


def test_the_last_iteration_s_single_trial_moves_the_result_within_the_decrement(monkeypatch):
    saved, rejected_before_the_end = 0, 0
    for setup, camera, n, seed, far in _SCENES:
        cam = _PINHOLE if camera == "pinhole" else None
        (t1, unknowns), (t2, _) = (_term_and_start(setup, cam, n, seed, far) for _ in range(2))
        former, former_trials = _solve(t1, unknowns, True, monkeypatch)
        now, now_trials = _solve(t2, unknowns, False, monkeypatch)
        label = (setup, camera, n, seed, far)
        assert (now.iterations, now.stop_reason, now.converged) == (
            former.iterations,
            former.stop_reason,
            former.converged,
        ), label
        assert now_trials[:-1] == former_trials[:-1] and now_trials[-1] <= former_trials[-1], label
        saved += former_trials[-1] - now_trials[-1]
        rejected_before_the_end += sum(k > 1 for k in former_trials[:-1])
        e = np.concatenate(
            [
                gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(a) @ b))
                for a, b in ((former.x_matrix, now.x_matrix), (former.z_matrix, now.z_matrix))
            ]
        )
        moved = float(e @ former.information @ e)
        assert moved <= 1.01 * 0.5 * StopRule().relative_tolerance * former.cost, label
        scale = np.abs(former.information).max()
        assert np.abs(now.information - former.information).max() <= 1e-6 * scale, label
        assert abs(now.cost - former.cost) <= 0.5 * StopRule().relative_tolerance * former.cost, label
    assert saved > 0  # (the scenes include last iterations whose first trial LM rejected)
    assert rejected_before_the_end > 0  # (and iterations before the last with rejected trials: LM's search there)


def test_the_closed_form_s_nearest_rotation_is_project_to_rotation_bit_for_bit():
    """The closed-form start's projection onto the rotations without the checks and wrappers (session 11): the
    same bits on matrices near rotations, near reflections (the other product) and noisy ones; a NaN entry gets
    project_to_rotation's error."""
    rng = np.random.default_rng(7)
    for k in range(300):
        r = gtsam.Rot3.Expmap(rng.normal(0, 2.0, 3)).matrix() * rng.uniform(0.5, 2.0)
        m = r + rng.normal(0, 10.0 ** rng.uniform(-8, -1), (3, 3))
        if k % 3 == 0:
            m = -m  # (a reflection: det(U V^T) = -1)
        assert _nearest_rotation(m).tobytes() == project_to_rotation(m).tobytes()
    bad = np.eye(3)
    bad[1, 2] = np.nan
    with pytest.raises(InputError, match="finite"):
        _nearest_rotation(bad)


def test_a_finished_solve_keeps_no_former_evaluation():
    """The kept evaluation lives only while LM searches: after an accepted step's rows, or once given back, none is
    held (a solve's terms stay with its result; at 1000 images an evaluation is megabytes)."""
    for setup, seed in (("moving", 11), ("stationary", 2), ("moving", 0)):
        term, unknowns = _term_and_start(setup, _PINHOLE, 20, seed)
        solve(SolveInput(unknowns, (term,), StopRule()))
        assert term.batch._kept is None and term.batch._pending is None
