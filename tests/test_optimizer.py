"""graphcal's batch LM / Gauss-Newton (graphcal/engine/optimizer.py) against gtsam's optimisers over the per-image
factors."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import _bounds as bounds
import gtsam
import numpy as np
import pytest
from _scenes import perturb

from graphcal.engine import (
    X_KEY,
    Z_KEY,
    EngineChoice,
    MarksTerm,
    PoseObservationsTerm,
    PoseUnknown,
    RobotMarksTerm,
    SolveInput,
    StopRule,
    prepare,
    solve,
)
from graphcal.engine.optimizer import BatchOptimizer, DenseLinearization, LMParams
from graphcal.errors import InputError
from graphcal.pose import PoseType, matrix_to_pose_params, pose_params_to_matrix
from graphcal.problem import RobotChain
from graphcal.synthetic import make_scene

# (held parameters of X, of Z): both free (Pose3 variables), some held (reduced vectors), X constant.
HELD = {
    "free": (frozenset(), frozenset()),
    "reduced": (frozenset({2, 4}), frozenset({0, 5})),
    "constant": (frozenset(range(6)), frozenset()),
}


def _unknown(name, truth, held, rng, deg, mm, code=0):
    """An unknown started ``deg`` / ``mm`` off the truth in its free parameters; held ones at the truth."""
    pose_type = PoseType.from_code(code)
    params = matrix_to_pose_params(perturb(truth, deg, mm, rng), pose_type)
    true_params = matrix_to_pose_params(truth, pose_type)
    params[list(held)] = true_params[list(held)]
    return PoseUnknown(name, pose_params_to_matrix(params, pose_type), pose_type, held, start_params=params)


class _Case:
    """A plain problem of a synthetic scene: its marks (and pose observations) as fresh terms for each solve."""

    def __init__(self, camera, middles, points, pixels, x, z, pixel_sigma, poses=None):
        self.camera, self.middles, self.points, self.pixels = camera, middles, points, pixels
        self.x, self.z, self.pixel_sigma, self.poses = x, z, pixel_sigma, poses

    def terms(self) -> list:
        out = [MarksTerm(self.camera, self.middles, self.points, self.pixels, self.pixel_sigma)]
        if self.poses:
            out.append(PoseObservationsTerm(*self.poses))
        return out

    def input(self, optimizer="lm", engine="auto", terms=None) -> SolveInput:
        choice = EngineChoice(optimizer, engine, handle_degeneracy=False)
        return SolveInput((self.x, self.z), self.terms() if terms is None else terms, StopRule(), choice)

    def solve(self, **choice):
        return solve(self.input(**choice))

    def repeated_view(self, count: int) -> _Case:
        """The same problem with the first view repeated ``count`` times."""
        return _Case(
            self.camera,
            np.repeat(self.middles[:1], count, axis=0),
            [self.points[0]] * count,
            [self.pixels[0]] * count,
            self.x,
            self.z,
            self.pixel_sigma,
        )


def _case(setup, held="free", deg=5.0, mm=20.0, num_images=12, pose_images=0, seed=4) -> _Case:
    """A synthetic scene's plain problem; the last ``pose_images`` images give pose observations."""
    scene = make_scene(setup, num_images=num_images, pixel_noise=0.3, seed=seed)
    p = scene.problem
    rng = np.random.default_rng(seed + 100)
    x_name, z_name = p.unknown_names
    x = _unknown(x_name, scene.truth[x_name], HELD[held][0], rng, deg, mm)
    z = _unknown(z_name, scene.truth[z_name], HELD[held][1], rng, deg, mm, code=2)
    k = num_images - pose_images
    obs = p.observations
    poses = None
    if pose_images:
        measured = np.array([perturb(c, 0.05, 0.2, rng) for c in scene.cam_H_cal[k:]])
        poses = (p.chain_middles[k:], measured, 1e-3, 5e-4)
    return _Case(
        p.camera, p.chain_middles[:k], [o.points_cal for o in obs[:k]], [o.pixels for o in obs[:k]], x, z, 0.3, poses
    )


def _graph_and_problem(case: _Case):
    """The per-image factor graph, start values and the batch problem for the same data (as solve builds them)."""
    prep = prepare(case.input())
    return prep.graph(), prep.values, prep.plain


def _variables(values, x, z) -> np.ndarray:
    """X's and Z's matrices side by side (the constant's start for a constant)."""
    return np.hstack([x.matrix(x.values_at(values, X_KEY)), z.matrix(z.values_at(values, Z_KEY))])


# ------------------------------------------------------------------------------------------------- same minimum
@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("held", list(HELD))
@pytest.mark.parametrize("pose_images", [0, 3])
def test_batch_and_gtsam_lm_reach_the_same_minimum(setup, held, pose_images):
    case = _case(setup, held, pose_images=pose_images)
    batch = case.solve()  # engine 'auto': the batch optimiser for this plain problem
    ref = case.solve(engine="gtsam")
    assert ref.converged and batch.converged
    assert batch.iterations == ref.iterations
    assert batch.stop_reason == ref.stop_reason
    # In step from the same start (same iterations): the iterates differ by n eps kappa(H) (tests/_bounds.py).
    step = bounds.iterates(batch.num_residuals, batch.information)
    assert batch.cost == pytest.approx(ref.cost, rel=bounds.converged_cost(batch.num_residuals), abs=0)
    scale = max(1.0, np.max(np.abs(batch.x_matrix)), np.max(np.abs(batch.z_matrix)))
    np.testing.assert_allclose(batch.x_matrix, ref.x_matrix, rtol=0, atol=step * scale)
    np.testing.assert_allclose(batch.z_matrix, ref.z_matrix, rtol=0, atol=step * scale)
    np.testing.assert_allclose(batch.history_pixels, ref.history_pixels, rtol=step)
    if held == "constant":
        np.testing.assert_array_equal(batch.x_matrix, case.x.start)  # a constant does not move


# (setup, held, start offset deg, mm, whether LM rejects a trial step on the way; checked by the test)
STEP_CASES = [
    ("moving", "free", 25.0, 80.0, False),
    ("moving", "reduced", 25.0, 80.0, False),
    ("moving", "constant", 25.0, 80.0, False),
    ("stationary", "free", 25.0, 80.0, True),
    ("stationary", "free", 40.0, 150.0, True),
    ("stationary", "reduced", 40.0, 150.0, True),
    ("stationary", "constant", 25.0, 80.0, False),
]


@pytest.mark.parametrize("setup, held, deg, mm, rejects", STEP_CASES)
def test_each_lm_iteration_matches_gtsam(setup, held, deg, mm, rejects):
    """Step by step, until converged: the same values, error, lambda (so the same trials) as gtsam's LM.

    (At the minimum a step's cost change, ~1e-15 of the cost, is below the rounding of the cost itself (two sums
    in a different order), so whether a trial is accepted there is down to rounding in either engine.)
    """
    case = _case(setup, held, deg=deg, mm=mm)
    graph, values, problem = _graph_and_problem(case)
    x, z = case.x, case.z
    ours = BatchOptimizer(problem, values)
    ref = gtsam.LevenbergMarquardtOptimizer(graph, values, LMParams().to_gtsam())
    n = sum(term.num_residuals for term in prepare(case.input()).terms)
    assert ours.error() == pytest.approx(ref.error(), rel=2 * bounds.summation(n))  # the same values, two sums
    h0, _ = problem.normal_equations(values)
    step = bounds.iterates(n, h0)  # in step: n eps kappa(H) (tests/_bounds.py)
    rejected, steps = 0, 0
    while steps < 30:
        h, g = problem.normal_equations(ours.values())
        if g @ np.linalg.solve(h, g) <= 1e-12 * 2.0 * ours.error():
            break  # converged: a Gauss-Newton step predicts next to nothing, and the cost's rounding decides from here
        before = ours.lambda_()
        ours.iterate()
        ref.iterate()
        steps += 1
        rejected += ours.lambda_() >= before  # an accepted first trial divides lambda by 10
        assert ours.lambda_() == pytest.approx(ref.lambda_(), rel=1e-12)
        assert ours.iterations() == ref.iterations() == steps
        # (Far from the minimum the cost is steep: rounding in the two solvers' steps shows, first order.)
        assert ours.error() == pytest.approx(ref.error(), rel=step)
        np.testing.assert_allclose(_variables(ours.values(), x, z), _variables(ref.values(), x, z), rtol=0, atol=step)
    assert ours.error() == pytest.approx(ref.error(), rel=bounds.converged_cost(n))  # converged: the same minimum
    assert 3 <= steps < 30
    assert (rejected > 0) == rejects


# ------------------------------------------------------------------------------------------------- linearisation
@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("held", list(HELD))
@pytest.mark.parametrize("pose_images", [0, 3])
def test_normal_equations_equal_gtsam_linearisation_of_the_factor_graph(setup, held, pose_images):
    case = _case(setup, held, pose_images=pose_images)
    graph, values, problem = _graph_and_problem(case)
    h, g = problem.normal_equations(values)
    ordering = gtsam.Ordering()
    for key, _ in problem.blocks:
        ordering.push_back(key)
    # gtsam's negative log-likelihood is 0.5 x^T H x - eta^T x + c: eta = -J^T r.
    h_ref, eta = graph.linearize(values).hessian(ordering)
    assert h.shape == h_ref.shape == (sum(d for _, d in problem.blocks),) * 2
    np.testing.assert_allclose(h, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())
    np.testing.assert_allclose(g, -eta.ravel(), rtol=1e-9, atol=1e-9 * np.abs(eta).max())
    assert problem.cost(values) == pytest.approx(2.0 * graph.error(values), rel=1e-12)


# ------------------------------------------------------------------------------------------------- Gauss-Newton
@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("held", list(HELD))
def test_gauss_newton_through_both_engines_agrees(setup, held):
    case = _case(setup, held)
    batch = case.solve(optimizer="gauss-newton")
    ref = case.solve(optimizer="gauss-newton", engine="gtsam")
    assert batch.converged and ref.converged
    assert batch.iterations == ref.iterations
    step = bounds.iterates(batch.num_residuals, batch.information)  # (in step: tests/_bounds.py)
    assert batch.cost == pytest.approx(ref.cost, rel=bounds.converged_cost(batch.num_residuals), abs=0)
    scale = max(1.0, np.max(np.abs(batch.x_matrix)), np.max(np.abs(batch.z_matrix)))
    np.testing.assert_allclose(batch.x_matrix, ref.x_matrix, rtol=0, atol=step * scale)
    np.testing.assert_allclose(batch.z_matrix, ref.z_matrix, rtol=0, atol=step * scale)


def test_gauss_newton_takes_the_full_step():
    """One step lands where H delta = -g says, retracted by gtsam (even if the cost went up, it is accepted)."""
    case = _case("moving", deg=25.0, mm=80.0)
    _, values, problem = _graph_and_problem(case)
    h, g = problem.normal_equations(values)
    delta = np.linalg.solve(h, -g)
    opt = BatchOptimizer(problem, values, "gauss-newton")
    opt.iterate()
    vv = gtsam.VectorValues()
    vv.insert(X_KEY, delta[:6])
    vv.insert(Z_KEY, delta[6:])
    x, z = case.x, case.z
    np.testing.assert_allclose(_variables(opt.values(), x, z), _variables(values.retract(vv), x, z), atol=1e-12)
    assert opt.iterations() == 1


def test_gauss_newton_on_a_singular_system_raises_in_both_engines():
    """One view repeated: X and Z are not separable. gtsam raises on the indeterminant system; so does the batch."""
    same = _case("moving", num_images=6).repeated_view(6)
    for engine in ("auto", "gtsam"):
        with pytest.raises(RuntimeError, match="(?i)indetermin"):
            same.solve(optimizer="gauss-newton", engine=engine)


# ------------------------------------------------------------------------------------------------- LM behaviour
def test_lm_cost_never_increases_and_far_start_converges():
    """From a start so far off that LM rejects trial steps (lambda goes up), it reaches the near start's minimum."""
    near = _case("stationary").solve()
    far_case = _case("stationary", deg=25.0, mm=80.0)
    _, values, problem = _graph_and_problem(far_case)
    opt = BatchOptimizer(problem, values)
    errors, lambdas = [opt.error()], [opt.lambda_()]
    for _ in range(12):
        opt.iterate()
        errors.append(opt.error())
        lambdas.append(opt.lambda_())
    assert np.all(np.diff(errors) <= 0)
    assert lambdas[2] > lambdas[1], "the second iteration was meant to reject trial steps"
    x, z = far_case.x, far_case.z
    assert 2.0 * errors[-1] == pytest.approx(near.cost, rel=1e-12)
    np.testing.assert_allclose(_variables(opt.values(), x, z), np.hstack([near.x_matrix, near.z_matrix]), atol=1e-10)
    far = far_case.solve()
    assert far.converged and far.cost == pytest.approx(near.cost, rel=1e-12)
    assert np.all(np.diff(far.history_pixels) <= 0)


def test_lm_gives_up_without_moving_when_lambda_reaches_its_bound():
    """Where LM needs lambda 0.1 (second step of the far start above), a cap of 5e-5 makes both engines give up."""
    graph, values, problem = _graph_and_problem(_case("stationary", deg=25.0, mm=80.0))
    first = BatchOptimizer(problem, values)
    first.iterate()
    start = first.values()
    params = LMParams(lambda_initial=1e-6, lambda_upper_bound=5e-5)
    ours = BatchOptimizer(problem, start, params=params)
    ref = gtsam.LevenbergMarquardtOptimizer(graph, start, params.to_gtsam())
    error0 = ours.error()
    ours.iterate()
    ref.iterate()
    # Trials at 1e-6 and 1e-5 rejected, lambda 1e-4 is above the cap: the iteration ends where it started.
    assert ours.values() is start and ours.error() == error0 and ours.iterations() == 0
    assert ours.inner_iterations() == 2 and ours.lambda_() == pytest.approx(1e-4)
    assert ref.values().equals(start, 0.0) and ref.iterations() == 0 and ref.lambda_() == pytest.approx(1e-4)
    assert ref.error() == pytest.approx(error0, rel=1e-12)


class _Toy:
    """A made-up problem in one Vector variable (key 7) at 0: ``cost(v)`` and fixed normal equations ``h``, ``g``."""

    blocks = ((7, 2),)

    def __init__(self, cost, h, g):
        self._cost, self.h, self.g = cost, np.asarray(h, dtype=float), np.asarray(g, dtype=float)

    def cost(self, values) -> float:
        return float(self._cost(values.atVector(7)))

    def normal_equations(self, values):
        return self.h, self.g

    def linearize(self, values):
        return DenseLinearization(self.h, self.g, self.blocks)

    def optimizer(self, **params) -> BatchOptimizer:
        values = gtsam.Values()
        values.insert(7, np.zeros(2))
        return BatchOptimizer(self, values, params=LMParams(**params))


def test_lm_raises_lambda_when_the_damped_system_cannot_be_solved():
    # H + lambda * diag(clamp(diag H)) = diag(1 + lambda, -0.5 + 1e-6 lambda): positive definite from lambda 1e6 on.
    toy = _Toy(lambda v: (v[0] - 1.0) ** 2 + v[1] ** 2, np.diag([1.0, -0.5]), [-1.0, 0.0])
    opt = toy.optimizer()
    opt.iterate()
    # Trials at 1e-5 ... 1e5 fail (11), the 12th at 1e6 is solved and accepted.
    assert opt.inner_iterations() == 12 and opt.iterations() == 1
    assert opt.lambda_() == pytest.approx(1e5, rel=1e-9)
    np.testing.assert_allclose(opt.values().atVector(7), [1.0 / (1.0 + 1e6), 0.0], rtol=1e-9)


def test_lm_rejects_a_decrease_far_below_the_linear_prediction():
    """Fidelity (actual / predicted decrease) 2e-4 < min_model_fidelity: rejected although the cost decreased."""
    # The model predicts (v0 - 1)^2: a full step to v0 ~ 1. Beyond v0 = 0.99999 the cost is 0.9998 higher.
    toy = _Toy(lambda v: (v[0] - 1.0) ** 2 + (0.9998 if v[0] > 0.99999 else 0.0), np.eye(2), [-1.0, 0.0])
    opt = toy.optimizer()
    opt.iterate()
    # lambda 1e-5: v0 = 1 / (1 + 1e-5) > 0.99999, cost 1 -> 0.9998, rejected; 1e-4: v0 < 0.99999, accepted.
    assert opt.inner_iterations() == 2 and opt.iterations() == 1
    assert opt.lambda_() == pytest.approx(1e-5, rel=1e-9)
    np.testing.assert_allclose(opt.values().atVector(7), [1.0 / (1.0 + 1e-4), 0.0], rtol=1e-12)


def test_lm_ignores_a_linear_decrease_below_rounding_of_the_cost():
    """A linear decrease below eps * cost cannot be told from rounding: no step is taken, whatever the cost says."""
    # Predicted decrease ~5e-21 on a cost of 1; the cost claims 1e-12 less anywhere but at the start.
    toy = _Toy(lambda v: 1.0 - (1e-12 if v.any() else 0.0), np.eye(2), [-1e-10, 0.0])
    opt = toy.optimizer(lambda_upper_bound=5e-3)
    opt.iterate()
    assert opt.iterations() == 0 and opt.inner_iterations() == 3  # 1e-5, 1e-4, 1e-3 rejected; 1e-2 > 5e-3: give up
    np.testing.assert_array_equal(opt.values().atVector(7), [0.0, 0.0])


# ------------------------------------------------------------------------------------------------- settings
def test_lm_params_match_gtsams_where_python_cannot_set_them():
    """minModelFidelity, minDiagonal and maxDiagonal have no setter in gtsam's wrapper: its defaults must be ours."""
    text = str(LMParams().to_gtsam())

    def value(name):
        return float(re.search(rf"{name}:\s*(\S+)", text).group(1))

    p = LMParams()
    assert value("minModelFidelity") == p.min_model_fidelity
    assert value("minDiagonal") == p.min_diagonal
    assert value("maxDiagonal") == p.max_diagonal
    assert value("lambdaInitial") == p.lambda_initial and value("lambdaUpperBound") == p.lambda_upper_bound
    assert value("diagonalDamping") == 1


def test_engine_argument():
    case = _case("moving", num_images=6)
    with pytest.raises(InputError, match="engine"):
        case.solve(engine="scipy")
    chain = RobotChain("moving", np.linalg.inv(case.middles))
    robot = RobotMarksTerm(case.camera, chain, case.points, case.pixels, 1e-3, 1e-4, case.pixel_sigma)  # general
    with pytest.raises(InputError, match="engine"):
        solve(case.input(engine="batch", terms=[robot]))


# ------------------------------------------------------------------------------------------------- general problem
def _general_problems():
    """calibrate() arguments for the three kinds of general problem: robot-pose variables, intrinsics, extension."""
    from _scenes import exp_so3

    from graphcal.cameras import DivisionCamera
    from graphcal.extensions import PointSensor
    from graphcal.problem import HandEyeProblem

    out = {}
    for setup in ("moving", "stationary"):
        scene = make_scene(setup, num_images=15, pixel_noise=0.2, seed=21)
        rng = np.random.default_rng(5)
        robot = scene.problem.base_H_tool.copy()
        for h in robot:
            h[:3, :3] = h[:3, :3] @ exp_so3(rng.normal(0, np.radians(0.1), 3))
            h[:3, 3] += rng.normal(0, 0.001, 3)
        p = HandEyeProblem(setup, scene.problem.camera, scene.problem.observations, robot)
        out[f"robot noise, {setup}"] = (p, {"robot_noise": (np.radians(0.1), 0.001), "estimate_robot_noise": True})
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=22)
    c = scene.problem.camera
    wrong = DivisionCamera(
        focus=c.focus * 1.01,
        kappa=c.kappa * 0.9,
        sx=c.sx,
        sy=c.sy,
        cx=c.cx + 3,
        cy=c.cy - 2,
        width=c.width,
        height=c.height,
    )
    p = HandEyeProblem("moving", wrong, scene.problem.observations, scene.problem.base_H_tool)
    out["intrinsics"] = (p, {"refine_intrinsics": True})
    sensor_truth = scene.truth["cam_H_tool"].copy()
    sensor_truth[:3, 3] += [0.02, 0.0, 0.01]
    pts = [o.points_cal for o in scene.problem.observations]
    meas = [
        o.points_cal @ (sensor_truth @ np.linalg.inv(scene.truth["cam_H_tool"]) @ cc)[:3, :3].T
        + (sensor_truth @ np.linalg.inv(scene.truth["cam_H_tool"]) @ cc)[:3, 3]
        for o, cc in zip(scene.problem.observations, scene.cam_H_cal)
    ]
    sensor = PointSensor("s_H_tool", pts, meas, perturb(sensor_truth, 3.0, 10.0, np.random.default_rng(2)), sigma=1e-3)
    out["extension"] = (scene.problem, {"extensions": [sensor]})
    return out


def _converged_spread(result, tolerance: float = 1e-12) -> dict:
    """How far apart two engines' converged results may lie when their iterates differ only by rounding.

    The engines sum the same residuals in other orders (gtsam's sparse elimination, graphcal's dense normal
    equations), so their iterates differ by rounding amplified by the system's condition (n eps kappa: 1e-16 x
    1e3 terms x up to 1e8 here, with robot poses as variables) and their last iterations, decided at the stop
    threshold, may differ. What bounds the difference is the stop rule: each stops when an iteration lowers the
    cost by at most ``tolerance`` of itself, and LM converging at least linearly with rate <= 1/2 leaves at most that
    much, so each lies within an excess cost ``e = tolerance * cost`` of the minimum: ``delta^T H delta <= e`` in
    whitened units. Hence, for both engines (twice the distance of one):

    - a parameter differs by at most ``2 sqrt(e) sigma_i`` (``sigma_i^2`` the diagonal of ``H^-1``, the covariance
      with the declared pixel sigma); a rotation matrix entry by ``sqrt(2)`` times its rotation angle's bound;
    - a partial cost ``c_part`` (pixels, robot poses), whose gradient at the minimum is not zero, by at most
      ``2 sqrt(c_part e)``, i.e. its RMS by ``2 sqrt(e / c_part)`` relative (half the cost's relative change, for
      two engines).

    On AMD EPYC the start RMS of the last noise round differed by 1.4e-8 relative, on this Intel VM the final one
    by 5e-10; both bounds are ~2e-6 for these problems.
    """
    excess = tolerance * result.iteration_stats[-1].cost
    points = sum(len(r) for r in result.residuals)
    pixel_cost = points * (result.history_pixels[-1] / result.covariance.pixel_sigma) ** 2
    sd = np.sqrt(np.diag(result.covariance.tangent))
    out = {"rms": 2 * math.sqrt(excess / pixel_cost), "excess": excess}
    for k, name in enumerate(result.covariance.names):  # per pose: [rot (3), trans (3)] in the tangent
        rot, trans = np.linalg.norm(sd[6 * k : 6 * k + 3]), np.linalg.norm(sd[6 * k + 3 : 6 * k + 6])
        out[name] = (2 * math.sqrt(2 * excess) * rot, 2 * math.sqrt(excess) * trans)
    out["intrinsics"] = 2 * math.sqrt(excess) * sd[12:]
    out["robot"] = 2 * math.sqrt(excess / max(result.iteration_stats[-1].cost - pixel_cost, 1e-300))
    return out


def _close_poses(a: np.ndarray, b: np.ndarray, rot_bound: float, trans_bound: float, what: str) -> None:
    assert np.max(np.abs(a[:3, :3] - b[:3, :3])) <= rot_bound, (what, np.max(np.abs(a[:3, :3] - b[:3, :3])), rot_bound)
    assert np.max(np.abs(a[:3, 3] - b[:3, 3])) <= trans_bound, (what, np.max(np.abs(a[:3, 3] - b[:3, 3])), trans_bound)


@pytest.mark.parametrize("name", list(_general_problems()))
def test_general_problem_graph_lm_reaches_gtsams_minimum(name, monkeypatch):
    """The general problem runs graphcal's LM on gtsam's linearisation of the graph; gtsam's LM gives the same
    minimum, within what the stop rule leaves open (:func:`_converged_spread`)."""
    import graphcal.fitting as fitting
    from graphcal.calibration import calibrate

    problem, kwargs = _general_problems()[name]
    ours = calibrate(problem, pixel_sigma=0.2, **kwargs)
    with_gtsam = lambda inp: solve(replace(inp, engine=replace(inp.engine, engine="gtsam")))  # noqa: E731
    monkeypatch.setattr(fitting, "solve", with_gtsam)  # (the module whose fits call the engine)
    ref = calibrate(problem, pixel_sigma=0.2, **kwargs)
    assert ours.converged and ref.converged
    assert ours.covariance.scale == "declared"  # (the bounds need H^-1 itself, unscaled)
    # A last decrease at the threshold may need one iteration more on another CPU or BLAS.
    assert abs(ours.iterations - ref.iterations) <= 1
    spread = _converged_spread(ours)
    for frame in ours.poses:
        _close_poses(ours.poses[frame], ref.poses[frame], *spread[frame], frame)
    # The start (the values both start from, or the previous noise round's minimum) and the final RMS.
    for k in (0, -1):
        assert ours.history_pixels[k] == pytest.approx(ref.history_pixels[k], rel=spread["rms"], abs=0), k
    if "robot" in name:
        # The noise is estimated from the squared corrections of the robot poses: a partial cost, as above.
        assert ours.robot_noise.rotation_sigma == pytest.approx(ref.robot_noise.rotation_sigma, rel=spread["robot"])
        assert ours.robot_noise.translation_sigma == pytest.approx(
            ref.robot_noise.translation_sigma, rel=spread["robot"]
        )
    if name == "intrinsics":
        for (k, v), bound in zip(ours.refined_intrinsics.refined.items(), spread["intrinsics"]):
            assert abs(v - ref.refined_intrinsics.refined[k]) <= bound, (k, v, ref.refined_intrinsics.refined[k])
    if name == "extension":
        sensor, other = ours.extensions["s_H_tool"], ref.extensions["s_H_tool"]
        sd = np.sqrt(np.diag(sensor["pose_covariance"]))  # [rot (3), trans (3)], the sensor's sigma 1 mm
        bound = 2 * math.sqrt(spread["excess"])
        _close_poses(
            sensor["pose"],
            other["pose"],
            math.sqrt(2) * bound * np.linalg.norm(sd[:3]),
            bound * np.linalg.norm(sd[3:]),
            "s_H_tool",
        )


def test_graph_linearization_is_gtsams_dense_system():
    """GraphLinearization's diagonal, damped step and linear decrease against gtsam's dense Hessian of the graph."""
    from graphcal.calibration import start_values
    from graphcal.engine.optimizer import GraphLinearization

    problem, kwargs = _general_problems()["robot noise, moving"]
    starts = start_values(problem)
    unknowns = [PoseUnknown(name, starts[name], PoseType()) for name in problem.unknown_names]
    obs = problem.observations
    robot = RobotMarksTerm(
        problem.camera, problem.chain, [o.points_cal for o in obs], [o.pixels for o in obs], *kwargs["robot_noise"], 0.2
    )
    solution = solve(SolveInput(unknowns, [robot]))
    graph, values = solution.graph, solution.values
    # Away from the minimum, so that the step is not ~0.
    moved = values.retract(_zero_except(values, X_KEY, np.array([0.01, -0.02, 0.01, 0.003, 0.002, -0.004])))
    lin = graph.linearize(moved)
    zero = moved.zeroVectors()
    keys = list(moved.keys())
    dims = {k: zero.at(k).size for k in keys}
    ordering = gtsam.Ordering()
    for k in keys:
        ordering.push_back(k)
    h, eta = lin.hessian(ordering)  # eta = -J^T r
    model = GraphLinearization(lin, dims)
    np.testing.assert_allclose(model.diagonal(), np.diag(h), rtol=1e-10)
    damping = 1e-3 * np.clip(np.diag(h), 1e-6, 1e32)
    delta, change = model.step(damping)
    ref = np.linalg.solve(h + np.diag(damping), eta)
    got = np.concatenate([delta.at(k) for k in keys])
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    assert change == pytest.approx(float(eta @ ref) - 0.5 * float(ref @ h @ ref), rel=1e-7)
    assert change > 0


def _zero_except(values, key, vec):
    zero, out = values.zeroVectors(), gtsam.VectorValues()
    for k in values.keys():
        out.insert(k, vec if k == key else zero.at(k))
    return out
