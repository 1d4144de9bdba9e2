"""The gross-mark screen's shortcuts (issue 17, branch i17-screen) against the computations they replace.

* A fit's last, negligible Gauss-Newton step (below 1e-9 rad / length unit) is taken, and its residuals are moved by
  the linearisation that gave it (``r - J step``) instead of linearising the camera model again at the new pose:
  off the fresh residuals by the step squared times the model's curvature, and the Jacobian kept off by the step
  (relative). Bounds: the fits' residual norms within 1e-9 px of a fresh linearisation at the fits' poses, and
  the deleted residuals (what the test statistics are made of) within 1e-9 relative (measured: 2.3e-13 px and
  1.9e-10 relative on the scenes below; without the linear move 5e-8 px and 1e-7, which this test fails). The
  screen's answers against the one-image-at-a-time reference: tests/test_batched_steps.py (1e-9 relative).
* The probe fits the kept marks gathered (every image keeping as many) instead of all marks weighted 0/1: against
  the weighted fit, 1e-12 for the poses and 1e-9 px for the residual norms.
* The screen's scales take ``np.median`` and ``np.quantile`` by one sort with numpy's own arithmetic: identical
  floats, asserted on random draws (odd and even lengths, ties, one or two values) and through NaN (numpy's path).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from graphcal import PinholeCamera
from graphcal.gross_marks import _image_fits, _linear_quantile, _median
from graphcal.problem import Observation
from graphcal.synthetic import make_scene

BOUND_PX = 1e-9
BOUND_RELATIVE = 1e-9


def test_median_and_quantile_are_numpys_to_the_bit():
    rng = np.random.default_rng(3)
    for _ in range(3000):
        n = int(rng.integers(1, 120))
        values = rng.random(n) * 10.0 ** rng.uniform(-4, 4)
        if rng.random() < 0.3:  # ties
            values = np.round(values, 1)
        assert _median(values) == np.median(values)
        for q in (0.9, 0.5, 0.1, 1.0, 0.0):
            assert _linear_quantile(values, q) == np.quantile(values, q)
    with_nan = np.array([1.0, np.nan, 3.0])
    assert np.isnan(_median(with_nan)) and np.isnan(_linear_quantile(with_nan, 0.9))


def _scene(setup, distorted, seed):
    camera = None
    if distorted:
        k = np.array([[1200.0, 0.0, 640.0], [0.0, 1180.0, 512.0], [0.0, 0.0, 1.0]])
        camera = PinholeCamera(k, np.array([-0.12, 0.05, 4e-4, -3e-4, 0.0]), 1280, 1024)
    problem = make_scene(setup, camera=camera, num_images=15, seed=seed).problem
    obs = list(problem.observations)
    for image, mark, delta in [(1, 3, (40.0, -25.0)), (2, 10, (700.0, 0.0)), (2, 11, (0.0, 30.0))]:
        pixels = obs[image].pixels.copy()
        pixels[mark] += delta
        obs[image] = Observation(obs[image].points_cal, pixels)
    return replace(problem, observations=tuple(obs))


@pytest.mark.parametrize(("setup", "distorted"), [("moving", False), ("stationary", True), ("moving", True)])
def test_the_fits_residuals_are_those_of_a_fresh_linearisation(setup, distorted):
    problem = _scene(setup, distorted, seed=7)
    obs = problem.observations
    tested, fits = _image_fits(problem.camera, range(len(obs)), [o.points_cal for o in obs], [o.pixels for o in obs])
    rows = np.arange(len(tested))
    for _ in range(3):  # the screen's rounds: gross marks out, refits from the probes
        if not fits.screen_beyond(np.full(len(rows), 5.0), np.full(len(rows), 6)):
            break
    # The probes' residual norms (all active marks, kept or judged) against a fresh linearisation at their poses
    fresh, _ = fits._linearised(rows, fits._probe_pose, jacobian=False)
    norms = np.linalg.norm(fresh, axis=2)
    assert np.all(np.abs(np.where(fits.active, norms - fits.norms, 0.0)) <= BOUND_PX)
    # The fits' deleted residuals against those from a fresh linearisation at the fits' poses
    deleted = fits.deleted.copy()
    residuals, jacobian = fits._linearised(rows, fits.pose)
    fits._deleted(rows, residuals, jacobian)
    on = fits.mask
    assert np.all(np.abs(deleted - fits.deleted)[on] <= BOUND_RELATIVE * np.maximum(fits.deleted[on], 1.0))


@pytest.mark.parametrize(("setup", "distorted"), [("moving", False), ("stationary", True)])
def test_the_probe_of_the_kept_marks_gathered_is_the_weighted_fit(setup, distorted):
    """The probe fits the kept marks gathered into arrays of their own (every image keeps as many), instead of all
    marks with weight 0 for those left out: the same sums but for the zeros, so the same fit to rounding (bounds
    1e-12 rad / length unit for the poses, 1e-9 px for the residual norms; measured 1.5e-15 and 2.7e-13)."""
    problem = _scene(setup, distorted, seed=3)
    obs = problem.observations
    tested, fits = _image_fits(problem.camera, range(len(obs)), [o.points_cal for o in obs], [o.pixels for o in obs])
    rows = np.arange(len(tested))
    assert len(set(fits.kept.sum(axis=1).tolist())) == 1  # (every image keeps as many: the gathered path)
    pose, residuals, _ = fits._solve(rows, fits.kept, fits.pose, None, jacobian=False)
    assert np.abs(pose - fits._probe_pose).max() <= 1e-12
    norms = np.linalg.norm(residuals, axis=2)
    assert np.all(np.abs(norms - fits.norms)[fits.mask] <= BOUND_PX)
