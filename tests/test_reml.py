"""The per-image error's REML by Newton's method (graphcal.reml) against the fixed-point iteration run to tight
convergence, and against known variance components.

Bounds: Newton stops when a step changes each variance by at most 1e-8 relative, so (its convergence being
quadratic) it is at the optimum to about 1e-12 relative; the fixed point, run until a step changes it by at most
1e-13 relative, is within 1e-13 rho / (1 - rho) of it (rho its contraction, below 0.999 here). Both within 1e-9
relative of each other, then (measured: 7e-13 at most on these systems, 5e-13 on the real sets' budgets). A
component whose optimum is the bound (zero; on the visp set, the rotation) is reached exactly by Newton
(graphcal.reml.FLOOR) and crept towards by the fixed point: both below 1e-18 (a nanoradian squared, a nanometre
squared).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import budget, calibrate, model_choice, reml
from graphcal.budget import ImageSystems

BOUND = 1e-9
AT_ZERO = 1e-18


def _systems(seed: int, m: int, sigmas=(2e-3, 1e-3), extra: int = 0) -> ImageSystems:
    """Image systems of M images drawn from the budget's model: pixel noise through each image's information N_i
    and a robot-pose error (rotation, translation standard deviations ``sigmas``) through its map."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(m, 6, 6)) * np.array([300.0, 300.0, 300.0, 3000.0, 3000.0, 3000.0])
    info = np.einsum("mki,mkj->mij", a, a) + 1e-3 * np.eye(6)
    t = rng.normal(size=(m, 6, 12 + extra))
    robot_map = rng.normal(size=(m, 6, 6))
    noise = np.array([np.linalg.cholesky(np.linalg.inv(n)) @ rng.normal(size=6) for n in info])
    eps = rng.normal(size=(m, 6)) * np.array([sigmas[0]] * 3 + [sigmas[1]] * 3)
    d = noise + np.einsum("mij,mj->mi", robot_map, eps)
    zeros = np.zeros(m)
    return ImageSystems(chain_sq=zeros, floor_sq=zeros, counts=np.full(m, 49), d=d, N=info, T=t, robot_map=robot_map,
                        own=np.tile(np.eye(4), (m, 1, 1)))  # fmt: skip


def _inputs(systems: ImageSystems, pixel_var: float = 1.0):
    return systems.T, systems.d, pixel_var * np.linalg.inv(systems.N), budget.selectors(systems)


def _assert_same_optimum(newton: np.ndarray, tight: np.ndarray) -> None:
    for a, b in zip(newton, tight):
        assert (a <= AT_ZERO and b <= AT_ZERO) or abs(a - b) <= BOUND * max(a, b), (newton, tight)


def _newton_and_tight(systems: ImageSystems, pixel_var: float = 1.0):
    t, d, noise, q = _inputs(systems, pixel_var)
    start = reml.reml_fixed_point(t, d, noise, q, steps=3)
    newton = reml._newton(t, d, noise, q, start)
    assert newton is not None  # Newton converged itself: the fallback is not what is compared
    tight = reml.reml_fixed_point(t, d, noise, q, tolerance=1e-13, steps=200_000)
    return newton, tight


@pytest.mark.parametrize(
    ("seed", "m", "sigmas", "extra"),
    [(1, 8, (2e-3, 1e-3), 0), (2, 15, (2e-3, 1e-3), 9), (3, 40, (1e-4, 3e-3), 0), (4, 200, (2e-3, 1e-3), 4),
     (5, 30, (0.0, 1e-3), 0), (6, 30, (2e-3, 0.0), 0)],
)  # fmt: skip
def test_newton_reaches_the_fixed_points_optimum(seed, m, sigmas, extra):
    """On systems drawn from the model, with both components, with one much smaller, with one absent (whose
    estimate the noise makes small but positive)."""
    newton, tight = _newton_and_tight(_systems(seed, m, sigmas, extra))
    _assert_same_optimum(newton, tight)
    assert reml.reml_variances(*_inputs(_systems(seed, m, sigmas, extra))) == pytest.approx(newton, rel=0, abs=0)


def test_newton_takes_a_handful_of_steps():
    """Newton's likelihood evaluations (line-search trials included) on a system where the fixed point takes
    dozens of steps: at most 12 (measured: 8 here, 4 to 11 on this file's systems)."""
    systems = _systems(3, 40, (1e-4, 3e-3))
    t, d, noise, q = _inputs(systems)
    calls = []
    original = reml._Likelihood.__init__

    def counted(self, *args):
        calls.append(1)
        original(self, *args)

    reml._Likelihood.__init__ = counted
    try:
        reml.reml_variances(t, d, noise, q)
    finally:
        reml._Likelihood.__init__ = original
    assert 0 < len(calls) <= 12


def test_reml_recovers_known_components():
    """400 images with a 2 mrad / 1 mm robot-pose error: the estimated standard deviations within 10 % of the
    truth (measured over 8 seeds: within 5 %; their sampling error is about 2-3 % here)."""
    variances = reml.reml_variances(*_inputs(_systems(7, 400, (2e-3, 1e-3))))
    assert np.sqrt(variances) == pytest.approx([2e-3, 1e-3], rel=0.1)


@pytest.mark.parametrize("name", ["visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand"])
def test_newton_reaches_the_fixed_points_optimum_on_real_sets(data_dir, name, monkeypatch):
    """Every REML the calibration of a real set runs (its budget, the screening's leave-one-out estimates)."""
    seen = []
    original = model_choice.estimate_per_image

    def recorded(systems, pixel_var):
        seen.append((systems, pixel_var))
        return original(systems, pixel_var)

    monkeypatch.setattr(model_choice, "estimate_per_image", recorded)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calibrate(real_problem(data_dir, name))
    assert seen
    for systems, pixel_var in seen:
        _assert_same_optimum(*_newton_and_tight(systems, pixel_var))


def test_where_newton_cannot_evaluate_the_fixed_point_decides(monkeypatch):
    """A likelihood Newton cannot evaluate (here: every evaluation refused, as for chain parameters the
    discrepancies do not determine): the fixed point's answer, run on from the three steps that start Newton."""
    t, d, noise, q = _inputs(_systems(2, 15, (2e-3, 1e-3), 9))
    start = reml.reml_fixed_point(t, d, noise, q, steps=3)
    expected = reml.reml_fixed_point(t, d, noise, q, start=start, tolerance=1e-9, steps=2000)
    monkeypatch.setattr(reml, "_evaluate", lambda *args: None)
    assert np.array_equal(reml.reml_variances(t, d, noise, q), expected)


@pytest.mark.parametrize("seed", [246, 275, 278, 283])
def test_newton_does_not_stop_short_where_a_component_is_at_the_bound(seed):
    """Systems whose optimum has a component at zero (drawn as the review drew them: 5-25 images, one or both
    components absent): a coupled Newton step that pushed a bound component below the bound used to be cut to
    length zero and taken for convergence (0.05-1.1 below the optimum's log likelihood). The projected step holds
    that component and moves the other; the result is the optimum: its likelihood within 1e-6 of the fixed point
    run to 1e-13."""
    rng = np.random.default_rng(1000 + seed)
    m = int(rng.integers(5, 26))
    sigmas = [(0.0, 1e-3), (2e-3, 0.0), (0.0, 0.0)][seed % 3]
    t, d, noise, q = _inputs(_systems(1000 + seed, m, sigmas))
    got = reml.reml_variances(t, d, noise, q)
    tight = reml.reml_fixed_point(t, d, noise, q, tolerance=1e-13, steps=200_000)
    assert reml._evaluate(t, d, noise, q, tight).value - reml._evaluate(t, d, noise, q, got).value <= 1e-6
    _assert_same_optimum(got, tight)
