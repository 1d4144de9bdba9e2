"""The chain test of ``graphcal calibrate`` fits only the readings that can be named (issue 17, session 9).

``graphcal.chain_fit.rotation_floor`` bounds from below the rotation RMS of every fit of a chain: the robot's turn
between two images is the chain's, whatever X and Z, so a reading whose turns differ from the plate's cannot close
its rotations better than the bound. ``graphcal.mistakes.diagnose(..., named_only=True)`` leaves unfitted the
readings the bound rules out; it must name the same mistake in the same words as the full test. Against
independent truth: the bound against the fitted RMS of random and nearly closing chains (it holds for any fit, so
for the one found), and the named-only test against the full one on scenes with each usual mistake made in them
(bench/diagnosis.py compares the two over all its variants: docs/benchmarks.md, "branch i17-visp").
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphcal import chain_fit, explanations, mistakes
from graphcal.chain_fit import chain_middles, fit_chain, rotation_floor
from graphcal.synthetic import make_scene


def _rotation(rng, scale: float = 1.0) -> np.ndarray:
    return cv2.Rodrigues(rng.normal(0.0, scale, 3))[0]


def _pairs(rng, m: int, consistent: bool):
    middles, plates = np.tile(np.eye(4), (m, 1, 1)), np.tile(np.eye(4), (m, 1, 1))
    for k in range(m):
        middles[k, :3, :3], middles[k, :3, 3] = _rotation(rng), rng.normal(0.0, 0.4, 3)
        plates[k, :3, :3], plates[k, :3, 3] = _rotation(rng, rng.uniform(0.0, 1.0)), rng.normal(0.0, 0.4, 3)
    if consistent:  # X A_i Z with 0.6 deg of rotation noise per image
        x, z = np.eye(4), np.eye(4)
        x[:3, :3], z[:3, :3] = _rotation(rng), _rotation(rng)
        plates = x @ middles @ z
        for k in range(m):
            plates[k, :3, :3] = plates[k, :3, :3] @ _rotation(rng, 0.01)
    return middles, plates


@pytest.mark.parametrize("m", [3, 8, 40, 100])  # (100: beyond _ALL_PAIRS, each image against a few others)
@pytest.mark.parametrize("consistent", [False, True])
def test_no_fit_closes_the_rotations_below_the_floor(m, consistent):
    rng = np.random.default_rng(m + 1000 * consistent)
    for _ in range(6):
        middles, plates = _pairs(rng, m, consistent)
        chain_fit._FITS.clear()
        fit = fit_chain(middles, plates)
        floor = rotation_floor(middles, plates)
        assert floor >= 0.0
        # (the bound holds for any X and Z; 1e-9 relative covers the RMS's rounding)
        assert floor <= fit.rotation * (1 + 1e-9)


def test_the_floor_is_zero_for_a_chain_that_closes():
    rng = np.random.default_rng(7)
    middles, _ = _pairs(rng, 10, False)
    x, z = np.eye(4), np.eye(4)
    x[:3, :3], z[:3, :3] = _rotation(rng), _rotation(rng)
    assert rotation_floor(middles, x @ middles @ z) < 1e-7


def _mistaken(kind: str, seed: int):
    """(setup, base_H_tool, cam_H_cal) of a 12-image demo scene with one mistake made in its robot poses."""
    rng = np.random.default_rng(seed)
    scene = make_scene("moving" if seed % 2 else "stationary", num_images=12, seed=seed)
    setup, poses = scene.problem.setup, np.array(scene.problem.base_H_tool, dtype=float)
    from graphcal.initialize import plate_poses

    plates = plate_poses(scene.problem)
    if kind == "shifted":
        poses = np.roll(poses, 1, axis=0)
    elif kind == "reversed":
        poses = poses[::-1].copy()
    elif kind == "inverted":
        poses = np.array([np.linalg.inv(h) for h in poses])
    elif kind == "unit":
        poses[:, :3, 3] *= 1000.0
    elif kind == "bad pose":
        k = int(rng.integers(len(poses)))
        poses[k, :3, :3] = poses[k, :3, :3] @ _rotation(rng, 0.2)
    return setup, poses, plates


@pytest.mark.parametrize("kind", ["healthy", "shifted", "reversed", "inverted", "unit", "bad pose"])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_named_only_test_names_what_the_full_test_names(kind, seed):
    setup, poses, plates = _mistaken(kind, seed)
    chain_fit._FITS.clear()
    full = mistakes.diagnose(setup, poses, plates)
    chain_fit._FITS.clear()
    quick = mistakes.diagnose(setup, poses, plates, named_only=True)
    assert full.named == quick.named
    if full.named:
        assert (quick.cause.mistake, quick.cause.key, quick.cause.images) == (
            full.cause.mistake,
            full.cause.key,
            full.cause.images,
        )
        assert quick.summary() == full.summary()  # the same words and numbers
    if kind in ("shifted", "reversed"):
        assert full.named and full.cause.mistake.startswith("pairing")
    # the readings it left unfitted are ones the full test fitted and did not name
    unfitted = [e for e in quick.tested if e.closure is None]
    assert all(not e.passes(full.given) for e in full.tested if e.mistake in {u.mistake for u in unfitted})


def test_a_healthy_set_skips_the_pairings():
    """On a healthy scene the pairings' turns are far from the plate's: they are not fitted."""
    setup, poses, plates = _mistaken("healthy", 3)
    chain_fit._FITS.clear()
    quick = mistakes.diagnose(setup, poses, plates, named_only=True)
    assert quick.given is not None and quick.given.rotation > explanations.ROTATION_FLOOR  # (the readings were tried)
    skipped = {e.mistake for e in quick.tested if e.closure is None}
    assert "pairing-reversed" in skipped and "pairing-shifted" in skipped
    assert not quick.named
    middles = chain_middles(setup, poses)
    assert rotation_floor(middles[::-1], plates) > rotation_floor(middles, plates)
