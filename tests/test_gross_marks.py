"""The gross-mark screen (graphcal.gross_marks) against synthetic data with known outliers, and the real sets.

Synthetic scenes know which mark was moved and by how much: the screen must name exactly those (detection rate)
and nothing on clean scenes (false alarms). The real sets (../shared/data, skipped when absent) are healthy: no
mark may be screened, and no calibration of theirs may carry a diagnostic of severity error.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from _scenes import quiet_calibrate, real_problem

from graphcal.gross_marks import GROSS_SIGMAS, MIN_MARKS, screen_marks, screen_problem
from graphcal.problem import Observation
from graphcal.synthetic import make_scene


def _moved(problem, moves):
    """The problem with marks moved: ``moves`` is a list of (image, mark, (dx, dy) px)."""
    obs = list(problem.observations)
    for image, mark, delta in moves:
        o = obs[image]
        pixels = o.pixels.copy()
        pixels[mark] += delta
        obs[image] = Observation(o.points_cal, pixels)
    return replace(problem, observations=tuple(obs))


def _angle_deg(a, b) -> float:
    r = a[:3, :3].T @ b[:3, :3]
    return math.degrees(math.acos(float(np.clip((np.trace(r) - 1) / 2, -1, 1))))


# ------------------------------------------------------------------------------------------------ synthetic
def test_clean_scenes_give_no_false_alarm():
    """40 clean scenes (12 images x 49 marks, 0.2 px Gaussian noise, both setups): no mark is screened, and the
    largest clean deleted residual stays far below the threshold (a 2-D Gaussian norm beyond 20 sigma has the
    probability exp(-200); measured: at most 5.3 sigma)."""
    largest = []
    for seed in range(20):
        for setup in ("moving", "stationary"):
            screen = screen_problem(make_scene(setup, num_images=12, pixel_noise=0.2, seed=seed).problem)
            assert screen.marks == (), (setup, seed, screen.marks)
            assert len(screen.tested) == 12
            largest.append(screen.largest_sigmas)
    assert max(largest) < GROSS_SIGMAS / 3, max(largest)
    # The scale is the noise's: 0.2 px Gaussian noise, less what the six plate-pose parameters of each fit absorb.
    assert 0.17 < screen.scale_px < 0.21, screen.scale_px


def test_one_gross_mark_is_found_and_named_in_every_scene():
    """One mark moved by 5 to 700 px (25 to 3500 sigma at 0.2 px) in a random image of each of 30 scenes: found in
    30 of 30, the right image and mark, nothing else."""
    rng = np.random.default_rng(7)
    for seed in range(30):
        scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=100 + seed)
        image, mark = int(rng.integers(12)), int(rng.integers(49))
        size = float(rng.choice([5.0, 20.0, 100.0, 700.0]))
        angle = rng.uniform(0, 2 * math.pi)
        problem = _moved(scene.problem, [(image, mark, size * np.array([math.cos(angle), math.sin(angle)]))])
        screen = screen_problem(problem)
        assert [(m.image, m.mark) for m in screen.marks] == [(image, mark)], (seed, size, screen.marks)
        found = screen.marks[0]
        assert found.residual_px == pytest.approx(size, rel=0.25)  # its distance from the other marks' fit
        assert found.sigmas > GROSS_SIGMAS


def test_a_mark_just_below_the_threshold_is_kept_and_one_above_it_is_screened():
    """The criterion is the documented one: 20 sigmas of the 90 %-quantile scale, in deleted residuals."""
    scene = make_scene("stationary", num_images=10, pixel_noise=0.2, seed=3)
    scale = screen_problem(scene.problem).scale_px
    below = screen_problem(_moved(scene.problem, [(4, 10, (0.6 * GROSS_SIGMAS * scale, 0.0))]))
    above = screen_problem(_moved(scene.problem, [(4, 10, (1.6 * GROSS_SIGMAS * scale, 0.0))]))
    assert below.marks == ()
    assert [(m.image, m.mark) for m in above.marks] == [(4, 10)]


def test_several_gross_marks_in_one_image_and_in_several_images_are_all_found():
    """Three marks of one image (they inflate each other's residuals through the fit: screened one at a time) and
    one mark in two more images: exactly those five."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=11)
    moves = [
        (2, 5, (40.0, 0.0)),
        (2, 6, (0.0, -25.0)),
        (2, 30, (300.0, 300.0)),
        (7, 0, (-15.0, 8.0)),
        (9, 48, (9.0, 0)),
    ]
    screen = screen_problem(_moved(scene.problem, moves))
    assert sorted((m.image, m.mark) for m in screen.marks) == sorted((i, k) for i, k, _ in moves)
    assert screen.by_image() == {2: (5, 6, 30), 7: (0,), 9: (48,)}
    diagnostics = screen.diagnostics()
    assert [d.code for d in diagnostics] == ["gross-mark"] * 3 and {d.severity for d in diagnostics} == {"error"}
    assert diagnostics[0].images == (2,) and diagnostics[0].parameters["marks"] == [5, 6, 30]
    assert "3 marks lie far from where" in diagnostics[0].message and "mark 30 by" in diagnostics[0].message


def test_an_image_whose_marks_all_scatter_is_not_a_few_gross_marks_and_masks_nothing():
    """An image whose marks are all 30 px off (a failed detection) is judged by its own scatter: none of its marks
    is a gross error of its own (the calibration's image tests name the image); it does not set the other images'
    scale either, so a gross mark elsewhere is still found."""
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=2)
    rng = np.random.default_rng(0)
    moves = [(3, k, rng.normal(0, 30, 2)) for k in range(49)] + [(6, 12, (8.0, 0.0))]
    screen = screen_problem(_moved(scene.problem, moves))
    assert screen.by_image() == {6: (12,)}
    assert screen.image_scales[3] > 50 * screen.scale_px and 0.17 < screen.scale_px < 0.21


def test_eight_gross_marks_in_one_image_are_all_found():
    """A sixth of an image's marks 20 to 300 px off (their pull on the image's fit is large): found one at a time,
    all eight, nothing else. Half of them wrong would be a failed detection, judged by its own scatter (above)."""
    scene = make_scene("stationary", num_images=8, pixel_noise=0.2, seed=2)
    moves = [(1, k, (20.0 + 40 * i, -10.0 * i)) for i, k in enumerate(range(0, 48, 6))]
    screen = screen_problem(_moved(scene.problem, moves))
    assert screen.by_image() == {1: tuple(k for _, k, _ in moves)}


def test_images_with_few_marks_and_telecentric_cameras_are_not_tested():
    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=4)
    obs = scene.problem.observations
    few = [o.points_cal[: MIN_MARKS - 1] for o in obs], [o.pixels[: MIN_MARKS - 1] for o in obs]
    assert screen_marks(scene.problem.camera, *few).tested == ()
    assert screen_marks(None, [o.points_cal for o in obs], [o.pixels for o in obs]).tested == ()


# ------------------------------------------------------------------------------------------------ calibrate
def test_calibrate_names_a_700_px_mark_as_an_error_and_it_no_longer_moves_the_result():
    """The issue's case: one mark 700 px off. Without the screen the camera pose moved by 0.8-1.1 deg (measured
    before the screen, docs/quality.md); with it the result is the clean data's but for one mark fewer."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=5)
    clean = quiet_calibrate(scene.problem)
    result = quiet_calibrate(_moved(scene.problem, [(3, 20, (700.0, 0.0))]))
    gross = [d for d in result.diagnostics if d.code == "gross-mark"]
    assert len(gross) == 1 and gross[0].severity == "error" and gross[0].images == (3,)
    assert gross[0].parameters["marks"] == [20] and "mark 20 by 700 px" in gross[0].message
    assert result.point_weights[3][20] == 0.0 and np.count_nonzero(result.point_weights[3] == 0) == 1
    x = scene.problem.unknown_names[0]
    # One mark of 588 fewer: the estimate moves by a small part of its own sigma (0.2 px noise: ~0.01 deg).
    assert _angle_deg(clean.poses[x], result.poses[x]) < 0.003
    assert np.linalg.norm(clean.poses[x][:3, 3] - result.poses[x][:3, 3]) < 1e-5  # metres
    assert result.residuals[3][20] @ result.residuals[3][20] > 600.0**2  # still reported, not fitted


def test_the_screened_mark_stays_out_under_robust_estimation_and_image_drops():
    scene = make_scene("stationary", num_images=10, pixel_noise=0.2, seed=6)
    problem = _moved(scene.problem, [(5, 7, (0.0, 250.0))])
    for options in ({"robust": "huber"}, {"robust": "cauchy"}, {"drop_outlier_images": True}, {"pixel_sigma": 0.2}):
        result = quiet_calibrate(problem, **options)
        assert result.point_weights[5][7] == 0.0, options
        assert [d.images for d in result.diagnostics if d.code == "gross-mark"] == [(5,)], options


def test_clean_data_are_calibrated_exactly_as_without_the_screen():
    """No mark screened: no weights enter the fit (the same numbers as before the screen, bit for bit)."""
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=9)
    result = quiet_calibrate(scene.problem)
    assert all(np.all(w == 1.0) for w in result.point_weights)
    assert not [d for d in result.diagnostics if d.code == "gross-mark"]


# ------------------------------------------------------------------------------------------------ real sets
MARK_SETS = [
    "visp_tutorial_eye_in_hand_2022",
    "rct_test_set_10x10_eye_in_hand",
    "rct_test_set_charuco_static_camera",
    "visp_franka_eye_in_hand_2025",
    "visp_franka_eye_to_hand_2025",
]
POSE_SETS = ["visp_tutorial_poses_2018", "tabb_rwhe_dataset1", "moveit_calibration_eye_to_hand_poses",
             "camodocal_example_eye_to_hand"]  # fmt: skip


@pytest.mark.parametrize("name", MARK_SETS)
def test_the_real_sets_have_no_gross_mark(data_dir, name):
    """Measured largest test statistics: 3.2-6.5 sigma (rct_test_set_10x10's corner marks, nominal intrinsics
    without distortion); the threshold is 20. visp_franka_eye_to_hand_2025 has 4 corners per image: not tested."""
    screen = screen_problem(real_problem(data_dir, name))
    assert screen.marks == ()
    if name == "visp_franka_eye_to_hand_2025":
        assert screen.tested == ()
    else:
        assert len(screen.tested) >= 8 and screen.largest_sigmas < GROSS_SIGMAS / 2


@pytest.mark.parametrize("name", MARK_SETS + POSE_SETS)
def test_a_healthy_real_set_gets_no_error_finding(data_dir, name):
    """The default calibration of every real set: no diagnostic of severity error (the exit code would be 6)."""
    result = quiet_calibrate(real_problem(data_dir, name))
    errors = [(d.code, d.message) for d in result.diagnostics if d.severity == "error"]
    assert errors == []


def test_a_gross_mark_no_longer_breaks_the_start_values():
    """Before the screen, this scene's one mark 700 px off pulled its image's PnP pose so far that no start values
    reproduced the plate poses (DegenerateMotionError, "check that the robot poses belong to the images"): the
    start values are now computed without the screened marks."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=901)
    result = quiet_calibrate(_moved(scene.problem, [(1, 7, (700.0, 0.0))]))
    assert result.converged
    assert [(d.code, d.images, d.parameters["marks"]) for d in result.diagnostics if d.severity == "error"] == [
        ("gross-mark", (1,), [7])
    ]
    x = scene.problem.unknown_names[0]
    assert _angle_deg(result.poses[x], scene.truth[x]) < 0.05  # the 0.2 px scene's own accuracy: ~0.01 deg
