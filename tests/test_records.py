"""The records a calibration returns: Result, IterationStats, RobotNoise, RefinedIntrinsics, Diagnostic, RobotChain."""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import sys

import gtsam
import numpy as np
import pytest
from _scenes import quiet_calibrate

from graphcal import Diagnostic, HandEyeProblem, IterationStats, RobotChain, calibrate
from graphcal.diagnostics import highest_severity
from graphcal.engine import EngineChoice, MarksTerm, PoseUnknown, Solution, solve
from graphcal.errors import InputError
from graphcal.pose import PoseType, invert
from graphcal.synthetic import make_scene
from graphcal.testing import with_image_replaced


# --------------------------------------------------------------------------------------------------- Diagnostic
def test_diagnostic_renders_its_template_for_each_audience():
    d = Diagnostic(
        "outlier-image",
        "warning",
        "Image {image[0]} does not fit: RMS {rms:.3g} px; {option[drop_outlier_images]} leaves it out.",
        images=(4,),
        parameters={"rms": 21.43},
    )
    assert d.message == "Image 4 does not fit: RMS 21.4 px; drop_outlier_images=True leaves it out."
    cli = d.format(lambda i: f"images/{i + 1}.png", {"drop_outlier_images": "--drop-outlier-images"})
    assert cli == "Image images/5.png does not fit: RMS 21.4 px; --drop-outlier-images leaves it out."
    doc = d.as_dict()
    assert json.loads(json.dumps(doc)) == {
        "code": "outlier-image",
        "severity": "warning",
        "message": d.message,
        "images": [4],
        "parameters": {"rms": 21.43},
    }


def test_diagnostic_lists_all_its_images_and_keeps_python_words_for_unknown_options():
    d = Diagnostic("x", "info", "Images {images}: try {option[robust]}.", images=(2, 7, 9))
    assert d.format(lambda i: f"n{i}", {}) == "Images n2, n7, n9: try robust='huber'."


def test_diagnostic_severity_is_checked_and_ranked():
    with pytest.raises(ValueError, match="severity"):
        Diagnostic("x", "fatal", "text")
    ds = [Diagnostic("a", "info", ""), Diagnostic("b", "error", ""), Diagnostic("c", "warning", "")]
    assert highest_severity(ds) == "error"
    assert highest_severity(ds[:1]) == "info" and highest_severity([]) is None


def test_diagnostic_parameters_are_read_only():
    d = Diagnostic("x", "info", "{a}", parameters={"a": 1})
    with pytest.raises(TypeError):
        d.parameters["a"] = 2


# --------------------------------------------------------------------------------------------------- Result
@pytest.mark.parametrize(
    "setup, names", [("moving", ("cam_H_tool", "base_H_cal")), ("stationary", ("cam_H_base", "tool_H_cal"))]
)
def test_result_says_which_pose_is_the_cameras(setup, names):
    scene = make_scene(setup, num_images=8, pixel_noise=0.2, seed=2)
    result = calibrate(scene.problem, pixel_sigma=0.2)
    assert result.unknown_names == names
    assert result.camera_pose is result.poses[names[0]] and result.plate_pose is result.poses[names[1]]
    np.testing.assert_array_equal(getattr(result, names[0]), result.camera_pose)
    wrong = "cam_H_base" if setup == "moving" else "cam_H_tool"
    with pytest.raises(AttributeError, match=wrong):
        getattr(result, wrong)


def test_iteration_stats_follow_the_histories_and_the_cost_is_the_sum_of_squares():
    sigma = 0.3
    scene = make_scene("stationary", num_images=12, pixel_noise=sigma, seed=7)
    result = calibrate(scene.problem, pixel_sigma=sigma)
    stats = result.iteration_stats
    assert len(stats) == len(result.history_pixels) == result.iterations + 1
    assert all(isinstance(s, IterationStats) for s in stats)
    assert [s.iteration for s in stats] == list(range(len(stats)))
    assert [s.rms_pixels for s in stats] == list(result.history_pixels)
    assert [s.rms_metres for s in stats] == list(result.history_metres)
    assert stats[0].damping is None and stats[0].accepted is None  # the start values: no step
    # Every step is accepted but possibly the last: at the minimum a step may no longer lower the cost in
    # floating point (it is rejected, the cost stays that of the step before, within rounding).
    assert all(s.accepted for s in stats[1:-1])
    assert stats[-1].accepted or stats[-1].cost == pytest.approx(stats[-2].cost, rel=1e-12)
    # LM starts at lambda 1e-5 and divides by 10 on every accepted first trial.
    assert stats[1].damping == pytest.approx(1e-6)
    assert all(b.cost <= a.cost for a, b in zip(stats, stats[1:]))
    # The final cost, written out: sum of squared residuals in sigmas over all marks.
    squares = sum(float(np.sum(r**2)) for r in result.residuals) / sigma**2
    assert stats[-1].cost == pytest.approx(squares, rel=1e-10)
    # ... and the pixel RMS is that cost over the marks.
    marks = sum(len(r) for r in result.residuals)
    assert stats[-1].rms_pixels == pytest.approx(math.sqrt(stats[-1].cost * sigma**2 / marks), rel=1e-12)


def test_gauss_newton_has_no_damping():
    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=3)
    result = calibrate(scene.problem, optimizer="gauss-newton")
    assert all(s.damping is None for s in result.iteration_stats)
    assert all(s.accepted for s in result.iteration_stats[1:])


def _leaves(value, seen=None):
    seen = set() if seen is None else seen
    if id(value) in seen:
        return
    seen.add(id(value))
    yield value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _leaves(getattr(value, f.name), seen)
    elif isinstance(value, dict) or hasattr(value, "items"):
        for k, v in value.items():
            yield from _leaves(k, seen)
            yield from _leaves(v, seen)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _leaves(v, seen)


def test_a_result_holds_no_solver_and_its_arrays_are_read_only():
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=4)
    result = calibrate(scene.problem, robot_noise=(1e-3, 1e-3))
    solver_types = (Solution, MarksTerm, gtsam.Values, gtsam.NonlinearFactorGraph)
    assert not any(isinstance(v, solver_types) for v in _leaves(result))
    for array in (result.camera_pose, result.information, result.robot_noise.corrections):
        with pytest.raises(ValueError):
            array[0, 0] = 1.0
    assert not hasattr(result, "solution")


def test_moved_attributes_warn_and_give_the_old_dicts():
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=4)
    result = calibrate(scene.problem, robot_noise=(1e-3, 1e-3))
    with pytest.warns(DeprecationWarning, match="robot_noise"):
        old = result.robot
    assert old["rotation_sigma"] == result.robot_noise.rotation_sigma == 1e-3
    assert old["corrections"].shape == (10, 6) and old["base_H_tool"].shape == (10, 4, 4)
    assert result.robot_noise.images == tuple(range(10))
    with pytest.warns(DeprecationWarning, match="refined_intrinsics"):
        assert result.intrinsics is None


def test_refined_intrinsics_record():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=5)
    result = calibrate(scene.problem, pixel_sigma=0.2, refine_intrinsics=["cx", "cy"])
    info = result.refined_intrinsics
    assert info.names == ("cx", "cy")
    assert set(info.refined) == set(info.start) == set(info.standard_deviations) == {"cx", "cy"}
    assert result.camera.cx == info.refined["cx"]
    with pytest.warns(DeprecationWarning):
        assert result.intrinsics["refined"] == dict(info.refined)


def test_a_swapped_image_is_a_diagnostic_naming_that_image():
    """Image 4 replaced by a copy of image 9: it no longer matches its robot pose."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=5)
    p = scene.problem
    names = [f"images/{i + 1}.png" for i in range(12)]
    named = HandEyeProblem(p.setup, p.camera, p.observations, p.base_H_tool, image_names=names)
    bad = with_image_replaced(named, 4, 9)
    result = quiet_calibrate(bad, pixel_sigma=0.2)
    assert result.image_names == tuple(names)
    flagged = [d for d in result.diagnostics if d.code == "outlier-image"]
    assert len(flagged) == 1 and flagged[0].images == (4,) and flagged[0].severity == "error"  # not to be trusted
    assert flagged[0].format(result.image_name).startswith("Image images/5.png does not fit the others")
    assert result.warnings == tuple(d.message for d in result.diagnostics)
    assert any(d.code == "model-misfit" for d in result.diagnostics)


def test_dropped_images_keep_their_names_in_the_result():
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=5)
    p = scene.problem
    observations = list(p.observations)
    observations[4] = p.observations[9]
    names = [f"n{i}" for i in range(12)]
    bad = HandEyeProblem(p.setup, p.camera, observations, p.base_H_tool, image_names=names)
    result = quiet_calibrate(bad, pixel_sigma=0.2, robust="huber", drop_outlier_images=True)
    assert result.dropped_images == (4,) and 4 not in result.images
    assert result.image_names == tuple(names)  # by the problem's index, dropped ones included
    dropped = [d for d in result.diagnostics if d.code == "images-dropped"]
    assert len(dropped) == 1 and dropped[0].images == (4,)
    assert dropped[0].format(result.image_name).startswith("Dropped images n4 (RMS")


def test_problem_image_names_are_checked_and_follow_subsets():
    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=5)
    p = scene.problem
    with pytest.raises(InputError, match="image_names"):
        HandEyeProblem(p.setup, p.camera, p.observations, p.base_H_tool, image_names=["a", "b"])
    with pytest.raises(InputError, match="image_names"):
        HandEyeProblem(p.setup, p.camera, p.observations, p.base_H_tool, image_names="abcdef")
    named = HandEyeProblem(p.setup, p.camera, p.observations, p.base_H_tool, image_names=list("abcdef"))
    assert named.subset([5, 1, 3]).image_names == ("f", "b", "d")
    assert named.image_name(2) == "c" and p.image_name(2) == "image 2"


# --------------------------------------------------------------------------------------------------- RobotChain
def _random_pose(rng) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = gtsam.Rot3.Expmap(rng.normal(0, 1.0, 3)).matrix()
    h[:3, 3] = rng.normal(0, 0.5, 3)
    return h


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_robot_chain_middles_and_their_derivative(setup):
    rng = np.random.default_rng(1)
    robot = np.array([_random_pose(rng) for _ in range(4)])
    chain = RobotChain(setup, robot)
    expected = np.array([invert(t) for t in robot]) if setup == "moving" else robot
    np.testing.assert_array_equal(chain.middles, expected)
    rot, trans = chain.middle_parts(robot)
    np.testing.assert_allclose(rot, expected[:, :3, :3], atol=1e-15)
    np.testing.assert_allclose(trans, expected[:, :3, 3], atol=1e-14)
    np.testing.assert_array_equal(chain.subset([2, 0]).base_H_tool, robot[[2, 0]])
    # d xi_C / d eps by central differences of C = X A(T Exp(eps)) Z, with C's right-perturbation tangent.
    x, z = _random_pose(rng), _random_pose(rng)
    analytic = chain.robot_tangent_map(z, robot)
    for i in range(4):
        c0 = gtsam.Pose3(x @ expected[i] @ z)
        numeric = np.zeros((6, 6))
        for k in range(6):
            eps = np.zeros(6)
            eps[k] = 1e-6
            moved = []
            for sign in (1.0, -1.0):
                t = (gtsam.Pose3(robot[i]) * gtsam.Pose3.Expmap(sign * eps)).matrix()
                a = RobotChain(setup, t[None]).middles[0]
                moved.append(gtsam.Pose3.Logmap(c0.between(gtsam.Pose3(x @ a @ z))))
            numeric[:, k] = (moved[0] - moved[1]) / 2e-6
        np.testing.assert_allclose(analytic[i], numeric, atol=1e-6)


def test_robot_chain_refuses_an_unknown_setup():
    with pytest.raises(InputError, match="setup"):
        RobotChain("flying", np.eye(4)[None])


# --------------------------------------------------------------------------------------------------- extensions
def test_each_extension_builds_with_its_own_name_and_the_keys_never_collide():
    seen = []

    class Probe:
        def __init__(self, name):
            self.name = name

        def build(self, graph):
            key = graph.add_variable("v", np.zeros(1))
            seen.append((graph.owner, key, graph.labels[key]))
            graph.add_factor(gtsam.PriorFactorVector(key, np.zeros(1), gtsam.noiseModel.Isotropic.Sigma(1, 1.0)))

    scene = make_scene("moving", num_images=8, pixel_noise=0.2, seed=6)
    quiet_calibrate(scene.problem, extensions=[Probe("a"), Probe("b")])
    (owner_a, key_a, label_a), (owner_b, key_b, label_b) = seen
    assert (owner_a, label_a, owner_b, label_b) == ("a", "a.v", "b", "b.v") and key_a != key_b


def test_the_engine_entry_point_takes_few_parameters():
    import inspect

    from graphcal.engine import SolveInput as Input

    assert len(inspect.signature(solve).parameters) == 1
    assert len(dataclasses.fields(Input)) <= 6
    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=6)
    p = scene.problem
    x = PoseUnknown("cam_H_tool", scene.truth["cam_H_tool"], PoseType())
    z = PoseUnknown("base_H_cal", scene.truth["base_H_cal"], PoseType())
    marks = MarksTerm(
        p.camera, p.chain_middles, [o.points_cal for o in p.observations], [o.pixels for o in p.observations]
    )
    with pytest.raises(InputError, match="optimizer"):
        EngineChoice("newton")
    assert solve(Input((x, z), [marks])).converged


# --------------------------------------------------------------------------------------------------- moved modules
@pytest.mark.parametrize(
    "old, name",
    [
        ("graphcal.multi_camera", "AdditionalCamera"),
        ("graphcal.point_sensor", "PointSensor"),
        ("graphcal.intrinsics", "refinable_parameters"),
        ("graphcal.camera", "DivisionCamera"),
        ("graphcal.dataset", "load_dataset"),
        ("graphcal.io.formats", "read_pose_csv"),
        ("graphcal.unknowns", "PoseUnknown"),
        ("graphcal.observability", "analyse_motion"),
        ("graphcal.optimizer", "BatchOptimizer"),
    ],
)
def test_moved_modules_still_import_with_a_warning(old, name):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match="moved"):
        module = importlib.import_module(old)
    assert hasattr(module, name)


def test_records_pickle_and_copy_and_stay_read_only():
    import copy
    import pickle

    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=4)
    result = calibrate(scene.problem, robot_noise=(1e-3, 1e-3))
    for again in (pickle.loads(pickle.dumps(result)), copy.deepcopy(result)):
        assert again.unknown_names == result.unknown_names
        np.testing.assert_array_equal(again.camera_pose, result.camera_pose)
        np.testing.assert_array_equal(again.robot_noise.corrections, result.robot_noise.corrections)
        assert [d.message for d in again.diagnostics] == [d.message for d in result.diagnostics]
        with pytest.raises(TypeError):
            again.poses["cam_H_tool"] = np.eye(4)
    assert dataclasses.asdict(result)["unknown_names"] == ("cam_H_tool", "base_H_cal")
    d = Diagnostic("x", "info", "{a}", parameters={"a": 1})
    assert pickle.loads(pickle.dumps(d)) == d


def test_the_writers_name_images_as_the_problem_does(tmp_path):
    from graphcal.io.results import result_document
    from graphcal.report import write_report

    scene = make_scene("moving", num_images=6, pixel_noise=0.2, seed=2)
    p = scene.problem
    names = [f"shot_{i:02d}.png" for i in range(6)]
    named = HandEyeProblem(p.setup, p.camera, p.observations, p.base_H_tool, image_names=names)
    result = calibrate(named, pixel_sigma=0.2)
    assert [row["name"] for row in result_document(result)["images"]] == names
    page = write_report(tmp_path, result, named).html.read_text(encoding="utf-8")
    assert all(n in page for n in names)
