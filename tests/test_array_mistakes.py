"""The usual input mistakes of arrays handed to the library (no manifest, no raw numbers): calibrate names them
with an InputMistakeError as ``graphcal check`` names them in a data set, rather than a DegenerateMotionError that
says none of the usual mistakes closes the chain.

Truth: the ViSP 2022 eye-in-hand set (its robot poses as shipped are right); each case makes one mistake in them.
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import calibrate
from graphcal.array_readings import quaternion_readings
from graphcal.errors import InputError, InputMistakeError
from graphcal.problem import HandEyeProblem
from graphcal.robot import from_euler, from_euler_zyx_abc, from_position_quaternion
from graphcal.transforms import rotation_to_quaternion_wxyz

VISP = "visp_tutorial_eye_in_hand_2022"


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
