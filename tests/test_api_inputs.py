"""What the Python API says about the inputs a new user gets wrong (a trial of the library, session 7).

Each case is built from a synthetic scene with known truth (graphcal.synthetic), changed the way a user would get
it wrong; the error must name the parameter and say what was wrong, and a good variant of the same input must pass.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import graphcal
from graphcal import GraphcalWarning, HandEyeProblem, InputError, Observation, calibrate
from graphcal.extensions.multi_camera import AdditionalCamera
from graphcal.robot import from_rotation_vector
from graphcal.synthetic import make_scene

SIX = ["tx", "ty", "tz", "rx", "ry", "rz"]


@pytest.fixture(scope="module")
def scene():
    return make_scene("moving", num_images=8, seed=3)


def test_not_converged_is_an_error_diagnostic_and_a_warning(scene):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = calibrate(scene.problem, max_iterations=1)
    assert not result.converged
    first = result.diagnostics[0]
    assert first.code == "not-converged" and first.severity == "error"
    assert "max_iterations" in first.message  # the error was still falling after one iteration
    assert any("without converging" in str(w.message) for w in caught if w.category is GraphcalWarning)
    # A run that converges carries no such diagnostic.
    assert "not-converged" not in {d.code for d in calibrate(scene.problem).diagnostics}


def test_info_diagnostics_are_not_warnings(scene):
    # A program that turns warnings into errors runs a good calibration; the info findings stay in the result.
    with warnings.catch_warnings():
        warnings.simplefilter("error", GraphcalWarning)
        result = calibrate(scene.problem)
    assert all(d.severity == "info" for d in result.diagnostics)


def test_holding_every_parameter_is_refused(scene):
    with pytest.raises(InputError, match=r"^hold: holds all six parameters of both 'cam_H_tool' and 'base_H_cal'"):
        calibrate(scene.problem, start=scene.truth, hold={"cam_H_tool": SIX, "base_H_cal": SIX})
    held = calibrate(scene.problem, start=scene.truth, hold={"cam_H_tool": SIX, "base_H_cal": SIX[:5]})
    assert held.held["cam_H_tool"] == tuple(SIX)
    # Held at its start: the six parameters exactly, the (4, 4) rebuilt from them within their sines' rounding.
    np.testing.assert_allclose(held.cam_H_tool, scene.truth["cam_H_tool"], rtol=0, atol=1e-15)


@pytest.mark.parametrize(("noise", "index", "unit"), [((0.001, 0.1), 1, "millimetres"), ((1.0, 0.001), 0, "degrees")])
def test_robot_noise_in_other_units_is_named(scene, noise, index, unit):
    with pytest.raises(InputError, match=rf"^robot_noise\[{index}\]: .*no robot's pose accuracy.*{unit} given\?"):
        calibrate(scene.problem, robot_noise=noise)


def test_extensions_need_distinct_names(scene):
    cam = scene.problem.camera
    obs = list(scene.problem.observations)

    def second(name):
        return AdditionalCamera(name, cam, obs, start=scene.truth["cam_H_tool"])

    with pytest.raises(InputError, match=r"^extensions\[1\]: is named 'c2' like extensions\[0\]"):
        calibrate(scene.problem, extensions=[second("c2"), second("c2")])
    with pytest.raises(InputError, match=r"^extensions\[0\]: is named 'cam_H_tool', the name of a hand-eye pose"):
        calibrate(scene.problem, extensions=[second("cam_H_tool")])


def test_marks_outside_the_camera_image_name_the_image(scene):
    p = scene.problem
    w, h = p.camera.width, p.camera.height
    inside = np.array([[-2.5, -2.5], [w + 1.5, h + 1.5]])  # within 2 px of the image's edges (at -0.5, w - 0.5)
    obs = list(p.observations)
    pts = obs[2].points_cal
    shifted = obs[2].pixels.copy()
    shifted[:13] += [w, 0.0]  # 13 of 49 marks a whole image width to the right: the camera of another image size
    bad = obs[:2] + [Observation(pts, shifted)] + obs[3:]
    with pytest.raises(InputError, match=rf"^observations\[2\]\.pixels: 13 of {len(pts)} marks lie outside the "
                       rf"camera's {w} x {h} image"):  # fmt: skip
        HandEyeProblem("moving", p.camera, bad, p.base_H_tool)
    shifted[3:13] -= [w, 0.0]  # three marks outside: gross marks, for the calibration's screen
    HandEyeProblem("moving", p.camera, obs[:2] + [Observation(pts, shifted)] + obs[3:], p.base_H_tool)
    edge = obs[2].pixels.copy()
    edge[:2] = inside
    HandEyeProblem("moving", p.camera, obs[:2] + [Observation(pts, edge)] + obs[3:], p.base_H_tool)  # accepted


def test_opencv_corner_arrays_are_taken(scene):
    o = scene.problem.observations[0]
    cv_layout = Observation(o.points_cal, o.pixels.reshape(-1, 1, 2).astype(np.float32))
    np.testing.assert_array_equal(cv_layout.pixels, o.pixels.astype(np.float32).astype(float))
    with pytest.raises(InputError, match=r"^pixels: must be numbers, got booleans$"):
        Observation(o.points_cal, o.pixels > 100)
    with pytest.raises(InputError, match=r"^points_cal: must be numbers \("):  # ragged rows
        Observation([[0.0, 0.0, 0.0], [1.0, 1.0]], o.pixels[:2])


def test_rotation_vector_in_degrees_is_named():
    with pytest.raises(InputError, match=r"^rotvec: has length 90: .*radians.*90 deg would be 1.571 rad"):
        from_rotation_vector([0.0, 0.0, 0.0], [90.0, 0.0, 0.0], unit="m")
    h = from_rotation_vector([0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0], unit="m")
    np.testing.assert_allclose(h[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)


def test_a_transposed_robot_pose_is_named(scene):
    p = scene.problem
    poses = p.base_H_tool.copy()
    poses[4] = poses[4].T
    with pytest.raises(InputError, match=r"^base_H_tool\[4\]: last row must be .*\(transposed\?"):
        HandEyeProblem("moving", p.camera, p.observations, poses)


def test_input_mistake_error_is_exported():
    assert graphcal.InputMistakeError.__mro__[1] is InputError


def test_candidate_poses_in_millimetres_are_named(scene):
    from graphcal import suggest_poses

    cands = scene.problem.base_H_tool.copy()
    cands[:, :3, 3] *= 1000.0
    with pytest.raises(
        InputError, match=r"^candidates: none of the 8 candidate poses sees the plate.*\(millimetres\?\)"
    ):
        suggest_poses(scene.problem, cands, 3)


def test_camera_to_base_names_millimetres(scene):
    result = calibrate(scene.problem)
    with pytest.raises(InputError, match=r"^points_cam: has a point 300 m from the camera"):
        result.camera_to_base([0.0, 0.0, 300.0], base_H_tool=scene.problem.base_H_tool[0])
    with pytest.raises(InputError, match=r"^points_cam: must be finite"):
        result.camera_to_base([np.nan, 0.0, 0.3], base_H_tool=scene.problem.base_H_tool[0])
    # 0.3 m in front of the camera, mapped by base_H_tool @ inv(cam_H_tool), written out:
    h = scene.problem.base_H_tool[0] @ np.linalg.inv(result.cam_H_tool)
    np.testing.assert_allclose(
        result.camera_to_base([0.0, 0.0, 0.3], base_H_tool=scene.problem.base_H_tool[0]),
        h[:3, :3] @ [0, 0, 0.3] + h[:3, 3],
    )


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_quaternions_in_the_other_order_are_not_blamed_on_the_setup(setup):
    """Quaternions written x, y, z, w and read as w, x, y, z: their rotations close as the other setup, their
    translations do not; the quaternion readings of the arrays (graphcal.array_readings: a quaternion is recovered
    from its matrix) close both, and the error names the order, not the setup."""
    import gtsam

    from graphcal import InputMistakeError
    from graphcal.robot import from_position_quaternion

    p = make_scene(setup, num_images=12, seed=0).problem
    poses = []
    for h in p.base_H_tool:
        q = gtsam.Rot3(h[:3, :3]).toQuaternion()
        poses.append(from_position_quaternion(h[:3, 3], [q.x(), q.y(), q.z(), q.w()], order="wxyz", unit="m"))
    bad = HandEyeProblem(setup, p.camera, p.observations, np.array(poses))
    with pytest.raises(InputMistakeError, match=r"built from xyzw quaternions \(scalar last\) read as wxyz") as err:
        calibrate(bad)
    assert err.value.mistake == "quaternion-order" and "other setup" not in str(err.value)
