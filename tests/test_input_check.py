"""HALCON's check_hand_eye_calibration_input_poses and its Pythonic counterpart."""

from __future__ import annotations

import numpy as np
import pytest

from graphcal import halcon
from graphcal.errors import InputError
from graphcal.input_check import check_input_poses, check_problem, input_pose_diagnostics, screw_parameters
from graphcal.pose import matrix_to_halcon_pose
from graphcal.synthetic import make_scene
from graphcal.testing import scara_scene


def _flat(poses):
    return [v for h in poses for v in matrix_to_halcon_pose(h)]


def test_healthy_data_give_no_warning_in_both_apis():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=1)
    assert check_problem(scene.problem) == []
    flat = halcon.check_hand_eye_calibration_input_poses(
        _flat(scene.problem.base_H_tool), _flat(scene.cam_H_cal), 0.05, 0.005
    )
    assert flat == []


def test_a_swapped_pair_is_inconsistent():
    scene = make_scene("stationary", num_images=8, pixel_noise=0.0, seed=2)
    robot = scene.problem.base_H_tool.copy()
    robot[[2, 5]] = robot[[5, 2]]
    warnings = check_input_poses(robot, scene.cam_H_cal, 0.05, 0.005)  # HALCON's typical tolerances: its semantics
    bad = [w for w in warnings if w.startswith("Inconsistent pose pair")]
    assert bad and all("(2," in w or ",2)" in w or "(5," in w or ",5)" in w for w in bad)
    # The pair (2,5) itself stays consistent: swapping inverts its relative motion, which has the same screw.
    assert not any("(2,5)" in w for w in bad) and len(bad) == 2 * (8 - 2)
    # The default tolerances (the data's noise) name the two images; their pairs are in those findings.
    found = input_pose_diagnostics(robot, scene.cam_H_cal)
    assert [(d.code, d.images) for d in found] == [("input-pose-image", (2,)), ("input-pose-image", (5,))]


def test_scara_motion_is_recognised():
    scene = scara_scene("moving")
    plates = scene.cam_H_cal
    articulated = check_input_poses(scene.problem.base_H_tool, plates, robot="articulated")
    assert any("might be a SCARA robot" in w for w in articulated)
    assert check_input_poses(scene.problem.base_H_tool, plates, robot="scara") == []
    healthy = make_scene("moving", num_images=10, pixel_noise=0.0, seed=3)
    assert any(
        "might be an articulated robot" in w
        for w in check_input_poses(healthy.problem.base_H_tool, healthy.cam_H_cal, robot="scara")
    )


def test_pure_translation_has_not_enough_rotation():
    scene = scara_scene("moving", rotate=False)
    warnings = check_input_poses(scene.problem.base_H_tool, scene.cam_H_cal)
    assert warnings and warnings[-1].startswith("There are not enough rotated calibration poses")


def test_screw_parameters_against_a_written_out_screw():
    # Rotation by 40 deg about z with 7 mm along z and a shift perpendicular to it: pitch 7 mm, angle 40 deg.
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    h = np.array([[c, -s, 0, 0.03], [s, c, 0, -0.01], [0, 0, 1, 0.007], [0, 0, 0, 1]])
    theta, pitch, axis = screw_parameters(h)
    assert abs(np.degrees(theta) - 40) < 1e-12 and abs(pitch - 0.007) < 1e-15
    np.testing.assert_allclose(axis, [0, 0, 1], atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"robot": "delta"}, "robot"),
        ({"rotation_tolerance": -1.0}, "rotation_tolerance"),
        ({"translation_tolerance": float("nan")}, "translation_tolerance"),
    ],
)
def test_bad_arguments(kwargs, match):
    scene = make_scene("moving", num_images=4, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match=match):
        check_input_poses(scene.problem.base_H_tool, scene.cam_H_cal, **kwargs)
    with pytest.raises(InputError, match="cam_H_cal"):
        check_input_poses(scene.problem.base_H_tool, scene.cam_H_cal[:3])
    with pytest.raises(InputError, match="cam_H_cal_poses"):
        halcon.check_hand_eye_calibration_input_poses(_flat(scene.problem.base_H_tool), [0.1] * 13)
