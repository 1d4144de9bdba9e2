"""Edge cases a review of session 9's speed-ups found (each failed before its fix)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from graphcal import PinholeCamera, calibrate
from graphcal.initialize import plate_poses_from_marks
from graphcal.readable_sigmas import readable_sigmas
from graphcal.sandwich import sandwich_parts
from graphcal.synthetic import make_scene


def test_repeated_poses_are_grouped_whatever_their_labels():
    # Labels [0, 0, 2] name the same grouping as [0, 0, 1]: the first two images share one robot pose.
    rng = np.random.default_rng(4)
    cross = rng.normal(size=(3, 6, 5))
    h_marks = np.eye(5)
    robot_map = rng.normal(size=(3, 6, 6))
    gapped = sandwich_parts(cross, h_marks, robot_map, np.array([0, 0, 2]))
    consecutive = sandwich_parts(cross, h_marks, robot_map, np.array([0, 0, 1]))
    # (The gapped labels add a zero row for label 1: exact zeros, but a BLAS product may group the other rows'
    # sums differently around it on another CPU, so rounding of the products' sums is allowed.)
    for a, b in zip(dataclasses.astuple(gapped), dataclasses.astuple(consecutive)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * float(np.abs(b).max()))
    # ... and a distinct labelling is not grouped: the levers' squares per image, summed over images.
    lever = robot_map.transpose(0, 2, 1) @ cross
    rot = lever[:, :3].reshape(-1, 5)
    np.testing.assert_allclose(sandwich_parts(cross, h_marks, robot_map, np.array([0, 1, 2])).rot, rot.T @ rot)


def test_no_images_have_no_plate_poses():
    camera = PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)
    assert plate_poses_from_marks(camera, [], []).shape == (0, 4, 4)


def test_a_nan_information_is_not_full_rank():
    from graphcal.budget import ImageSystems

    fields = {f.name: None for f in dataclasses.fields(ImageSystems)}
    fields["N"] = np.full((2, 6, 6), np.nan)
    systems = ImageSystems(**fields)
    assert systems.full_rank is False


@pytest.mark.parametrize("model", ["pixel-noise", "per-image"])
def test_a_held_translation_reads_an_exact_zero_sigma(model):
    scene = make_scene("moving", num_images=10, pixel_noise=0.3, seed=3)
    result = calibrate(scene.problem, start=scene.truth, hold={"base_H_cal": ["tz"]}, model=model)
    readable = readable_sigmas(result.covariance, result.poses)["base_H_cal"]
    assert readable.translation_mm[2] == 0.0
    assert readable.translation_mm[0] > 0.0 and readable.translation_mm[1] > 0.0


def test_a_held_translation_reads_an_exact_zero_sigma_on_rct(data_dir, tmp_path):
    # Where a review saw 6.3e-9 mm instead of 0 in result.json (the per-image model, rct's 10x10 set,
    # base_H_cal.tz held): the command line's run.
    import json
    from pathlib import Path

    from graphcal.cli import main

    folder = data_dir / "rct_test_set_10x10_eye_in_hand"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    manifest = Path(__file__).resolve().parents[1] / "examples" / "datasets" / f"{folder.name}.yaml"
    out = tmp_path / "out"
    argv = ["calibrate", str(folder), "--manifest", str(manifest), "--no-report", "--no-cross-check", "-q"]
    assert main(argv + ["--hold", "base_H_cal.tz", "--model", "per-image", "--out", str(out)]) == 0
    record = json.loads((out / "result.json").read_text())
    assert record["poses"]["base_H_cal"]["readable_sigmas"]["translation_mm"][2] == 0.0


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_noise_free_pose_pairs_converge(setup):
    # Noise-free pose pairs: LM stops at a cost of about 4e-7 where a Gauss-Newton step predicts 1e-8 more, a step
    # of 1e-4 of a sigma (the decrement is the step's squared length in the estimate's sigmas): converged, not
    # "stalled" (an error that made the result untrusted).
    import warnings

    from graphcal import HandEyeProblem
    from graphcal.problem import PoseObservation

    scene = make_scene(setup, num_images=10, pixel_noise=0.0, seed=5)
    problem = HandEyeProblem(
        setup=setup,
        camera=None,
        base_H_tool=scene.problem.base_H_tool,
        observations=[PoseObservation(c) for c in scene.cam_H_cal],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = calibrate(problem)
    assert result.converged and result.trusted
    assert not [d for d in result.diagnostics if d.code == "optimizer-stalled"]
    for name, truth in scene.truth.items():
        np.testing.assert_allclose(result.poses[name], truth, atol=1e-6)
