"""The usual input mistakes of arrays handed to the library (no manifest, no raw numbers): calibrate names them
with an InputMistakeError as ``graphcal check`` names them in a data set, rather than a DegenerateMotionError that
says none of the usual mistakes closes the chain, and names the Python argument to change; per-image input errors
say what to do with an image without a detection, a NaN corner, a transposed K.

Truth: the ViSP 2022 eye-in-hand set (its robot poses as shipped are right) and synthetic scenes; each case makes one
mistake in them.
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import Observation, PinholeCamera, calibrate
from graphcal.array_readings import quaternion_readings
from graphcal.errors import InputError, InputMistakeError
from graphcal.problem import HandEyeProblem
from graphcal.robot import from_euler, from_euler_zyx_abc, from_position_quaternion
from graphcal.synthetic import make_scene
from graphcal.transforms import rotation_to_quaternion_wxyz

VISP = "visp_tutorial_eye_in_hand_2022"
CAMERA = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]]), np.zeros(5), 1280, 1024)


def with_poses(problem, base_H_tool) -> HandEyeProblem:
    return HandEyeProblem(problem.setup, problem.camera, problem.observations, base_H_tool,
                          image_names=problem.image_names)  # fmt: skip


def quaternions_misread(base_H_tool, meant: str) -> np.ndarray:
    """Each pose rebuilt from its quaternion written in the order ``meant``, read in the other."""
    read_as = "wxyz" if meant == "xyzw" else "xyzw"
    out = []
    for h in base_H_tool:
        q = rotation_to_quaternion_wxyz(h[:3, :3])
        written = q if meant == "wxyz" else np.r_[q[1:], q[0]]
        out.append(from_position_quaternion(h[:3, 3], written, order=read_as, unit="m"))
    return np.array(out)


@pytest.mark.parametrize("meant", ["xyzw", "wxyz"])
def test_the_readings_recover_the_poses_exactly(data_dir, meant):
    poses = real_problem(data_dir, VISP).base_H_tool
    readings = {r.cause: r for r in quaternion_readings(quaternions_misread(poses, meant))}
    right = [r for cause, r in readings.items() if f"built from {meant}" in cause]
    assert len(right) == 1 and np.allclose(right[0].base_H_tool, poses, atol=1e-12)


@pytest.mark.parametrize("meant", ["xyzw", "wxyz"])
def test_quaternions_in_the_wrong_order_are_named(data_dir, meant):
    problem = real_problem(data_dir, VISP)
    with pytest.raises(InputMistakeError) as err:
        calibrate(with_poses(problem, quaternions_misread(problem.base_H_tool, meant)), warn=False)
    assert err.value.mistake == "quaternion-order" and err.value.parameter == "base_H_tool"
    assert f"order='{meant}'" in str(err.value) and "other setup" not in str(err.value)


def test_two_swapped_poses_are_named(data_dir):
    problem = real_problem(data_dir, VISP)
    poses = problem.base_H_tool.copy()
    poses[[2, 6]] = poses[[6, 2]]
    with pytest.raises(InputMistakeError) as err:
        calibrate(with_poses(problem, poses), warn=False)
    assert err.value.images == (2, 6) and "two swapped" in str(err.value)


def test_euler_degrees_passed_as_radians_are_refused():
    with pytest.raises(InputError) as err:
        from_euler(0, 0, 0, 170.0, -20.0, 90.0, axes="zyx", intrinsic=True, degrees=False, unit="mm")
    assert err.value.parameter == "a1" and "degrees=True" in str(err.value)
    with pytest.raises(InputError, match="were degrees given"):
        from_euler_zyx_abc(0, 0, 0, 10.0, -95.0, 3.0, unit="mm", degrees=False)
    # Radians within a turn, and degrees, are taken as they are.
    assert np.allclose(from_euler(0, 0, 0, 3.0, -1.0, 6.2, axes="zyx", intrinsic=True, degrees=False, unit="m")[3],
                       [0, 0, 0, 1])  # fmt: skip


# ---------------------------------------------------------------------------------------- per-image input errors
BOARD = np.zeros((54, 3))
BOARD[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
CORNERS = (BOARD[:, :2] * 4000 + 100).reshape(-1, 1, 2).astype(np.float32)  # OpenCV's (N, 1, 2) layout


@pytest.mark.parametrize(
    "pixels, phrase",
    [(None, "is None: an image whose plate was not detected"),
     (np.empty((0, 1, 2), np.float32), "has no rows (points_cal has 54): an image whose plate was not detected")],
)  # fmt: skip
def test_an_image_without_a_detection_says_to_leave_it_and_its_pose_out(pixels, phrase):
    with pytest.raises(InputError) as err:
        Observation(BOARD, pixels)
    assert err.value.parameter == "pixels" and phrase in str(err.value)
    assert "leave that image and its robot pose out" in str(err.value)


def test_none_in_the_observations_is_named_by_its_index():
    good = Observation(BOARD, CORNERS)
    with pytest.raises(InputError) as err:
        HandEyeProblem("moving", CAMERA, [good, good, None, good], np.array([np.eye(4)] * 4))
    assert err.value.parameter == "observations[2]" and "robot pose out" in str(err.value)


def test_a_nan_corner_names_its_row_and_what_to_do():
    corners = CORNERS.copy()
    corners[7] = np.nan
    with pytest.raises(InputError, match=r"non-finite value \(row 7\): leave that mark out of pixels and points_cal"):
        Observation(BOARD, corners)


def test_a_transposed_K_is_named():
    K = np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]])
    with pytest.raises(InputError, match=r"transposed\? cx and cy belong in the last column: pass K.T"):
        PinholeCamera(K.T, np.zeros(5), 1280, 1024)
    with pytest.raises(InputError) as err:  # another bad form: no transposition hint
        PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 2]]), np.zeros(5), 1280, 1024)
    assert "transposed" not in str(err.value)


def _cell_arrays(setup="moving"):
    s = make_scene(setup, num_images=10, seed=3, pixel_noise=0.2)
    return s.problem


@pytest.mark.parametrize(
    "mistake, parameter, phrase",
    [("robot mm", "base_H_tool", "multiply base_H_tool's translations by 0.001"),
     ("tool_H_base", "base_H_tool", "invert every robot pose"),
     ("points_cal mm", "points_cal", "multiply points_cal by 0.001 (the library takes metres)")],
)  # fmt: skip
def test_the_chain_tests_mistakes_name_the_python_argument(mistake, parameter, phrase):
    problem = _cell_arrays()
    poses, observations = problem.base_H_tool.copy(), list(problem.observations)
    if mistake == "robot mm":
        poses[:, :3, 3] *= 1000
    elif mistake == "tool_H_base":
        poses = np.linalg.inv(poses)
    else:
        observations = [Observation(1000 * o.points_cal, o.pixels) for o in observations]
    with pytest.raises(InputMistakeError) as err:
        calibrate(HandEyeProblem("moving", problem.camera, observations, poses), warn=False)
    assert err.value.parameter == parameter and phrase in str(err.value), str(err.value)
    assert "the target's lengths" not in str(err.value)


def test_euler_radians_a_little_beyond_a_turn_are_a_rotation_and_degrees_beyond_two_turns_refused():
    # An unwrapped yaw from a controller or a ROS log (6.5 rad) is a real rotation; 30 "radians" are degrees.
    pose = from_euler(0, 0, 0, 0.0, 0.0, 6.5, axes="xyz", intrinsic=False, degrees=False, unit="m")
    wrapped = from_euler(0, 0, 0, 0.0, 0.0, 6.5 - 2 * np.pi, axes="xyz", intrinsic=False, degrees=False, unit="m")
    np.testing.assert_allclose(pose, wrapped, atol=1e-12)
    with pytest.raises(InputError, match="degrees=True"):
        from_euler(0, 0, 0, 0.0, 0.0, 30.0, axes="xyz", intrinsic=False, degrees=False, unit="m")


def _one_pose_turned(seed: int, deg: float) -> HandEyeProblem:
    """A synthetic scene whose image 4 has its robot pose turned by ``deg`` about a tilted axis (one bad pose)."""
    from graphcal.pose import rotation_about_axis

    p = make_scene("moving", num_images=10, pixel_noise=0.2, seed=seed).problem
    poses = p.base_H_tool.copy()
    poses[4, :3, :3] = poses[4, :3, :3] @ rotation_about_axis(np.array([0.0, 0.6, 0.8]), np.radians(deg))
    return HandEyeProblem("moving", p.camera, p.observations, poses)


def test_one_bad_pose_is_named_by_its_array_element_in_the_error_and_in_the_diagnostic():
    """Session 9's leftover: the error carried ``base_H_tool (robot_poses.files in a manifest)``, the result's
    diagnostic ``robot_poses.files``. A library user is now named the Python argument in both: the robot pose's
    element ``base_H_tool[4]`` (seed 2, 30 deg: no start values fit, refused; seed 0, 10 deg: calibrated, the
    result's input-mistake diagnostic)."""
    with pytest.raises(InputMistakeError) as err:
        calibrate(_one_pose_turned(2, 30.0), warn=False)
    assert err.value.mistake == "bad-pose" and err.value.parameter == "base_H_tool[4]", str(err.value)
    result = calibrate(_one_pose_turned(0, 10.0), warn=False)
    found = [d for d in result.diagnostics if d.code == "input-mistake"]
    assert len(found) == 1 and found[0].images == (4,) and found[0].parameters["mistake"] == "bad-pose"
    assert found[0].parameters["key"] == "base_H_tool[4]"
