"""The chain test's own fit (graphcal.chain_fit): its Levenberg-Marquardt against known chains and against
scipy.optimize.least_squares (MINPACK), which it replaced in the chain test (issue 17), and the kept fits."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphcal import chain_fit
from graphcal.chain_fit import chain_middles, fit_chain, levenberg_marquardt


def _pose(rng, reach: float) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = cv2.Rodrigues(rng.normal(0.0, 1.0, 3))[0]
    h[:3, 3] = rng.normal(0.0, reach, 3)
    return h


def _chain(seed: int, m: int = 12, noise: float = 0.0):
    """Robot poses and plate poses of a moving camera, X = cam_H_tool, Z = base_H_cal; plate poses with noise of
    ``noise`` rad and ``noise`` m per component."""
    rng = np.random.default_rng(seed)
    x, z = _pose(rng, 0.1), _pose(rng, 0.5)
    base_H_tool = np.array([_pose(rng, 0.4) for _ in range(m)])
    cam_H_cal = x @ chain_middles("moving", base_H_tool) @ z
    for c in cam_H_cal:
        c[:3, :3] = c[:3, :3] @ cv2.Rodrigues(rng.normal(0.0, noise, 3))[0]
        c[:3, 3] += rng.normal(0.0, noise, 3)
    return base_H_tool, cam_H_cal, x, z


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_noise_free_chain_is_recovered(seed):
    base_H_tool, cam_H_cal, x, z = _chain(seed)
    rng = np.random.default_rng(100 + seed)
    # From a start 3 deg / 2 cm off (not the closed form, which would already be exact).
    start_x, start_z = x.copy(), z.copy()
    start_x[:3, :3] = x[:3, :3] @ cv2.Rodrigues(rng.normal(0.0, 0.03, 3))[0]
    start_z[:3, 3] = z[:3, 3] + rng.normal(0.0, 0.02, 3)
    fit = fit_chain(chain_middles("moving", base_H_tool), cam_H_cal, start=(start_x, start_z))
    # The weak pull towards zero translations (weight 1e-3) shifts the optimum by about its square (1e-6) times the
    # translations over the images' weight: far below 1e-7 m here.
    assert np.abs(fit.x - x).max() < 1e-7 and np.abs(fit.z - z).max() < 1e-7
    assert fit.rotation < 1e-7 and fit.translation < 1e-7


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_the_fit_agrees_with_minpack_on_noisy_chains(seed):
    """The same residuals and Jacobian minimised by scipy's least_squares (MINPACK's lmder): both stop at their
    own tolerances (1e-8 relative), so the minima agree to well under a thousandth of the closure."""
    least_squares = pytest.importorskip("scipy.optimize").least_squares
    base_H_tool, cam_H_cal, _, _ = _chain(seed, noise=0.002)
    middles = chain_middles("moving", base_H_tool)
    seen = {}

    def through_minpack(residuals, jacobian, n_params, evaluations):
        fit = least_squares(residuals, np.zeros(n_params), jac=jacobian, method="lm", max_nfev=evaluations)
        seen["minpack"] = fit.x
        return fit.x

    ours = fit_chain(middles, cam_H_cal, rounds=1)
    original = chain_fit.levenberg_marquardt
    chain_fit.levenberg_marquardt = through_minpack
    try:
        chain_fit._FITS.clear()
        theirs = fit_chain(middles, cam_H_cal, rounds=1)
    finally:
        chain_fit.levenberg_marquardt = original
        chain_fit._FITS.clear()
    assert "minpack" in seen
    assert abs(ours.rotation - theirs.rotation) < 1e-3 * theirs.rotation
    assert abs(ours.translation - theirs.translation) < 1e-3 * theirs.translation
    assert np.abs(ours.x[:3, 3] - theirs.x[:3, 3]).max() < 1e-5  # metres
    assert np.abs(ours.x[:3, :3] - theirs.x[:3, :3]).max() < 1e-5


def test_levenberg_marquardt_on_a_curved_problem():
    """Rosenbrock's valley as residuals (10 (y - x^2), 1 - x), minimum (1, 1), from the usual start shifted to 0."""

    def residuals(p):
        x, y = p[0] - 1.2, p[1] + 1.0
        return np.array([10.0 * (y - x * x), 1.0 - x])

    def jacobian(p):
        x = p[0] - 1.2
        return np.array([[-20.0 * x, 10.0], [-1.0, 0.0]])

    p = levenberg_marquardt(residuals, jacobian, 2, 200)
    assert np.allclose(p + [-1.2, 1.0], [1.0, 1.0], atol=1e-6)


def test_the_same_fit_is_kept_and_read_only():
    base_H_tool, cam_H_cal, _, _ = _chain(6, noise=0.001)
    middles = chain_middles("moving", base_H_tool)
    first = fit_chain(middles, cam_H_cal)
    assert fit_chain(middles.copy(), cam_H_cal.copy()) is first  # same bytes: the kept fit
    assert fit_chain(middles, cam_H_cal, scale=True) is not first
    other = cam_H_cal.copy()
    other[0, 0, 3] += 1e-6
    assert fit_chain(middles, other) is not first  # one changed number: a new fit
    with pytest.raises(ValueError):
        first.x[0, 3] = 0.0
