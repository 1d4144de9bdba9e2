"""Pose planning (issue 16): graphcal.suggest_poses, the rough setup and ``graphcal plan``, against independent
truth: the engine's covariance, Monte Carlo calibrations, direct projections, the known SCARA degeneracy."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from graphcal import GraphcalWarning, HandEyeProblem, InputError, Observation, calibrate, suggest_poses
from graphcal.cli import EXIT_OK, main
from graphcal.planning import Constraints, plan_poses
from graphcal.planning.information import LinearModel, image_information, sandwich
from graphcal.planning.objectives import make_objective
from graphcal.planning.rough_setup import plan_first_poses, rough_setup_from_dict
from graphcal.planning.suggest import camera_pose_sigmas, model_from_result
from graphcal.planning.views import cone_views
from graphcal.synthetic import halcon_plate_points, make_scene, scara_robot_poses, true_poses
from graphcal.testing import scara_scene
from graphcal.transforms import invert


def _quiet_calibrate(problem, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        return calibrate(problem, **kw)


def _truth_model(setup: str, pixel_sigma: float = 0.2) -> LinearModel:
    truth = true_poses(setup)
    x, z = (truth[n] for n in (("cam_H_tool", "base_H_cal") if setup == "moving" else ("cam_H_base", "tool_H_cal")))
    from graphcal.synthetic import default_camera

    return LinearModel(setup, default_camera(), x, z, halcon_plate_points(), pixel_sigma)


def _simulate(model: LinearModel, base_H_tool: np.ndarray, noise: float, rng) -> HandEyeProblem:
    c = model.plate_in_camera(base_H_tool)
    obs = []
    for ci in c:
        uv = model.camera.project(model.points_cal @ ci[:3, :3].T + ci[:3, 3])
        obs.append(Observation(model.points_cal, uv + rng.normal(0.0, noise, uv.shape)))
    return HandEyeProblem(model.setup, model.camera, obs, base_H_tool)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_information_of_the_images_taken_is_the_engines_covariance(setup):
    # Independent truth: the engine's Marginals-equivalent covariance (its own Jacobians, gtsam). Bound: 1e-6
    # relative (two summation orders of the same normal equations).
    scene = make_scene(setup, num_images=8, seed=5)
    result = _quiet_calibrate(scene.problem, model="pixel-noise")
    _, (h, s), _ = model_from_result(scene.problem, result)
    assert not s.any()  # the pixel-noise model has no per-image error
    mine = np.linalg.inv(h)
    order = list(range(6, 12)) + list(range(6))  # the Covariance record puts the plate pose first
    engine = result.covariance.tangent[:12, :12]
    np.testing.assert_allclose(mine[np.ix_(order, order)], engine, rtol=1e-6, atol=1e-18)


def test_sandwich_with_the_per_image_error_matches_the_budget_covariance():
    # A scene with a clear per-image error: the budget finds it; the planner's sandwich over the same images,
    # with the budget's sizes, is the budget's covariance (which also screens images: bound 10 % on the sigmas).
    rng = np.random.default_rng(3)
    scene = make_scene("moving", num_images=15, seed=7, pixel_noise=0.1)
    noisy = []
    for t in scene.problem.base_H_tool:
        eps = np.r_[rng.normal(0, math.radians(0.05), 3), rng.normal(0, 0.5e-3, 3)]
        import gtsam

        noisy.append(t @ gtsam.Pose3.Expmap(eps).matrix())
    problem = HandEyeProblem("moving", scene.problem.camera, scene.problem.observations, np.array(noisy))
    result = _quiet_calibrate(problem, model="per-image")
    assert "per_image" in result.covariance.components
    _, (h, s), _ = model_from_result(problem, result)
    assert s.any()
    mine = sandwich(h, s)
    order = list(range(6, 12)) + list(range(6))
    sd_mine = np.sqrt(np.diag(mine[np.ix_(order, order)]))
    sd_engine = np.sqrt(np.diag(result.covariance.tangent[:12, :12]))
    np.testing.assert_allclose(sd_mine, sd_engine, rtol=0.10)


def test_greedy_choice_beats_random_choices_on_the_a_optimal_criterion():
    scene = make_scene("moving", num_images=3, seed=11)
    result = _quiet_calibrate(scene.problem)
    model, (h0, s0), _ = model_from_result(scene.problem, result)
    cands = cone_views(model, 500, 40.0, seed=2)
    plan = plan_poses(scene.problem, cands, 5, objective="a-optimal", result=result)
    assert len(plan.indices) == 5
    goal = make_objective("a-optimal", model.camera_pose, plan.length_scale)
    info = image_information(model, cands)

    def criterion(idx):
        return float(goal.value(sandwich(h0 + info.h[idx].sum(0), s0 + info.s[idx].sum(0))))

    planned = criterion(plan.indices)
    # The plan's own prediction is the criterion recomputed here (ridge 1e-9: bound 1e-6 relative).
    assert plan.sizes[-1] == pytest.approx(math.sqrt(planned), rel=1e-6)
    rng = np.random.default_rng(0)
    random = [criterion(rng.choice(np.flatnonzero(plan.usable), 5, replace=False)) for _ in range(50)]
    assert planned < min(random)
    assert np.all(np.diff(plan.sizes) < 0)  # every pick lowers the predicted error


def test_predicted_covariance_matches_monte_carlo():
    # The plan's predicted sigmas of tool_H_cam against 40 calibrations with fresh pixel noise at the chosen poses
    # (linearised at the truth). RMS of 40 x 3 squared errors: relative sd about 7 %; bound 25 %.
    model = _truth_model("moving", pixel_sigma=0.3)
    cands = cone_views(model, 400, 40.0, seed=4)
    rng = np.random.default_rng(8)
    first = _simulate(model, cands[:3], 0.3, rng)
    result = _quiet_calibrate(first, pixel_sigma=0.3, model="pixel-noise")
    plan = plan_poses(first, cands[3:], 5, objective="points", result=result)
    poses = np.concatenate([cands[:3], cands[3:][plan.indices]])
    truth_own = invert(model.camera_pose)
    t_err, r_err = [], []
    for _ in range(40):
        r = _quiet_calibrate(_simulate(model, poses, 0.3, rng), pixel_sigma=0.3, model="pixel-noise")
        own = invert(r.camera_pose)
        t_err.append(np.sum((own[:3, 3] - truth_own[:3, 3]) ** 2))
        rel = truth_own[:3, :3].T @ own[:3, :3]
        r_err.append(math.acos(min(1.0, (np.trace(rel) - 1) / 2)) ** 2)
    predicted_t = float(np.linalg.norm(plan.sigmas["translation"]))
    predicted_r = float(np.linalg.norm(plan.sigmas["rotation"]))
    assert math.sqrt(np.mean(t_err)) == pytest.approx(predicted_t, rel=0.25)
    assert math.sqrt(np.mean(r_err)) == pytest.approx(predicted_r, rel=0.25)


def test_unusable_candidates_are_never_chosen():
    scene = make_scene("moving", num_images=4, seed=2)
    result = _quiet_calibrate(scene.problem)
    model, _, _ = model_from_result(scene.problem, result)
    good = cone_views(model, 30, 40.0, seed=1)
    # Unusable: the flange moved 0.3 m sideways (plate out of view), turned 180 deg (plate behind the camera).
    away = good.copy()
    away[:, :3, 3] += [0.3, 0.0, 0.0]
    flipped = good @ np.diag([1.0, -1.0, -1.0, 1.0])
    cands = np.concatenate([away, flipped, good[:3]])
    plan = plan_poses(scene.problem, cands, 6, result=result)
    # Independent check of what the camera sees at each chosen pose: every mark projected inside the image with
    # the 5 % margin, in front of the camera.
    cam = result.camera
    assert len(plan.indices) == 3  # only the last three are usable
    for i in plan.indices:
        c = result.camera_pose @ invert(cands[i]) @ result.plate_pose
        p = model.points_cal @ c[:3, :3].T + c[:3, 3]
        assert (p[:, 2] > 0).all()
        uv = cam.project(p)
        assert (uv[:, 0] >= 0.05 * cam.width).all() and (uv[:, 0] <= 0.95 * cam.width).all()
        assert (uv[:, 1] >= 0.05 * cam.height).all() and (uv[:, 1] <= 0.95 * cam.height).all()
    assert set(plan.indices) <= set(np.flatnonzero(plan.usable))
    assert not plan.usable[: len(away) + len(flipped)].any()


def test_a_repeat_of_a_pose_taken_is_not_chosen():
    scene = make_scene("moving", num_images=4, seed=2)
    result = _quiet_calibrate(scene.problem)
    model, _, _ = model_from_result(scene.problem, result)
    cands = np.concatenate([scene.problem.base_H_tool, cone_views(model, 20, 40.0, seed=3)])
    picked = suggest_poses(scene.problem, cands, 10, result=result)
    assert not set(picked.tolist()) & {0, 1, 2, 3}
    # A tighter separation rule than the spacing of the views leaves fewer.
    strict = suggest_poses(
        scene.problem, cands, 10, result=result, constraints=Constraints(min_separation=10.0, min_separation_deg=180)
    )
    assert len(strict) == 0


def test_scara_candidates_report_the_parameter_no_pose_can_determine():
    scene = scara_scene("moving", num_images=8, seed=3)
    result = _quiet_calibrate(scene.problem)
    cands = scara_robot_poses(300, seed=9, centre=(0.55, 0.10, 0.45), spread=0.03)
    plan = plan_poses(scene.problem, cands, 3, result=result)
    # The known degeneracy (graphcal.engine.observability): the plate's translation along base z.
    assert len(plan.undetermined) == 1
    assert "base_H_cal.tz" in plan.undetermined[0]
    assert len(plan.indices) == 3
    # An articulated robot's candidates leave nothing undetermined.
    model, _, _ = model_from_result(scene.problem, result)
    assert plan_poses(scene.problem, cone_views(model, 200, 40.0), 3, result=result).undetermined == ()


def test_suggest_poses_refuses_bad_input():
    scene = make_scene("moving", num_images=3, seed=1)
    result = _quiet_calibrate(scene.problem)
    with pytest.raises(InputError, match="candidates.*one \\(4, 4\\) pose"):
        suggest_poses(scene.problem, np.eye(4), 2, result=result)
    with pytest.raises(InputError, match="candidates"):
        suggest_poses(scene.problem, np.ones((5, 4, 4)), 2, result=result)
    with pytest.raises(InputError, match="count"):
        suggest_poses(scene.problem, scene.problem.base_H_tool, 0, result=result)
    with pytest.raises(InputError, match="objective"):
        suggest_poses(scene.problem, scene.problem.base_H_tool, 1, objective="e-optimal", result=result)
    with pytest.raises(InputError, match="constraints"):
        suggest_poses(scene.problem, scene.problem.base_H_tool, 1, constraints={"margin": 0.1}, result=result)
    with pytest.raises(InputError, match="constraints.margin"):
        Constraints(margin=0.7)
    with pytest.raises(InputError, match="volume"):
        suggest_poses(scene.problem, scene.problem.base_H_tool, 1, volume=np.zeros((3, 2)), result=result)


def _rough_dict(tmp_path, setup="moving"):
    from graphcal.io.camera_files import write_halcon_cam_par_file
    from graphcal.plates import HalconCaltab
    from graphcal.pose import matrix_to_halcon_pose
    from graphcal.synthetic import default_camera

    write_halcon_cam_par_file(default_camera(), tmp_path / "camera.dat")
    HalconCaltab(7, 7, 0.0125, 0.5).write_descr(tmp_path / "caltab.descr")
    truth = true_poses(setup)
    names = ("tool_H_cam", "base_H_cal") if setup == "moving" else ("base_H_cam", "tool_H_cal")
    x = truth["cam_H_tool" if setup == "moving" else "cam_H_base"]
    z = truth[names[1]]
    return {
        "graphcal_plan": 1,
        "setup": setup,
        "camera": {"format": "halcon_dat", "file": "camera.dat"},
        "target": {"kind": "halcon_caltab", "file": "caltab.descr"},
        names[0]: matrix_to_halcon_pose(invert(x), 0),
        names[1]: matrix_to_halcon_pose(z, 0),
        "workspace": {"min": [-2.0, -2.0, -2.0], "max": [2.0, 2.0, 2.0]},
        "orientation": {"cone_deg": 45},
        "poses": 6,
    }


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_rough_setup_plan_gives_a_calibration_as_good_as_predicted(tmp_path, setup):
    rough = rough_setup_from_dict(_rough_dict(tmp_path, setup), tmp_path)
    poses, plan = plan_first_poses(rough)
    assert poses.shape == (6, 4, 4)
    tilt = np.degrees(np.arccos(np.clip(poses[:, :3, 2] @ rough.nominal[:, 2], -1, 1)))
    assert (tilt <= 45 + 1e-9).all()
    # The images those poses give (simulated at the rough setup's poses as the truth) calibrate, and the error is
    # within 3 predicted sigmas (the rough setup's default 0.2 px).
    rng = np.random.default_rng(1)
    problem = _simulate(rough.model, poses, 0.2, rng)
    result = _quiet_calibrate(problem, pixel_sigma=0.2)
    own_true, own = invert(rough.model.camera_pose), invert(result.camera_pose)
    sig = camera_pose_sigmas(plan.covariance, rough.model.camera_pose)
    assert np.linalg.norm(own[:3, 3] - own_true[:3, 3]) < 3 * np.linalg.norm(sig["translation"])


def test_rough_setup_box_that_excludes_every_view(tmp_path):
    doc = _rough_dict(tmp_path)
    doc["workspace"] = {"min": [5.0, 5.0, 5.0], "max": [6.0, 6.0, 6.0]}
    with pytest.raises(InputError, match="workspace"):
        plan_first_poses(rough_setup_from_dict(doc, tmp_path))


def test_cli_plan_dataset_and_rough_setup(tmp_path, capsys):
    import yaml

    assert main(["demo", "--out", str(tmp_path / "demo"), "--images", "5", "--quiet"]) == EXIT_OK
    capsys.readouterr()
    data = tmp_path / "demo" / "data" / "moving"
    assert main(["plan", str(data), "--next", "3", "--json"]) == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["indices"]) == 3 and len(doc["base_H_tool"]) == 3
    assert doc["predicted_mm"][0] > doc["predicted_mm"][-1]
    assert doc["undetermined"] == []
    # SCARA-like candidates (--dof 4) alone leave the plate's height undetermined (the demo's images, from an
    # articulated robot, determine it), and the command says so.
    assert main(["plan", str(data), "--next", "2", "--dof", "4"]) == EXIT_OK
    captured = capsys.readouterr()
    assert "candidate poses alone cannot determine base_H_cal.tz" in captured.err
    assert "weakest parameter" in captured.out

    rough = _rough_dict(tmp_path)
    (tmp_path / "rough.yaml").write_text(yaml.safe_dump(rough))
    out = tmp_path / "first"
    assert main(["plan", str(tmp_path / "rough.yaml"), "--out", str(out), "--poses", "4", "--format", "json_4x4"]) == 0
    poses = json.loads((out / "base_H_tool.json").read_text())["poses"]
    assert np.asarray(poses).shape == (4, 4, 4)
    capsys.readouterr()
    # Nothing is overwritten without --force.
    assert main(["plan", str(tmp_path / "rough.yaml"), "--out", str(out), "--format", "json_4x4", "--json"]) == 3
    assert main(["plan", str(tmp_path / "rough.yaml"), "--out", str(out), "--format", "json_4x4", "--force"]) == 0
    # The same plan as controller tables and as ROS poses: each reads back (with the controller's own reader) to the
    # json_4x4 poses; KUKA writes mm and degrees with 15 significant digits, so 1e-12 m / 1e-12 bounds the rounding.
    from graphcal.datasets.readers.controllers import read_controller_poses
    from graphcal.datasets.readers.ros import read_ros_pose_yaml

    for fmt in ("kuka", "ur", "abb", "ros_pose_yaml"):
        assert main(["plan", str(tmp_path / "rough.yaml"), "--out", str(out), "--poses", "4", "--format", fmt]) == 0
        if fmt == "ros_pose_yaml":
            back = read_ros_pose_yaml(out / "robot_poses_ros.yaml")
        else:
            back = read_controller_poses(out / f"robot_poses_{fmt}.csv", fmt)
        np.testing.assert_allclose(back, np.asarray(poses), rtol=0, atol=1e-12)


def test_cli_plan_refuses_files_in_the_way_before_it_plans(tmp_path, capsys, monkeypatch):
    """A second `graphcal plan DATASET --next 2 --out DIR` is refused (exit 3) before the data set is even loaded:
    the refusal does not wait for a calibration and a plan (here loading would fail, and does not happen)."""
    import graphcal.datasets

    assert main(["demo", "--out", str(tmp_path / "demo"), "--images", "5", "--quiet", "--no-report"]) == EXIT_OK
    data = str(tmp_path / "demo" / "data" / "moving")
    out = str(tmp_path / "next")
    assert main(["plan", data, "--next", "2", "--out", out, "--format", "json_4x4", "--quiet"]) == EXIT_OK
    capsys.readouterr()

    def must_not_load(*args, **kwargs):
        raise AssertionError("the data set was loaded although --out is in the way")

    monkeypatch.setattr(graphcal.datasets, "load_dataset", must_not_load)
    assert main(["plan", data, "--next", "2", "--out", out, "--format", "json_4x4", "--json"]) == 3
    assert "in the way" in json.loads(capsys.readouterr().out)["error"]


def test_cli_plan_next_keeps_to_the_workspace_box(tmp_path, capsys):
    """`plan DATASET --next N --box ...` proposes no pose whose flange is outside the box, and the box really cuts:
    the first pose proposed without it lies outside. `--setup ROUGH.yaml` reads the same box (and a cone wide
    enough to keep every view) from a rough setup's workspace: the same proposal."""
    import yaml

    from graphcal.datasets import load_dataset

    assert main(["demo", "--out", str(tmp_path / "demo"), "--images", "5", "--quiet"]) == EXIT_OK
    capsys.readouterr()
    data = tmp_path / "demo" / "data"
    assert main(["plan", str(data / "moving"), "--next", "4", "--json"]) == EXIT_OK
    free = np.array(json.loads(capsys.readouterr().out)["base_H_tool"])
    taken_x = float(np.mean(load_dataset(data / "moving").problem().base_H_tool[:, 0, 3]))
    x1 = float(free[0, 0, 3])
    # The half of the cell (x beyond 1 cm of the first free pick) on the side of the poses taken.
    lo, hi = (-2.0, x1 - 0.01) if x1 > taken_x else (x1 + 0.01, 2.0)
    box = [lo, hi, -2.0, 2.0, -2.0, 2.0]
    assert main(["plan", str(data / "moving"), "--next", "4", "--box", *map(str, box), "--json"]) == EXIT_OK
    doc = json.loads(capsys.readouterr().out)
    boxed = np.array(doc["base_H_tool"])
    assert len(boxed) == 4
    assert ((boxed[:, 0, 3] >= lo) & (boxed[:, 0, 3] <= hi)).all()  # exact comparison: the filter's own
    assert not lo <= x1 <= hi
    assert doc["workspace"] == {"min": [lo, -2.0, -2.0], "max": [hi, 2.0, 2.0], "cone_deg": None}

    rough = {
        "graphcal_plan": 1,
        "setup": "moving",
        "camera": {"format": "halcon_dat", "file": str(data / "moving" / "camera.dat")},
        "target": {"kind": "halcon_caltab", "file": str(data / "moving" / "caltab.descr")},
        "tool_H_cam": [0.031, -0.018, 0.083, 359.86, 4.0, 92.0, 0],
        "base_H_cal": [0.55, 0.1, 0.02, 179.02, 2.3, 330.0, 0],
        "workspace": {"min": [lo, -2.0, -2.0], "max": [hi, 2.0, 2.0]},
        "orientation": {"cone_deg": 180},
    }
    (tmp_path / "rough.yaml").write_text(yaml.safe_dump(rough))
    assert main(["plan", str(data / "moving"), "--next", "4", "--setup", str(tmp_path / "rough.yaml"), "--json"]) == 0
    np.testing.assert_array_equal(np.array(json.loads(capsys.readouterr().out)["base_H_tool"]), boxed)


def test_next_poses_of_pose_pairs_is_refused_by_name(shared_dir, capsys):
    # Pose pairs have no marks to predict: an error naming the data set (it was an internal error, exit 5).
    name = "tabb_rwhe_dataset1"
    argv = ["plan", str(shared_dir / "data" / name), "--manifest", f"examples/datasets/{name}.yaml", "--next", "4"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "DATASET:" in err and "holds pose pairs" in err and "Traceback" not in err


def test_a_plan_of_fewer_poses_than_asked_says_so(tmp_path, capsys):
    import yaml

    rough = _rough_dict(tmp_path)
    rough["orientation"] = {"cone_deg": 0.7}  # (radians typed for degrees: few views fit)
    rough["poses"] = 8
    (tmp_path / "rough.yaml").write_text(yaml.safe_dump(rough))
    assert main(["plan", str(tmp_path / "rough.yaml"), "--json"]) == EXIT_OK
    captured = capsys.readouterr()
    planned = len(json.loads(captured.out)["base_H_tool"])
    assert planned < 8
    assert f"warning: 8 poses were asked, but only {planned} candidate views fit" in captured.err
