"""An image whose corners were detected in reversed order (the chessboard's 180 deg ambiguity, graphcal.corner_order):
named as such by the chain test and by calibrate, not blamed on the robot pose; with drop_outlier_images the image
is dropped and the others calibrate.

Truth: a synthetic scene (a 9 x 6 chessboard, origin at a corner as OpenCV's object points, known poses) and the
ViSP 2022 eye-in-hand set (its own calibration without the reversed image is the reference).
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import calibrate
from graphcal.corner_order import plate_turn, plate_turns
from graphcal.errors import InputMistakeError
from graphcal.initialize import plate_poses
from graphcal.mistakes import diagnose
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import make_scene

VISP = "visp_tutorial_eye_in_hand_2022"
# OpenCV's object points of a 9 x 6 chessboard of 25 mm squares: the origin at a corner, x along the rows.
BOARD = np.zeros((54, 3))
BOARD[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025


def reversed_in(problem: HandEyeProblem, image: int) -> HandEyeProblem:
    """The problem with ``image``'s marks paired with the plate points in reverse order."""
    obs = list(problem.observations)
    obs[image] = Observation(obs[image].points_cal, obs[image].pixels[::-1].copy())
    return HandEyeProblem(problem.setup, problem.camera, obs, problem.base_H_tool, image_names=problem.image_names)


def angle_deg(a, b) -> float:
    r = a[:3, :3].T @ b[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def test_the_turn_maps_a_chessboard_onto_its_reversed_order():
    turn = plate_turn(BOARD)
    turned = BOARD @ turn[:3, :3].T + turn[:3, 3]
    assert np.allclose(turned, BOARD[::-1], atol=1e-12)
    assert np.allclose(turn @ turn, np.eye(4), atol=1e-12)  # an involution
    assert plate_turn(BOARD[:2]) is None and plate_turn(np.random.default_rng(0).normal(size=(20, 3))) is None


@pytest.fixture(scope="module")
def syn():
    s = make_scene("moving", num_images=12, seed=4, points_cal=BOARD, pixel_noise=0.2)
    return s, reversed_in(s.problem, 3)


def test_the_chain_test_names_reversed_corners_not_the_robot_pose(syn):
    s, problem = syn
    d = diagnose("moving", problem.base_H_tool, plate_poses(problem), turns=plate_turns(problem))
    assert d.cause is not None and d.cause.mistake == "reversed-corners" and d.cause.images == (3,), d.summary()
    assert d.cause.key == "observations" and "corners of image 3 look reversed" in d.summary()
    # Without the turns the same data are one bad robot pose (as before): the reading is what tells them apart.
    assert diagnose("moving", problem.base_H_tool, plate_poses(problem)).cause.mistake == "bad-pose"


def test_calibrate_refuses_naming_it_and_drop_outlier_images_recovers_the_truth(syn):
    s, problem = syn
    with pytest.raises(InputMistakeError) as err:  # no start values fit all twelve images
        calibrate(problem, warn=False)
    assert err.value.mistake == "reversed-corners" and err.value.images == (3,)
    dropped = calibrate(problem, drop_outlier_images=True, warn=False)
    assert dropped.dropped_images == (3,) and dropped.trusted
    note = next(d for d in dropped.diagnostics if d.code == "images-dropped")
    assert "The corners of 3 look reversed" in note.message
    for name, truth in s.truth.items():  # 0.2 px noise on 11 images: well under 0.1 deg and a millimetre
        assert angle_deg(dropped.poses[name], truth) < 0.1
        assert np.linalg.norm(dropped.poses[name][:3, 3] - truth[:3, 3]) < 1e-3


def test_a_centred_plate_calibrates_and_its_diagnostics_name_the_reversed_image():
    """The plate origin at its centre: start values fit, the run ends untrusted, and the input-mistake names the
    corners (the trial's case: not converged, 64 deg off, blamed on the robot pose)."""
    s = make_scene("moving", num_images=12, seed=4, points_cal=BOARD - BOARD.mean(axis=0), pixel_noise=0.2)
    problem = reversed_in(s.problem, 3)
    result = calibrate(problem, warn=False)
    mistakes = [d for d in result.diagnostics if d.code == "input-mistake"]
    assert not result.trusted and mistakes and mistakes[0].images == (3,), [d.code for d in result.diagnostics]
    assert mistakes[0].parameters["mistake"] == "reversed-corners" and "look reversed" in mistakes[0].message
    dropped = calibrate(problem, drop_outlier_images=True, warn=False)
    assert dropped.dropped_images == (3,) and "look reversed" in dropped.diagnostics[-1].message
    for name, truth in s.truth.items():
        assert angle_deg(dropped.poses[name], truth) < 0.1


def test_a_real_set_with_one_reversed_image_is_named_and_dropped(data_dir):
    problem = real_problem(data_dir, VISP)
    bad = reversed_in(problem, 4)
    with pytest.raises(InputMistakeError) as err:
        calibrate(bad, warn=False)
    # The library names the Python argument's element (a manifest user is named the image file: test_faults_house).
    assert err.value.parameter == "observations[4]" and err.value.mistake == "reversed-corners"
    assert "drop_outlier_images=True does" in str(err.value)
    assert err.value.images == (4,) and "look reversed" in str(err.value) and "robot pose of" not in str(err.value)
    result = calibrate(bad, drop_outlier_images=True, warn=False)
    reference = calibrate(problem.subset([i for i in range(problem.num_images) if i != 4]), warn=False)
    assert result.dropped_images == (4,)
    # The same images from the same start region: the same minimum (to the solver's tolerance).
    for name, pose in reference.poses.items():
        assert angle_deg(result.poses[name], pose) < 1e-4
        assert np.linalg.norm(result.poses[name][:3, 3] - pose[:3, 3]) < 1e-6


def test_a_reversed_image_the_calibration_does_not_drop_keeps_the_refusal(data_dir):
    # A review's case: visp's image 2 reversed; started from the other images, the calibration settled 70 deg off
    # with nothing dropped and returned that. The chain test's refusal now stands unless the image is dropped.
    problem = real_problem(data_dir, VISP)
    bad = reversed_in(problem, 2)
    try:
        result = calibrate(bad, drop_outlier_images=True, warn=False)
    except InputMistakeError as err:
        assert err.images == (2,)
        return
    assert result.dropped_images == (2,)
    reference = calibrate(problem.subset([i for i in range(problem.num_images) if i != 2]), warn=False)
    for name, pose in reference.poses.items():
        assert angle_deg(result.poses[name], pose) < 1e-4


def test_an_asymmetric_set_of_marks_has_no_reversed_order():
    # 40 of a chessboard's 54 corners (a partial detection): the turn maps no point onto its reversed partner.
    assert plate_turn(BOARD[:40]) is None
    assert plate_turn(BOARD) is not None
