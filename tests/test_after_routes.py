"""The routes after the solve that session 11 (branch s11-after) changed, against the former ones kept or patched back.

* ``ChainBatch.own_fits`` from the gross-mark screen's poses stops at a step below 1e-11 instead of 1e-12 (one
  evaluation at the benchmark's 20 images instead of two; from the chain, where the floor may weight a later solve,
  still 1e-12). Gauss-Newton converges linearly (each step 0.03-0.3 times the one before on the benchmark's scene
  and the ten real sets), so the fits end within about 3e-12 of their minimum. Bound: the poses within 1e-11 (rad,
  length unit) of the fits run to 1e-14, the floors within 1e-12 relative.
* The camera-alone test's Gram matrices are those of the own fits' last linearisation (the rows their batch kept,
  at the poses their last step started from) instead of an evaluation at the fitted poses: the plate pose is
  eliminated, so the statistic does not follow that step.
* The camera-in-chain test's marks information over the poses is the fit's own (``MarksFit.marks_information``,
  the same sum from the compressed systems) where every image is kept.
* The moving camera's robot map ``Ad(C_i) (-Ad(inv(Z) T_i))`` is ``-Ad(X)`` (exact in exact arithmetic). Bound: within
  1e-14 of the map's largest entry; the stationary camera's the former bytes.
* ``pinhole_parameter_jacobian`` forms the terms two parameters share once: the former function's bytes.

``calibrate()`` with all the former routes patched back, on synthetic scenes of both setups (pixel noise, gross
marks, a per-image error, a refined camera with a per-image error, Huber loss, robot noise): the model, every
test's verdict, degrees of freedom and method, every diagnostic's code and message, the budget's summary identical;
the poses within 1e-12 of their largest entry (bit for bit as measured: the solves do not read what moved);
covariances within 1e-9 of their largest entry, the budget's floats within 1e-9 relative; with a refined camera
both within 1e-8 (its sigmas, its parameters' covariance, the base point's error, the covariance shares: measured
3.6e-9, the refined camera's ill-conditioned bread amplifying rounding); the camera-in-chain test within 1e-6
(the bound of tests/test_computed_once.py; measured 7.6e-8), the camera-alone test within 1e-8 (measured 1.7e-10).
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from _scenes import noisy_robot, quiet_calibrate, screen_starts, solution_batch

from graphcal import PinholeCamera, budget, model_choice
from graphcal.cameras import parameter_jacobians
from graphcal.synthetic import make_scene
from graphcal.transforms import adjoints

_K = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
_DIST = np.array([-0.08, 0.05, 0.001, -0.0005, 0.01])


def _former_pinhole_parameter_jacobian(camera, x, y, z, names):
    """graphcal.cameras.parameter_jacobians.pinhole_parameter_jacobian before session 11."""
    zok = z > 0.0
    iz = 1.0 / (z if zok.all() else np.where(zok, z, 1.0))
    xn = x * iz
    yn = y * iz
    r2 = xn * xn + yn * yn
    xy2 = 2.0 * xn * yn
    fx, fy = camera.fx, camera.fy
    out = np.zeros((len(names), 2, xn.size))
    for row, name in enumerate(names):
        px, py = out[row]
        if name in ("fx", "fy"):
            k1, k2, k3, p1, p2 = camera.k1, camera.k2, camera.k3, camera.p1, camera.p2
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            if name == "fx":
                np.multiply(xn, radial, out=px)
                px += p1 * xy2 + p2 * (r2 + 2.0 * xn * xn)
            else:
                np.multiply(yn, radial, out=py)
                py += p1 * (r2 + 2.0 * yn * yn) + p2 * xy2
        elif name == "cx":
            px[:] = 1.0
        elif name == "cy":
            py[:] = 1.0
        elif name in ("k1", "k2", "k3"):
            w = r2 if name == "k1" else r2 * r2 if name == "k2" else r2 * r2 * r2
            np.multiply(xn, fx * w, out=px)
            np.multiply(yn, fy * w, out=py)
        elif name == "p1":
            np.multiply(xy2, fx, out=px)
            np.multiply(r2 + 2.0 * yn * yn, fy, out=py)
        else:
            np.multiply(r2 + 2.0 * xn * xn, fx, out=px)
            np.multiply(xy2, fy, out=py)
    return out


@pytest.mark.parametrize("dist", [np.zeros(5), _DIST, np.array([0.0, 0.0, 0.001, 0.0, 0.0])])
def test_pinhole_parameter_jacobian_is_the_former_bytes(dist):
    camera = PinholeCamera(_K, dist, 1280, 1024)
    rng = np.random.default_rng(4)
    x, y, z = rng.normal(size=500) * 0.1, rng.normal(size=500) * 0.1, rng.uniform(0.2, 0.5, 500)
    z[[3, 7]] = (-0.1, 0.0)  # (behind the camera: the placeholder)
    every = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    for names in (every, every[::-1], ("k3", "fx"), ("p2",), ("cy", "k2", "k3")):
        got = parameter_jacobians.pinhole_parameter_jacobian(camera, x, y, z, names)
        former = _former_pinhole_parameter_jacobian(camera, x, y, z, names)
        assert got.tobytes() == former.tobytes(), names


def _solved_batch(problem):
    """A plain batch of the problem's marks at its calibration, the screen's poses, and the unknowns' values."""
    batch, x, z = solution_batch(problem, quiet_calibrate(problem))
    return batch, screen_starts(problem), (x, z), problem.chain.subset(list(problem.mark_images))


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_own_fits_at_their_step_bound_are_those_run_further(monkeypatch, setup):
    camera = PinholeCamera(_K, _DIST if setup == "stationary" else np.zeros(5), 1280, 1024)
    batch, starts, (x, z), _ = _solved_batch(make_scene(setup, camera=camera, num_images=20, seed=11).problem)
    for start, bound in ((starts, budget._OWN_FIT_STEP_FROM_SCREEN), (None, None)):  # (the screen's poses, the chain)
        poses, floor = batch.own_fits(x, z, start=start, step_bound=bound)
        further, floor_further = batch.own_fits(x, z, iterations=40, start=start, step_bound=1e-14)
        assert np.abs(poses - further).max() <= 1e-11
        assert np.all(np.abs(floor - floor_further) <= 1e-12 * floor_further)


def _former_robot_map(batch, chain, z_value):
    """budget.image_systems' robot map before session 11 (the batch is at the solution: its cache key)."""
    c = batch.chain_matrices(*batch._key)
    return adjoints(c) @ chain.robot_tangent_map(batch.z.matrix(z_value), chain.base_H_tool)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_robot_map_is_the_former_one(setup):
    batch, _, (x, z), chain = _solved_batch(make_scene(setup, num_images=12, seed=5).problem)
    batch.ensure(x, z, True)
    got = budget._robot_map(batch, chain, z)
    former = adjoints(batch.chain_matrices(x, z)) @ chain.robot_tangent_map(batch.z.matrix(z), chain.base_H_tool)
    if setup == "stationary":  # (the former formula, with the batch's own adjoints of the chain: the same bytes)
        assert got.tobytes() == former.tobytes()
    assert np.abs(got - former).max() <= 1e-14 * np.abs(former).max()


def _gross(problem, seed=5, count=4):
    rng = np.random.default_rng(seed)
    obs = list(problem.observations)
    for _ in range(count):
        j = int(rng.integers(len(obs)))
        pixels = obs[j].pixels.copy()
        pixels[int(rng.integers(len(pixels)))] += (25.0, -18.0)
        obs[j] = replace(obs[j], pixels=pixels)
    return replace(problem, observations=tuple(obs))


SCENES = {
    "pinhole, pixel noise (bench/job.py)": (
        lambda: make_scene("moving", camera=PinholeCamera(_K, np.zeros(5), 1280, 1024), num_images=20, seed=11).problem,
        {},
    ),
    "stationary, distortion, gross marks": (
        lambda: _gross(
            make_scene("stationary", camera=PinholeCamera(_K, _DIST, 1280, 1024), num_images=20, seed=4).problem
        ),  # fmt: skip
        {},
    ),
    "per-image error": (lambda: noisy_robot(make_scene("moving", num_images=12, seed=6).problem), {}),
    "refined camera, per-image error": (
        lambda: noisy_robot(make_scene("moving", num_images=15, seed=27).problem, 1e-3),
        {"model": "intrinsics+per-image"},
    ),
    "refined camera, stationary, per-image error": (
        lambda: noisy_robot(
            make_scene("stationary", camera=PinholeCamera(_K, _DIST, 1280, 1024), num_images=20, seed=50).problem, 5e-4
        ),  # fmt: skip
        {"refine_intrinsics": True},
    ),
    "huber": (lambda: _gross(make_scene("moving", num_images=15, seed=2).problem), {"robust": "huber"}),
    "robot noise": (
        lambda: noisy_robot(make_scene("moving", num_images=12, seed=6).problem),
        {"estimate_robot_noise": True},
    ),
}

_REFINED_BOUND = 1e-8  # the budget's floats with a refined camera (module docstring)
_TEST_BOUNDS = {"camera in chain": 1e-6, "camera alone": 1e-8}


def _close(a, b, bound):
    return a == b or abs(a - b) <= bound * max(abs(a), abs(b)) or (np.isnan(a) and np.isnan(b))


@pytest.mark.parametrize("name", list(SCENES))
def test_calibrate_with_the_former_routes_within_the_bounds(monkeypatch, name):
    build, options = SCENES[name]
    problem = build()
    new = quiet_calibrate(problem, **options)
    with monkeypatch.context() as m:
        m.setattr(budget, "_OWN_FIT_STEP_FROM_SCREEN", 1e-12)
        m.setattr(budget, "_robot_map", _former_robot_map)
        m.setattr(model_choice, "_own_gram", lambda batch, systems, model: batch.gram_at_poses(systems.own))
        m.setattr(parameter_jacobians, "pinhole_parameter_jacobian", _former_pinhole_parameter_jacobian)
        old = quiet_calibrate(problem, **options)
    assert new.model == old.model
    for pose in new.unknown_names:
        assert np.abs(new.poses[pose] - old.poses[pose]).max() <= 1e-12 * max(1.0, np.abs(old.poses[pose]).max())
    assert [(d.code, d.message) for d in new.diagnostics] == [(d.code, d.message) for d in old.diagnostics]
    bound = _REFINED_BOUND if old.error_budget.intrinsics else 1e-9
    for field in ("covariance", "pixel_covariance"):
        a, b = getattr(new, field), getattr(old, field)
        if b is not None:
            assert np.abs(a.tangent - b.tangent).max() <= bound * np.abs(b.tangent).max(), field
    budget_new, budget_old = new.error_budget, old.error_budget
    assert budget_new.summary == budget_old.summary
    for f in dataclasses.fields(budget_old):
        a, b = getattr(budget_new, f.name), getattr(budget_old, f.name)
        if f.name == "tests":
            continue
        if isinstance(b, float):
            assert _close(a, b, bound), f.name
        elif hasattr(b, "items"):
            assert dict(a) == pytest.approx(dict(b), rel=bound), f.name
        else:
            assert a == b, f.name
    assert len(budget_new.tests) == len(budget_old.tests)
    for a, b in zip(budget_new.tests, budget_old.tests):
        assert (a.label, a.present, a.dof, a.left_out, a.method) == (b.label, b.present, b.dof, b.left_out, b.method)
        bound = _TEST_BOUNDS.get(a.label, 1e-9)
        assert _close(a.statistic, b.statistic, bound) and _close(a.p_value, b.p_value, bound), (a, b)


def test_the_camera_alone_gram_reads_the_own_fits_rows_at_twenty_images_and_not_at_two_hundred(monkeypatch):
    """The own fits' rows are kept for a batch of one block (64 images): at 20 images the camera-alone Gram matrix
    reads them; at 200 it is evaluated at the fitted poses, as before."""
    seen = []
    former = model_choice._own_gram

    def spy(batch, systems, model):
        seen.append(systems.own_batch is not None)
        return former(batch, systems, model)

    monkeypatch.setattr(model_choice, "_own_gram", spy)
    camera = PinholeCamera(_K, np.zeros(5), 1280, 1024)
    for images in (20, 200):
        quiet_calibrate(make_scene("moving", camera=camera, num_images=images, seed=3).problem)
    assert seen == [True, False]
