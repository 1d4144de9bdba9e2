"""The jobs behind the commands (graphcal.app): their records say what was computed, what was written, the verdict."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil

import numpy as np
import pytest

from graphcal.app import (
    CalibrationRun,
    DatasetCheck,
    DemoRun,
    calibrate_dataset,
    check_dataset,
    convert_pose,
    write_demo,
)
from graphcal.app.common import input_pose_check
from graphcal.app.convert import read_pose
from graphcal.datasets import load_dataset
from graphcal.errors import InputError
from graphcal.io.results import OutputExistsError, read_result
from graphcal.pose import halcon_pose_to_matrix, invert


@pytest.fixture(scope="module")
def demo():
    from test_cli import demo_output

    return demo_output()


# ------------------------------------------------------------------------------------------------ numbering
def test_check_diagnostics_name_the_data_sets_images():
    """The input-pose check's images are given in the data set's numbers, and each audience names them its way."""
    from graphcal.input_check import input_pose_diagnostics
    from graphcal.synthetic import make_scene

    scene = make_scene("moving", num_images=4, pixel_noise=0.0, seed=1)
    robot = scene.problem.base_H_tool.copy()
    robot[3, :3, 3] += 0.05  # the fourth pose 5 cm off: its pairs do not match what the camera saw
    used = [0, 2, 3, 5]
    # The default tolerances name the image; HALCON's (given) list its pairs too.
    named = input_pose_diagnostics(robot, scene.cam_H_cal, images=used)
    assert [(d.code, d.images) for d in named] == [("input-pose-image", (5,))]
    assert "robot pose of image img5.png disagrees" in named[0].format(lambda i: f"img{i}.png")
    found = input_pose_diagnostics(robot, scene.cam_H_cal, 0.05, 0.005, images=used)
    pairs = [d for d in found if d.code == "input-pose-pair"]
    assert {d.images for d in pairs} == {(0, 5), (2, 5), (3, 5)}
    sentence = next(d for d in pairs if d.images == (2, 5))
    assert sentence.message.startswith("Inconsistent pose pair (2,5): ")
    assert "robot pose and image 2 and 5 belong together" in sentence.message
    named = sentence.format(lambda i: f"img{i}.png")
    assert "pair (img2.png,img5.png)" in named and "image img2.png and img5.png belong together" in named


# ------------------------------------------------------------------------------------------------ check
def test_check_dataset_of_a_good_data_set(demo):
    check = check_dataset(load_dataset(demo / "data" / "moving"))
    assert isinstance(check, DatasetCheck) and check.ok and check.problems == ()
    assert check.setup == "moving" and check.kind == "images" and check.usable == (0, 1, 2, 3)
    assert [row.status for row in check.images] == ["marks"] * 4
    row = check.images[0].as_dict()
    assert list(row) == ["index", "name", "status", "marks", "pnp_rms_px"] and row["marks"] == 49
    assert row["pnp_rms_px"] < 0.1
    with pytest.raises(dataclasses.FrozenInstanceError):
        check.usable = ()


def test_check_dataset_names_images_by_their_data_set_numbers(demo, tmp_path):
    folder = tmp_path / "d"
    shutil.copytree(demo / "data" / "moving", folder)
    (folder / "images" / "image-2.png").unlink()
    shutil.copy(folder / "robot_poses" / "base_H_tool-1.dat", folder / "robot_poses" / "base_H_tool-4.dat")
    check = check_dataset(load_dataset(folder))
    assert not check.ok and check.usable == (0, 2, 3)
    assert check.images[1].as_dict() == {
        "index": 1,
        "name": "images/image-2.png",
        "status": "failed",
        "reason": check.images[1].reason,
    }
    # Data-set image 3 (robot pose 4) is the wrong one: the check names it by its data-set number, not as 2.
    named = [d for d in check.diagnostics if d.code == "input-pose-image"]
    assert [d.images for d in named] == [(3,)], check.input_pose_warnings
    assert named[0].message.startswith("The robot pose of image 3 disagrees")
    assert check.problems[-1].startswith("images/image-2.png: ")


# ------------------------------------------------------------------------------------------------ calibrate
def test_calibrate_dataset_returns_what_it_wrote(demo, tmp_path):
    dataset = load_dataset(demo / "data" / "stationary")
    stages = []

    def record(name):
        stages.append(name)
        return contextlib.nullcontext(lambda i, n, image: None)

    run = calibrate_dataset(dataset, tmp_path / "res", options={"robust": "huber"}, stages=record)
    assert isinstance(run, CalibrationRun) and run.converged and stages == ["report"]
    assert run.out == (tmp_path / "res").absolute() and run.files[0] == "result.json"
    assert sorted(run.files) == sorted(p.relative_to(run.out).as_posix() for p in run.out.rglob("*") if p.is_file())
    assert run.image_names == tuple(dataset.image_label(i) for i in dataset.used_images()) and len(run.image_names) == 4
    assert run.kind == "images" and run.dataset == "graphcal-demo-stationary"
    assert run.notes[0].startswith("Data set: ") and "reference" in run.notes[1]
    assert set(run.reference_errors) == {"cam_H_base", "tool_H_cal"}
    saved = read_result(run.out / "result.json")
    assert saved.document["options"] == {"robust": "huber"}
    np.testing.assert_array_equal(saved.poses["cam_H_base"], run.result.poses["cam_H_base"])
    summary = run.summary()
    assert set(summary["poses"]) == {"cam_H_base", "tool_H_cal"} and "base_H_cam" in summary["derived"]
    assert summary["reference_errors"] == run.dataset_info["reference_errors"]
    json.dumps(summary, allow_nan=False)  # JSON values only
    with pytest.raises(OutputExistsError):
        calibrate_dataset(dataset, tmp_path / "res")
    again = calibrate_dataset(dataset, tmp_path / "res", force=True, robot=None, report=False)
    assert again.check == () and "report.html" not in again.files


# ------------------------------------------------------------------------------------------------ demo
def test_write_demo_without_rendering(tmp_path):
    seen = []
    run = write_demo(
        tmp_path / "demo", num_images=4, setups=("stationary",), render=False, report=False, on_setup=seen.append
    )
    assert isinstance(run, DemoRun) and run.converged and not run.rendered
    (setup,) = run.setups
    assert seen == [setup] and setup.setup == "stationary" and setup.used == 4 and setup.data is None
    assert set(setup.errors) == {"cam_H_base", "tool_H_cal"}
    assert all(rot < 0.1 and trans < 1e-3 for rot, trans in setup.errors.values())
    assert setup.facade["NumErrors"][-1] < 1e-3 and "cam_H_base_difference" in setup.facade
    assert json.loads((run.out / "demo.json").read_text()) == json.loads(json.dumps(run.summary()))
    assert all((run.out / f).is_file() for f in setup.files)
    with pytest.raises(InputError, match="num_images"):
        write_demo(tmp_path / "other", num_images=2)
    with pytest.raises(InputError, match="setups"):
        write_demo(tmp_path / "other", setups=("sideways",))


# ------------------------------------------------------------------------------------------------ convert
def test_read_and_convert_a_pose(tmp_path):
    given = read_pose("halcon", [100.0, -200.0, 300.0, 10.0, 20.0, 30.0, 0], unit="mm")
    assert given.pose_type == 0 and "mm" in given.description
    np.testing.assert_allclose(given.matrix, halcon_pose_to_matrix([0.1, -0.2, 0.3, 10, 20, 30, 0]), atol=1e-12)
    pose = convert_pose(given.matrix, unit="mm", pose_type=2, invert=True, write=tmp_path / "p.dat")
    np.testing.assert_allclose(pose.matrix[:3, 3], 1000 * invert(given.matrix)[:3, 3], atol=1e-9)
    assert pose.halcon_pose[6] == 2 and pose.written == tmp_path / "p.dat" and pose.written.is_file()
    assert pose.quaternion_xyzw[3] == pytest.approx(pose.quaternion_wxyz[0]) and len(pose.hom_mat3d) == 12
    with pytest.raises(InputError):  # an existing file is replaced only with force
        convert_pose(given.matrix, write=tmp_path / "p.dat")
    convert_pose(given.matrix, write=tmp_path / "p.dat", force=True)
    with pytest.raises(InputError, match="--matrix"):
        read_pose("matrix", [1, 2, 3], name="--matrix")
    with pytest.raises(InputError, match="unit"):
        convert_pose(given.matrix, unit="inch")


# ------------------------------------------------------------------------------------------------ steps
def test_the_input_pose_check_takes_pose_pairs_and_skips_telecentric_cameras():
    from graphcal.problem import HandEyeProblem, PoseObservation
    from graphcal.synthetic import make_scene

    scene = make_scene("moving", num_images=8, seed=3, pixel_noise=0.0)
    pairs = HandEyeProblem("moving", None, [PoseObservation(c) for c in scene.cam_H_cal], scene.problem.base_H_tool)
    assert input_pose_check(pairs) == input_pose_check(scene.problem) == []

    class Telecentric:
        is_telecentric = True

    assert input_pose_check(type("Problem", (), {"camera": Telecentric()})()) == []  # not even looked at
