"""The chain test of the usual input mistakes (graphcal.mistakes, graphcal.chain_fit, graphcal.datasets.readings).

Synthetic scenes with known truth: each mistake made in the robot or plate poses of a scene, the right cause and key
named; healthy scenes (pixel noise, robot noise, SCARA motion) blamed for nothing. The readings of the data-set
layer are checked against the truth they must recover.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from _scenes import perturb

from graphcal import calibrate
from graphcal.chain_fit import chain_middles, fit_as_given, invert_each
from graphcal.datasets.dataset import Dataset
from graphcal.datasets.readings import alternative_readings, halcon_readings, manifest_keys, quaternion_order_reading
from graphcal.errors import DegenerateMotionError, GraphcalWarning, InputMistakeError
from graphcal.initialize import plate_poses
from graphcal.mistakes import ManifestKeys, diagnose
from graphcal.pose import matrix_to_halcon_pose, pose_params_to_matrix
from graphcal.problem import HandEyeProblem
from graphcal.synthetic import make_scene
from graphcal.testing import scara_scene
from graphcal.transforms import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz

SETUPS = ("moving", "stationary")
_SCENES: dict = {}


def scene(setup: str, seed: int = 3):
    """(robot poses, PnP plate poses) of a 10-image scene with 0.2 px mark noise (cached)."""
    if (setup, seed) not in _SCENES:
        s = make_scene(setup, num_images=10, pixel_noise=0.2, seed=seed)
        _SCENES[setup, seed] = (s.problem.base_H_tool, plate_poses(s.problem))
    return _SCENES[setup, seed]


def with_translations_scaled(poses, factor):
    out = np.array(poses, dtype=float)
    out[:, :3, 3] *= factor
    return out


def named(diagnosis) -> str | None:
    return None if diagnosis.cause is None else diagnosis.cause.mistake


# ---------------------------------------------------------------------------------------------- healthy data
@pytest.mark.parametrize("setup", SETUPS)
def test_a_healthy_scene_is_blamed_on_nothing(setup):
    """0.2 px mark noise: PnP's rotations scatter by about 0.08 deg, above the floor, so the readings are tried."""
    robot, plates = scene(setup)
    d = diagnose(setup, robot, plates)
    assert d.tested and named(d) is None, d.summary()
    assert d.diagnostic() is None
    assert "none of the usual mistakes closes it much better" in d.summary()


def test_a_noise_free_scene_closes_below_the_floors_and_nothing_is_tried():
    s = make_scene("moving", num_images=6, pixel_noise=0.0, seed=1)
    d = diagnose("moving", s.problem.base_H_tool, plate_poses(s.problem))
    assert d.given.rotation < math.radians(0.05) and d.given.translation < 0.5e-3
    assert not d.tested and named(d) is None
    assert "no mistake to look for" in d.summary()


@pytest.mark.parametrize("setup", SETUPS)
def test_robot_noise_is_blamed_on_nothing(setup):
    """Robot errors of 0.3 deg / 2 mm: the chain closes badly, and no reading explains that."""
    robot, plates = scene(setup, seed=5)
    rng = np.random.default_rng(1)
    noisy = np.array([perturb(h, 0.3, 2.0, rng) for h in robot])
    readings = [*halcon_readings([matrix_to_halcon_pose(h, 0) for h in noisy], "m"),
                quaternion_order_reading(noisy, "xyzw")]  # fmt: skip
    d = diagnose(setup, noisy, plates, readings=readings)
    assert d.tested, "the closure is above the floors: the readings are tried"
    assert named(d) is None, d.summary()


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("rotate", [True, False], ids=["single-axis", "pure translations"])
def test_scara_motion_is_blamed_on_nothing(setup, rotate):
    """Single-axis motion leaves the closed form undetermined: the spread starts still fit the chain as given."""
    s = scara_scene(setup, num_images=10, rotate=rotate)
    d = diagnose(setup, s.problem.base_H_tool, plate_poses(s.problem))
    assert named(d) is None, d.summary()
    assert d.given.rotation < math.radians(0.5) and d.given.translation < 1e-3


# ---------------------------------------------------------------------------------------------- the mistakes
@pytest.mark.parametrize("setup", SETUPS)
def test_inverted_robot_poses_are_named_with_their_key(setup):
    robot, plates = scene(setup)
    d = diagnose(setup, invert_each(robot), plates, keys=ManifestKeys(transform="base_H_tool"))
    assert named(d) == "tool_H_base"
    assert d.cause.key == "robot_poses.transform"
    assert "set robot_poses.transform: tool_H_base" in d.summary()
    # the chain closes with the poses inverted as well as it closes on the true data
    assert d.cause.closure.rotation < 1.5 * fit_as_given(chain_middles(setup, robot), plates).rotation + 1e-6


@pytest.mark.parametrize("setup", SETUPS)
def test_the_wrong_setup_is_named(setup):
    robot, plates = scene(setup)
    other = "stationary" if setup == "moving" else "moving"
    d = diagnose(other, robot, plates)
    assert named(d) == "setup"
    assert f"set setup: {setup}" in d.summary()


@pytest.mark.parametrize("factor, actual", [(1e-3, "m"), (1e3, "mm")])
def test_the_robot_poses_length_unit_is_named(factor, actual):
    robot, plates = scene("moving")
    d = diagnose("moving", with_translations_scaled(robot, factor), plates)
    assert named(d) == "robot-unit"
    assert f"set robot_poses.unit: {actual}" in d.summary()
    # Arrays handed to the library have no manifest: the fix says what to do with them (metres).
    assert f"multiply base_H_tool's translations by {1 / factor:.4g}" in d.summary()


@pytest.mark.parametrize("factor, actual", [(1e3, "mm"), (1e-3, "m")])
def test_the_plates_length_unit_is_named(factor, actual):
    robot, plates = scene("stationary")
    keys = ManifestKeys(transform="base_H_tool", plate_key="target.mark_dist", plate_length=12.5, plate_unit="m")
    d = diagnose("stationary", robot, with_translations_scaled(plates, factor), keys=keys)
    assert named(d) == "plate-unit"
    assert d.cause.key == "target.unit" and f"set target.unit: {actual}" in d.summary()


@pytest.mark.parametrize("setup", SETUPS)
def test_a_wrong_square_size_is_named_with_the_true_size(setup):
    """The issue's example: 26.2 mm squares declared 25 mm make PnP's translations 25 / 26.2 of the truth."""
    robot, plates = scene(setup)
    keys = ManifestKeys(plate_key="target.square", plate_length=25.0, plate_unit="mm")
    d = diagnose(setup, robot, with_translations_scaled(plates, 25 / 26.2), keys=keys)
    assert named(d) == "plate-size"
    assert d.cause.key == "target.square"
    assert "set target.square: 26.2 mm (now 25 mm)" in d.summary()  # 3 digits: the fit knows it to ~0.1 %
    assert d.cause.closure.scale == pytest.approx(25 / 26.2, rel=2e-3)  # PnP noise: the scene's 0.2 px


def test_radians_written_in_halcon_pose_files_are_named():
    robot, plates = scene("moving")
    values = np.array([matrix_to_halcon_pose(h, 0) for h in robot])
    values[:, 3:6] = np.radians(values[:, 3:6])
    read = np.array([pose_params_to_matrix(v[:6], 0) for v in values])  # what a reader makes of them (degrees)
    d = diagnose("moving", read, plates, readings=halcon_readings(values, "m"))
    assert named(d) == "angles-radians"
    assert "look like radians" in d.summary()


def test_kuka_angles_written_as_halcon_type_0_are_named():
    """KUKA's A, B, C (R = Rz(A) Ry(B) Rx(C)) written into a HALCON type-0 file's r1, r2, r3."""
    robot, plates = scene("stationary")
    values = np.array([matrix_to_halcon_pose(h, 2) for h in robot])  # type 2: Rz(r3) Ry(r2) Rx(r1)
    values[:, 3:6] = values[:, 3:6][:, ::-1]  # A, B, C = r3, r2, r1 of type 2
    values[:, 6] = 0
    read = np.array([pose_params_to_matrix(v[:6], 0) for v in values])
    d = diagnose("stationary", read, plates, readings=halcon_readings(values, "m"))
    assert named(d) == "euler-order"
    assert "KUKA" in d.summary()


def test_a_quaternion_order_is_named():
    robot, plates = scene("moving")
    read = robot.copy()
    for h in read:  # w x y z written, read as x y z w
        q = rotation_to_quaternion_wxyz(h[:3, :3])
        h[:3, :3] = quaternion_wxyz_to_rotation(np.r_[q[3], q[:3]])
    d = diagnose("moving", read, plates, readings=[quaternion_order_reading(read, "xyzw")])
    assert named(d) == "quaternion-order"
    assert "set robot_poses.quaternion_order: wxyz" in d.summary()


@pytest.mark.parametrize("shift", [1, -1])
def test_a_pairing_shifted_by_one_is_named(shift):
    robot, plates = scene("moving")
    d = diagnose("moving", np.roll(robot, shift, axis=0), plates)
    assert named(d) == "pairing-shifted"
    assert "shifted by one" in d.summary()


def test_a_reversed_pairing_is_named():
    robot, plates = scene("stationary")
    d = diagnose("stationary", robot[::-1], plates)
    assert named(d) == "pairing-reversed"


@pytest.mark.parametrize("setup", SETUPS)
def test_one_bad_pose_is_named_with_its_image(setup):
    robot, plates = scene(setup)
    bad = robot.copy()
    bad[6] = perturb(bad[6], 12.0, 40.0, np.random.default_rng(4))
    d = diagnose(setup, bad, plates)
    assert named(d) == "bad-pose"
    assert d.cause.images == (6,)
    assert d.summary(lambda k: f"img{k}.png").startswith("the robot pose of img6.png does not fit")


def test_all_poses_equal_are_named():
    robot, plates = scene("moving")
    d = diagnose("moving", np.repeat(robot[:1], len(robot), axis=0), plates)
    assert named(d) == "poses-equal"
    assert d.cause.key == "robot_poses.files"


# ---------------------------------------------------------------------------------------------- the records
def test_the_finding_is_an_error_diagnostic_and_an_error_that_name_the_key():
    robot, plates = scene("moving")
    d = diagnose("moving", invert_each(robot), plates)
    finding = d.diagnostic()
    assert finding.code == "input-mistake" and finding.severity == "error"
    assert finding.parameters["key"] == "robot_poses.transform"
    assert finding.parameters["given_rotation_deg"] > 10 * finding.parameters["rotation_deg"]
    error = d.error()
    assert isinstance(error, InputMistakeError) and error.parameter == "robot_poses.transform"
    assert error.mistake == "tool_H_base"
    json.dumps(d.as_dict())  # plain JSON values


def _inverted(seed: int) -> HandEyeProblem:
    p = make_scene("moving", num_images=8, pixel_noise=0.2, seed=seed).problem
    return HandEyeProblem("moving", p.camera, p.observations, invert_each(p.base_H_tool))


def test_the_library_names_the_mistake_when_start_values_fail():
    """calibrate() on inverted robot poses (seed 0: no start value reproduces the plate poses): the error says why."""
    with pytest.raises(InputMistakeError, match="robot_poses.transform") as info:
        calibrate(_inverted(0))
    assert "invert every robot pose" in str(info.value) and info.value.parameter == "base_H_tool"


def test_the_library_names_the_mistake_when_the_chain_closes_badly():
    """Seed 2: the inverted poses still give start values (median misfit under 5 deg), the fit ends at 61 px; the
    result carries the cause as an error-severity diagnostic."""
    with pytest.warns(GraphcalWarning, match="the robot poses look like tool_H_base"):
        result = calibrate(_inverted(2))
    found = [d for d in result.diagnostics if d.code == "input-mistake"]
    assert len(found) == 1 and found[0].severity == "error"
    # A library user is named the Python argument, in the diagnostic as in the error (the manifest key in the text).
    assert found[0].parameters["key"] == "base_H_tool" and "robot_poses.transform" in found[0].message
    quiet = calibrate(_inverted(2), diagnose_mistakes=False)  # what the cross-check's folds ask for
    assert all(d.code != "input-mistake" for d in quiet.diagnostics)


def test_a_healthy_calibration_with_robot_errors_carries_no_input_mistake():
    """Robot errors of 0.2 deg / 1 mm put the chain far above the floor: the mistakes are tried, none is named."""
    p = make_scene("stationary", num_images=8, pixel_noise=0.2, seed=2).problem
    rng = np.random.default_rng(3)
    noisy = HandEyeProblem("stationary", p.camera, p.observations, [perturb(h, 0.2, 1.0, rng) for h in p.base_H_tool])
    result = calibrate(noisy)
    assert result.error_budget.chain_rms > 3 * result.error_budget.floor_rms  # the test ran
    assert all(d.code != "input-mistake" for d in result.diagnostics)


def test_an_unexplained_start_failure_says_that_no_usual_mistake_fits():
    """Robot poses that belong to no image: the start values fail, and no usual mistake closes the chain."""
    s = make_scene("moving", num_images=8, pixel_noise=0.2, seed=2)
    p = s.problem
    other = make_scene("moving", num_images=8, pixel_noise=0.2, seed=9).problem.base_H_tool
    wrong = HandEyeProblem("moving", p.camera, p.observations, other)
    with pytest.raises(DegenerateMotionError, match="none of the usual mistakes"):
        calibrate(wrong)


# ---------------------------------------------------------------------------------------------- the readings
def test_halcon_readings_recover_the_truth_they_stand_for():
    """Each reading of mistaken values equals the true poses (to rounding) when its mistake was made."""
    robot, _ = scene("moving")
    true_values = np.array([matrix_to_halcon_pose(h, 0) for h in robot])
    radians = true_values.copy()
    radians[:, 3:6] = np.radians(radians[:, 3:6])
    by_kind = {r.cause.split(" (")[0]: r for r in halcon_readings(radians, "m")}
    recovered = next(r for k, r in by_kind.items() if "radians" in k).base_H_tool
    assert np.max(np.abs(recovered - robot)) < 1e-9  # degrees -> radians -> degrees: float rounding only
    swapped = np.array([matrix_to_halcon_pose(h, 2) for h in robot])
    swapped[:, 6] = 0
    readings = halcon_readings(swapped, "m")
    assert min(np.max(np.abs(r.base_H_tool - robot)) for r in readings) < 1e-9


def test_halcon_readings_of_degrees_do_not_offer_radians():
    robot, _ = scene("moving")
    values = np.array([matrix_to_halcon_pose(h, 0) for h in robot])
    assert np.any(np.abs(values[:, 3:6]) > 2 * math.pi)  # degrees as HALCON writes them, 0 ... 360
    assert all(r.mistake != "angles-radians" for r in halcon_readings(values, "m"))


@pytest.mark.parametrize("declared", ["xyzw", "wxyz"])
def test_the_quaternion_reading_undoes_the_order_mistake(declared):
    robot, _ = scene("stationary")
    read = robot.copy()
    for h in read:
        q = rotation_to_quaternion_wxyz(h[:3, :3])
        written = q if declared == "xyzw" else np.r_[q[1:], q[0]]  # the other order written
        wxyz = np.r_[written[3], written[:3]] if declared == "xyzw" else written
        h[:3, :3] = quaternion_wxyz_to_rotation(wxyz)
    reading = quaternion_order_reading(read, declared)
    assert np.max(np.abs(reading.base_H_tool - robot)) < 1e-9


def _dataset(manifest: dict, folder: Path, robot) -> Dataset:
    return Dataset("t", folder, manifest["setup"], None, None, [f"image-{i}.png" for i in range(len(robot))],
                   np.asarray(robot), [None] * len(robot), manifest=manifest)  # fmt: skip


def test_the_data_sets_readings_and_keys_come_from_its_manifest(tmp_path):
    """HALCON pose files re-read from disk; the keys name the manifest's target length and pairing."""
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.plates.chessboard import Chessboard

    robot, _ = scene("moving")
    (tmp_path / "poses").mkdir()
    for i, h in enumerate(robot):
        mm = h.copy()
        mm[:3, 3] *= 1e3
        write_halcon_pose_file(matrix_to_halcon_pose(invert_each(mm[None])[0], 2), tmp_path / f"poses/p{i}.dat")
    manifest = {
        "setup": "moving", "indices": list(range(len(robot))), "images": "image-{i}.png",
        "robot_poses": {"format": "halcon_pose", "files": "poses/p{i}.dat", "unit": "mm", "transform": "tool_H_base"},
        "target": {"kind": "chessboard", "cols": 9, "rows": 6, "square": 25, "unit": "mm"},
    }  # fmt: skip
    ds = _dataset(manifest, tmp_path, robot)
    ds.target = Chessboard(9, 6, 0.025)
    readings = alternative_readings(ds)
    assert [r.mistake for r in readings] == ["euler-order"] * 3  # no radians: the values are degrees
    keys = manifest_keys(ds)
    assert (keys.transform, keys.robot_unit, keys.plate_key, keys.plate_length, keys.plate_unit) == (
        "tool_H_base", "mm", "target.square", 25.0, "mm")  # fmt: skip
    assert "indices" in keys.pairing


def test_pose_pairs_name_their_own_keys():
    """Measured target poses: the flip may be the target poses' direction too, the unit is target_poses.unit."""
    robot, plates = scene("stationary")
    keys = ManifestKeys(transform="base_H_tool", pose_pairs=True, target_transform="cam_H_target", target_unit="m")
    flipped = diagnose("moving", robot, plates, keys=keys)
    assert named(flipped) == "setup"
    assert "or target_poses.transform: target_H_cam" in flipped.summary()
    scaled = diagnose("stationary", robot, with_translations_scaled(plates, 1e-3), keys=keys)
    assert named(scaled) == "plate-unit" and scaled.cause.key == "target_poses.unit"
