"""HALCON's check_hand_eye_calibration_input_poses and its Pythonic counterpart."""

from __future__ import annotations

import importlib.util
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

from graphcal import halcon
from graphcal.datasets import load_dataset
from graphcal.errors import InputError
from graphcal.initialize import plate_poses
from graphcal.input_check import (
    HALCON_CODES,
    MIN_ROTATION_NOISE,
    check_input_poses,
    check_problem,
    data_tolerances,
    input_pose_diagnostics,
    screw_motions,
    screw_parameters,
)
from graphcal.pose import matrix_to_halcon_pose, rotation_about_axis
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


# ------------------------------------------------------------------------------------------ against the old check
def _reference():
    """bench/_input_check_reference.py: graphcal.input_check before issue 14 (one pair at a time)."""
    path = Path(__file__).resolve().parents[1] / "bench" / "_input_check_reference.py"
    spec = importlib.util.spec_from_file_location("_input_check_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rigid(rng, angle_deg=None):
    axis = rng.normal(size=3)
    angle = math.radians(rng.uniform(0, 180) if angle_deg is None else angle_deg)
    h = np.eye(4)
    h[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), angle)
    h[:3, 3] = rng.normal(scale=0.3, size=3)
    return h


def test_screw_motions_equal_the_reference_one_matrix_at_a_time():
    rng = np.random.default_rng(4)
    cases = [_rigid(rng) for _ in range(40)] + [_rigid(rng, a) for a in (0.0, 1e-7, 179.99999, 180.0)]
    cases += [np.eye(4)]
    reference = _reference()
    theta, pitch, axis = screw_motions(np.array(cases))
    for k, h in enumerate(cases):
        t_ref, d_ref, a_ref = reference.screw_parameters(h)
        # Both evaluate the same formulas in float64, element-wise or per matrix: rounding apart (1e-12 rad, 1e-12 m).
        assert abs(theta[k] - t_ref) <= 1e-12
        sign = 1.0 if axis[k] @ a_ref >= 0 else -1.0  # a half turn's axis has no sign (eigh may pick either)
        assert abs(pitch[k] - sign * d_ref) <= 1e-12
        np.testing.assert_allclose(axis[k], sign * a_ref, atol=1e-9)


def _records(diagnostics, translation_key):
    """(code, images, counts) of each diagnostic and its two differences (deg, m) where it has them."""
    keys, diffs = [], []
    for d in diagnostics:
        counts = {k: v for k, v in d.parameters.items() if k not in ("rotation_deg", translation_key)}
        keys.append((d.code, d.images, sorted(counts.items())))
        if d.code == "input-pose-pair":
            scale = 1000.0 if translation_key == "translation" else 1.0
            diffs.append((d.parameters["rotation_deg"], d.parameters[translation_key] * scale))
    return keys, np.array(diffs).reshape(-1, 2)


def _reference_cases():
    out = []
    for setup, seed in (("moving", 1), ("stationary", 2), ("moving", 5)):
        scene = make_scene(setup, num_images=10, pixel_noise=0.3, seed=seed)
        robot = scene.problem.base_H_tool.copy()
        out.append((robot, scene.cam_H_cal))
        bad = robot.copy()
        bad[[1, 6]] = bad[[6, 1]]
        bad[3, :3, 3] += 0.02
        out.append((bad, scene.cam_H_cal))
    scara = scara_scene("moving")
    out.append((scara.problem.base_H_tool, scara.cam_H_cal))
    return out


@pytest.mark.parametrize("tolerances", [(0.05, 0.005), (0.01, 0.001), (0.001, 0.0002)])
@pytest.mark.parametrize("robot", ["articulated", "scara"])
def test_given_tolerances_find_what_the_old_check_found(tolerances, robot):
    """With tolerances given the check is HALCON's and the old one's: the same pairs, counts and differences.

    Differences agree to 1e-9 deg and 1e-9 mm (both compute the same float64 formulas, batched or one pair at a
    time: rounding only); a pair within rounding of its tolerance could go either way, none is here.
    """
    reference = _reference()
    for robot_poses, plates in _reference_cases():
        old = reference.input_pose_diagnostics(robot_poses, plates, *tolerances, robot=robot)
        new = [
            d for d in input_pose_diagnostics(robot_poses, plates, *tolerances, robot=robot) if d.code in HALCON_CODES
        ]
        old_keys, old_diffs = _records(old, "translation")
        new_keys, new_diffs = _records(new, "translation_mm")
        assert new_keys == old_keys
        np.testing.assert_allclose(new_diffs, old_diffs, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------ the default rule
def _perturbed(robot, k, deg=5.0, mm=20.0, axis=(1.0, 1.0, 1.0), shift=(1.0, -1.0, 0.0)):
    """Robot pose ``k`` turned by ``deg`` about ``axis`` (tool frame) and shifted by ``mm`` along ``shift``."""
    delta = np.eye(4)
    delta[:3, :3] = rotation_about_axis(np.array(axis) / np.linalg.norm(axis), math.radians(deg))
    delta[:3, 3] = np.array(shift) / np.linalg.norm(shift) * mm / 1000.0
    out = np.array(robot, dtype=float).copy()
    out[k] = out[k] @ delta
    return out


def _codes(found):
    return [(d.code, d.images) for d in found]


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_default_tolerances_name_a_bad_pose_and_two_swapped_images(setup):
    scene = make_scene(setup, num_images=12, pixel_noise=0.2, seed=7)
    robot, plates = scene.problem.base_H_tool, plate_poses(scene.problem)
    assert input_pose_diagnostics(robot, plates) == []
    for k in (0, 5, 11):
        found = input_pose_diagnostics(_perturbed(robot, k), plates)
        assert _codes(found) == [("input-pose-image", (k,))]
        message = found[0].message
        assert f"robot pose of image {k} disagrees" in message
        assert re.search(r"[\d.]+ deg in screw angle and [\d.]+ mm along the screw axis", message), message
    swapped = robot.copy()
    swapped[[2, 9]] = swapped[[9, 2]]
    assert _codes(input_pose_diagnostics(swapped, plates)) == [("input-pose-image", (2,)), ("input-pose-image", (9,))]


def test_default_tolerances_follow_the_noise_put_in():
    """The data's rotation noise grows with the robot's (known) noise; clean data get the floor."""
    scene = make_scene("moving", num_images=20, pixel_noise=0.1, seed=3)
    plates = plate_poses(scene.problem)
    clean = data_tolerances(scene.problem.base_H_tool, plates)
    assert clean.source == "data" and clean.rotation == MIN_ROTATION_NOISE and clean.translation_noise >= 0
    rng = np.random.default_rng(0)
    found = []
    for sigma_deg in (0.3, 1.5):
        robot = scene.problem.base_H_tool.copy()
        for k in range(len(robot)):
            v = rng.normal(scale=math.radians(sigma_deg), size=3)
            robot[k, :3, :3] = robot[k, :3, :3] @ rotation_about_axis(v / np.linalg.norm(v), np.linalg.norm(v))
        tol = data_tolerances(robot, plates)
        found.append(tol.rotation_noise)
        assert input_pose_diagnostics(robot, plates) == []  # noisy but healthy: nothing named
    # The angle of a relative motion differs by the noise of two poses along one axis: about sqrt(2) sigma.
    for sigma_deg, noise in zip((0.3, 1.5), found):
        assert 0.6 * math.sqrt(2) * sigma_deg < math.degrees(noise) < 1.5 * math.sqrt(2) * sigma_deg


def test_a_systematic_error_is_one_finding_not_every_image():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=3)
    robot = scene.problem.base_H_tool.copy()
    robot[:, :3, 3] *= 1000.0  # millimetres read as metres
    found = input_pose_diagnostics(robot, plate_poses(scene.problem))
    assert [d.code for d in found] == ["input-poses-disagree"]
    assert "12 of the 12 images" in found[0].message and "length unit" in found[0].message


def test_halcon_facade_keeps_halcons_semantics():
    """The facade returns HALCON's warnings only (not the images graphcal names), at the tolerances given."""
    scene = make_scene("moving", num_images=8, pixel_noise=0.0, seed=2)
    robot = _perturbed(scene.problem.base_H_tool, 4, deg=30.0, mm=100.0)
    warnings = halcon.check_hand_eye_calibration_input_poses(_flat(robot), _flat(scene.cam_H_cal), 0.05, 0.005)
    library = check_input_poses(robot, scene.cam_H_cal, 0.05, 0.005)
    assert warnings and all(w.startswith("Inconsistent pose pair") for w in warnings)
    assert warnings == [w for w in library if not w.startswith("The robot pose of image")]
    assert any(w.startswith("The robot pose of image 4 disagrees") for w in library)
    assert all(re.search(r"[\d.]+ deg, translations along the screw axis by [\d.]+ mm", w) for w in warnings)


#: Parameters that are counts or ratios (no unit); every other one names its unit (``_deg``, ``_mm``).
COUNTS = {"count", "pairs", "total", "limit", "rotated", "tilted", "axis_pairs", "tolerances"}


def test_every_message_states_its_units():
    """Each quantity a message quotes is followed by its unit (deg, mm); its parameter's name says the unit."""
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=2)
    robot = _perturbed(scene.problem.base_H_tool, 4, deg=30.0, mm=100.0)
    systematic = scene.problem.base_H_tool.copy()
    systematic[:, :3, 3] *= 1000.0
    scara = scara_scene("moving")
    found = input_pose_diagnostics(robot, scene.cam_H_cal, 0.05, 0.005) + input_pose_diagnostics(robot, scene.cam_H_cal)
    found += input_pose_diagnostics(systematic, scene.cam_H_cal)
    found += input_pose_diagnostics(scara.problem.base_H_tool, scara.cam_H_cal)
    flat = scara_scene("moving", rotate=False)
    found += input_pose_diagnostics(flat.problem.base_H_tool, flat.cam_H_cal)
    codes = {d.code for d in found}
    assert {"input-pose-pair", "input-pose-image", "input-poses-disagree", "input-robot-maybe-scara"} <= codes
    assert "input-poses-not-rotated" in codes
    for d in found:
        for name in d.parameters:
            assert name in COUNTS or name.endswith(("_deg", "_mm")), (d.code, name)
        for name, word in re.findall(r"\{(\w+)(?::[^}]*)?\}( \w+)?", d.template):
            if name.endswith("_deg"):
                assert word == " deg", (d.code, name, d.template)
            elif name.endswith("_mm"):
                assert word == " mm", (d.code, name, d.template)
        assert "in length" not in d.message


# ------------------------------------------------------------------------------------------ real data sets
_REAL: dict = {}


def _real(data_dir, name):
    """(base_H_tool, cam_H_cal) of a published set, loaded with its manifest (plate poses by PnP for images)."""
    if name not in _REAL:
        folder = data_dir / name
        if not folder.is_dir():
            pytest.skip(f"{folder} not found")
        manifest = Path(__file__).resolve().parents[1] / "examples" / "datasets" / f"{name}.yaml"
        problem = load_dataset(folder, manifest=manifest).problem()
        _REAL[name] = (problem, problem.base_H_tool, plate_poses(problem))
    return _REAL[name]


@pytest.mark.parametrize("name", ["tabb_rwhe_dataset1", "rct_test_set_10x10_eye_in_hand"])
def test_real_sets_are_quiet(data_dir, name):
    """Sets whose calibration shows no wrong pose get no finding (the old check listed 30 and 14 pairs)."""
    _, robot, plates = _real(data_dir, name)
    assert input_pose_diagnostics(robot, plates) == []


def test_camodocal_gets_one_finding_the_image_its_calibration_fits_worst(data_dir):
    """camodocal_example_eye_to_hand (42 noisy AR-tag poses): one image named, the one whose pose-chain error after
    calibrating is largest by far (the old check listed 48 pairs)."""
    problem, robot, plates = _real(data_dir, "camodocal_example_eye_to_hand")
    found = input_pose_diagnostics(robot, plates)
    assert [d.code for d in found] == ["input-pose-image"]
    named = found[0].images[0]
    result = calibrate_quietly(problem)
    errors = result.error_pose.rotation_deg
    assert named == int(np.argmax(errors)) and errors[named] > 5 * np.median(errors)


def calibrate_quietly(problem):
    import warnings as _warnings

    from graphcal.calibration import calibrate
    from graphcal.errors import GraphcalWarning

    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", GraphcalWarning)
        return calibrate(problem)


def _far_pair(robot):
    """The two images whose robot poses differ most in rotation (a swap that must show)."""
    m = len(robot)
    i, j = np.triu_indices(m, 1)
    traces = np.einsum("pij,pij->p", robot[i, :3, :3], robot[j, :3, :3])
    p = int(np.argmin(traces))
    return int(i[p]), int(j[p])


@pytest.mark.parametrize(
    "name, deg, mm, images",
    [
        # 5 deg / 20 mm: the case, ten times tabb's noise (0.41 deg per pair).
        ("tabb_rwhe_dataset1", 5.0, 20.0, (0, 20, 41, 87)),
        # rct's pairs differ by 2.9 deg (robust sigma): a bad pose must be well beyond that to be named.
        ("rct_test_set_10x10_eye_in_hand", 40.0, 100.0, (0, 7, 14)),
        # camodocal's noise is 1.7 deg, and its image 36 is named as published.
        ("camodocal_example_eye_to_hand", 17.0, 50.0, (3, 20)),
    ],
)
def test_real_sets_name_a_bad_pose_and_swapped_images(data_dir, name, deg, mm, images):
    _, robot, plates = _real(data_dir, name)
    published = {d.images[0] for d in input_pose_diagnostics(robot, plates)}
    for k in images:
        named = {d.images[0] for d in input_pose_diagnostics(_perturbed(robot, k, deg, mm), plates)}
        assert named - published == {k}, (k, named)
    a, b = _far_pair(robot)
    swapped = robot.copy()
    swapped[[a, b]] = swapped[[b, a]]
    named = {d.images[0] for d in input_pose_diagnostics(swapped, plates)}
    assert named - published == {a, b}, (a, b, named)


def test_the_check_is_fast_on_88_pose_pairs(data_dir):
    """tabb_rwhe_dataset1: 3828 pairs and 2700 rotation axes (the old check took 5-14 s of CPU)."""
    _, robot, plates = _real(data_dir, "tabb_rwhe_dataset1")
    input_pose_diagnostics(robot, plates)  # warm up numpy
    t0 = time.process_time()
    input_pose_diagnostics(robot, plates)
    input_pose_diagnostics(robot, plates, 0.05, 0.005)
    assert (time.process_time() - t0) / 2 < 1.0
