"""Session 10's review of the speed-ups, mended, and the camera tests' Gram matrix at the solution read from the
solve's own rows (the same bytes as evaluated again). The stale distances' and the Gram's tests fail on the code
before; the floor's clip guards a case the review could not reach (noise-free floors are 1e-13, not below 0): its
test states the property on the nearest case, noise-free marks."""

from __future__ import annotations

import warnings

import numpy as np
from _scenes import solution_batch

from graphcal import calibrate, refinable_parameters
from graphcal.engine import IntrinsicsModel
from graphcal.engine.terms.intrinsics_marks import IntrinsicsChainBatch
from graphcal.synthetic import make_scene


def _solved_batch(num_images: int = 10, seed: int = 11, pixel_noise: float = 0.2):
    """A scene's problem and a plain batch of its marks with the unknowns at the calibration's result."""
    problem = make_scene("moving", num_images=num_images, seed=seed, pixel_noise=pixel_noise).problem
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(problem)
    return (problem, *solution_batch(problem, result))


def test_own_fits_leave_no_stale_line_of_sight_distances():
    # own_fits' steps compute no distances: they were left as uninitialised memory (values like 4.7e4 m after a
    # fit whose distances were 1.6e-4 m), readable through line_of_sight_distances(). Now marked not computed.
    _, batch, x, z = _solved_batch()
    batch.ensure(x, z, True)
    assert np.isfinite(batch.line_of_sight_distances()).all()
    batch.own_fits(x, z)
    assert np.isnan(batch.line_of_sight_distances()).all()
    batch.ensure(x, z, True)  # (the cache was invalidated: the next evaluation computes them again)
    assert np.isfinite(batch.line_of_sight_distances()).all()


def test_own_fits_floor_is_never_negative():
    # The floor of a converged fit is its sum less what its last step explains: marks fitted to rounding must not
    # give a negative floor (the budget takes its square root). Noise-free marks: the floors are rounding.
    _, batch, x, z = _solved_batch(num_images=6, seed=2, pixel_noise=0.0)
    _, floor = batch.own_fits(x, z)
    assert (floor >= 0.0).all() and floor.max() < 1e-12


def test_the_camera_tests_gram_from_the_solves_rows_is_the_evaluated_one():
    # IntrinsicsChainBatch.sharing keeps the plain batch's last rows; gram_at_poses at those poses reads them
    # instead of evaluating again: the same arithmetic on the same arrays, so the same bytes.
    problem, batch, x, z = _solved_batch(num_images=12, seed=4)
    batch.ensure(x, z, True)
    batch.normal_equations()  # (the rows of the last point: computed)
    assert batch.last_rows is not None
    model = IntrinsicsModel(problem.camera, refinable_parameters(problem.camera))
    poses = batch.chain_matrices(x, z)
    shared = IntrinsicsChainBatch.sharing(batch, model)
    reused = shared.gram_at_poses(poses)
    assert shared.rows is batch.last_rows[1]  # (read, not evaluated)
    fresh = IntrinsicsChainBatch.sharing(batch, model)
    fresh._shared_rows = None  # (as without the solve's rows: evaluated)
    evaluated = fresh.gram_at_poses(poses)
    assert fresh.rows is not batch.last_rows[1]
    assert reused.tobytes() == evaluated.tobytes()
    # At other poses the rows are not the solve's: evaluated there
    other = poses.copy()
    other[:, 0, 3] += 1e-3
    again = IntrinsicsChainBatch.sharing(batch, model)
    assert again.gram_at_poses(other).tobytes() != reused.tobytes()
    assert again.rows is not batch.last_rows[1]
