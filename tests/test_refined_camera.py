"""The refined camera (graphcal.camera_changes, graphcal.io.camera_exports): the rule that says a camera file does not
describe the camera, and the files written, read back by graphcal's own readers, against synthetic truth."""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from graphcal import calibrate
from graphcal.app.outputs import write_results
from graphcal.camera_changes import camera_changes, camera_file_mismatch, describe_changes, describe_mismatch
from graphcal.cameras import PinholeCamera, TelecentricDivisionCamera, camera_from_halcon
from graphcal.datasets.readers import read_opencv_matrices
from graphcal.io.camera_files import read_halcon_cam_par_file
from graphcal.problem import HandEyeProblem
from graphcal.result import RefinedIntrinsics
from graphcal.synthetic import make_scene


def _fake(start: dict, refined: dict, sd: dict, prior: dict | None = None):
    names = tuple(start)
    return SimpleNamespace(refined_intrinsics=RefinedIntrinsics(names, start, refined, sd, prior or {}))


@pytest.mark.parametrize(
    "start, refined, sd, far",
    [
        ({"fx": 600.0}, {"fx": 600.0 * 1.019}, {"fx": 0.1}, False),  # 1.9 %: within a camera calibration's error
        ({"fx": 600.0}, {"fx": 600.0 * 1.021}, {"fx": 0.1}, True),  # 2.1 % at 126 sigma
        ({"fx": 600.0}, {"fx": 600.0 * 1.021}, {"fx": 3.0}, False),  # 2.1 % at 4.2 sigma: the images cannot tell
        ({"focus": 0.012}, {"focus": 0.012 * 0.97}, {"focus": 1e-7}, True),
        ({"cx": 320.0}, {"cx": 341.0}, {"cx": 4.0}, True),  # 21 px at 5.25 sigma
        ({"cx": 320.0}, {"cx": 339.0}, {"cx": 1.0}, False),  # 19 px
        ({"k1": 0.0}, {"k1": 0.5}, {"k1": 0.01}, False),  # distortion: no rule without a prior sigma
    ],
)
def test_rule(start, refined, sd, far):
    changes = camera_changes(_fake(start, refined, sd))
    assert [c.far for c in changes] == [far]


def test_rule_with_prior_sigmas():
    """A parameter given with a sigma that moved by more than 10 of them breaks its calibration, whatever %."""
    fake = _fake({"fx": 600.0, "k1": 0.1}, {"fx": 601.1, "k1": 0.1005}, {"fx": 0.05, "k1": 1e-5}, {"fx": 0.1})
    changes = camera_changes(fake)
    assert [c.name for c in camera_file_mismatch(changes)] == ["fx"]  # 11 prior sigmas; k1 has no prior
    assert changes[0].change_sigmas == pytest.approx(1.1 / 0.05)
    assert changes[0].change_percent == pytest.approx(100 * 1.1 / 600)
    k1 = _fake({"k1": 0.1}, {"k1": 0.2}, {"k1": 0.001}, {"k1": 0.005})
    assert describe_mismatch(camera_file_mismatch(camera_changes(k1))) == "k1 off by 20 of its given sigmas"


def test_words():
    fake = _fake(
        {"fx": 695.9, "cx": 325.5, "k2": 0.0}, {"fx": 601.9, "cx": 319.8, "k2": 1.69}, {"fx": 2, "cx": 3, "k2": 0.5}
    )
    assert describe_changes(camera_changes(fake)) == (
        "fx 695.9 -> 601.9 px (-13.5 %, +- 2), cx 325.5 -> 319.8 px (+- 3), k2 0 -> 1.69 (+- 0.5)"
    )


def _problem_with(scene, camera) -> HandEyeProblem:
    p = scene.problem
    return HandEyeProblem(p.setup, camera, p.observations, p.base_H_tool)


def _written(tmp_path: Path, result, problem, report: bool = False) -> tuple[list, dict]:
    folder = tmp_path / "out"
    folder.mkdir()
    files = write_results(
        folder, result, problem, image_names=[f"image-{i}" for i in range(problem.num_images)], image_files=None,
        target=None, dataset_info={}, options={}, report=report,
    )  # fmt: skip
    return files, json.loads((folder / "result.json").read_text())


def test_halcon_camera_off_by_15_percent(tmp_path):
    """A division camera whose focus is 15 % too long: refined back to the truth, written exactly to the .dat."""
    scene = make_scene("moving", num_images=10, seed=11)
    true = scene.problem.camera
    wrong = true.with_parameters(focus=true.focus * 1.15)
    problem = _problem_with(scene, wrong)
    result = calibrate(problem, model="intrinsics")
    refined = result.refined_intrinsics
    # Independent truth: the scene's camera; 5 sigma of the refined focus (0.2 px mark noise).
    assert abs(refined.refined["focus"] - true.focus) < 5 * refined.standard_deviations["focus"]
    far = camera_file_mismatch(camera_changes(result))
    assert [c.name for c in far] == ["focus"]
    assert {c.name: c.unit for c in camera_changes(result)} == {"focus": "m", "kappa": "1/m^2", "cx": "px", "cy": "px"}
    assert far[0].change_percent == pytest.approx(100 * (1 / 1.15 - 1), abs=0.05)

    files, doc = _written(tmp_path, result, problem)
    assert "camera_refined.dat" in files and "camera_refined.yaml" in files
    back = camera_from_halcon(read_halcon_cam_par_file(tmp_path / "out/camera_refined.dat"))
    for name, value in refined.refined.items():  # HALCON's text has 15 significant digits
        assert back.parameters()[name] == pytest.approx(value, rel=1e-14, abs=0)
    nodes = read_opencv_matrices(tmp_path / "out/camera_refined.yaml")  # cv2.FileStorage
    k = np.asarray(nodes["camera_matrix"])
    assert k[0, 0] == pytest.approx(refined.refined["focus"] / true.sx, rel=1e-15)
    assert k[:2, 2] == pytest.approx([refined.refined["cx"], refined.refined["cy"]], rel=1e-15)
    assert (int(nodes["image_width"]), int(nodes["image_height"])) == (true.width, true.height)
    record = doc["refined_camera"]
    assert record["far_beyond_calibration_error"] == ["focus"]
    assert record["camera"]["model"] == "DivisionCamera"
    assert type(true)(**record["camera"]["parameters"]) == result.camera  # the whole camera, from result.json alone
    focus = next(p for p in record["parameters"] if p["name"] == "focus")
    assert focus["given"] == wrong.focus and focus["refined"] == refined.refined["focus"]
    yaml_file = next(f for f in record["files"] if f["format"] == "opencv")
    assert yaml_file["written"] and not yaml_file["exact"] and yaml_file["residual_px"] < 0.05  # a fit of kappa


def test_pinhole_camera_off_by_3_percent(tmp_path):
    """A distortion-free pinhole camera with fx, fy 3 % too small: both files hold the refined camera exactly."""
    k = np.array([[2000.0, 0, 640.5], [0, 2000.0, 512.5], [0, 0, 1]])
    true = PinholeCamera(k, np.zeros(5), 1280, 1024)
    scene = make_scene("stationary", camera=true, num_images=10, seed=5)
    wrong = true.with_parameters(fx=2000.0 * 0.97, fy=2000.0 * 0.97)
    problem = _problem_with(scene, wrong)
    result = calibrate(problem, model="intrinsics", refine_intrinsics=("fx", "fy", "cx", "cy"))
    refined = result.refined_intrinsics.refined
    sd = result.refined_intrinsics.standard_deviations
    assert abs(refined["fx"] - 2000.0) < 5 * sd["fx"]
    assert {c.name for c in camera_file_mismatch(camera_changes(result))} == {"fx", "fy"}
    files, _ = _written(tmp_path, result, problem, report=True)
    page = (tmp_path / "out/report.html").read_text()
    section = page[page.index("<h2>Refined camera</h2>") : page.index("<h2>Uncertainty</h2>")]
    assert '<a href="camera_refined.dat">' in section and '<a href="camera_refined.yaml">' in section
    assert re.search(r"does not describe this camera \(fx 3\.\d+ % off, fy 3\.\d+ % off\)", section), section
    assert section.count("<tr") == 1 + 4  # the header, fx fy cx cy
    nodes = read_opencv_matrices(tmp_path / "out/camera_refined.yaml")
    assert np.asarray(nodes["camera_matrix"])[0, 0] == refined["fx"]  # shortest repr: the same double
    assert np.asarray(nodes["distortion_coefficients"]).ravel().tolist() == [0.0] * 5
    back = camera_from_halcon(read_halcon_cam_par_file(tmp_path / "out/camera_refined.dat"))
    assert back.focus / back.sx == pytest.approx(refined["fx"], rel=1e-14)
    assert back.focus / back.sy == pytest.approx(refined["fy"], rel=1e-14)


def test_pinhole_camera_with_distortion_has_no_halcon_file(tmp_path):
    """HALCON's models have no exact form of OpenCV's distortion: only the .yaml, and result.json says why."""
    k = np.array([[1500.0, 0, 640.0], [0, 1500.0, 512.0], [0, 0, 1]])
    true = PinholeCamera(k, [-0.1, 0.05, 0, 0, 0], 1280, 1024)
    scene = make_scene("moving", camera=true, num_images=10, seed=2)
    problem = _problem_with(scene, true.with_parameters(fx=1500.0 * 1.1, fy=1500.0 * 1.1))
    result = calibrate(problem, model="intrinsics", refine_intrinsics=True)
    files, doc = _written(tmp_path, result, problem)
    assert "camera_refined.yaml" in files and "camera_refined.dat" not in files
    assert not (tmp_path / "out/camera_refined.dat").exists()
    dat = next(f for f in doc["refined_camera"]["files"] if f["format"] == "halcon")
    assert dat == {
        "file": "camera_refined.dat",
        "format": "halcon",
        "written": False,
        "exact": False,
        "residual_px": None,
    }
    dist = np.asarray(read_opencv_matrices(tmp_path / "out/camera_refined.yaml")["distortion_coefficients"]).ravel()
    assert dist.tolist() == [result.refined_intrinsics.refined[n] for n in ("k1", "k2", "p1", "p2", "k3")]


def test_held_camera_writes_no_camera(tmp_path):
    scene = make_scene("moving", num_images=8, seed=1)
    result = calibrate(scene.problem, model="pixel-noise")
    files, doc = _written(tmp_path, result, scene.problem)
    assert not any(f.startswith("camera_refined") for f in files)
    assert not list((tmp_path / "out").glob("camera_refined*"))
    assert doc["refined_camera"] is None


def test_telecentric_camera_has_only_the_halcon_file(tmp_path):
    """OpenCV has no telecentric model: the refined magnification goes to the .dat alone, exactly."""
    true = TelecentricDivisionCamera(
        magnification=0.05, kappa=-100.0, sx=5.0e-6, sy=5.0e-6, cx=640.0, cy=512.0, width=1280, height=1024
    )
    scene = make_scene("moving", camera=true, num_images=12, seed=5, max_tilt_deg=30)
    problem = _problem_with(scene, true.with_parameters(magnification=0.05 * 1.1))
    start = {name: h.copy() for name, h in scene.truth.items()}
    result = calibrate(
        problem, start=start, hold={"cam_H_tool": ["tz"]}, model="intrinsics", refine_intrinsics=("magnification",)
    )
    refined = result.refined_intrinsics
    assert abs(refined.refined["magnification"] - 0.05) < 5 * refined.standard_deviations["magnification"]
    assert [c.name for c in camera_file_mismatch(camera_changes(result))] == ["magnification"]
    files, doc = _written(tmp_path, result, problem)
    assert [f for f in files if f.startswith("camera_refined")] == ["camera_refined.dat"]
    back = camera_from_halcon(read_halcon_cam_par_file(tmp_path / "out/camera_refined.dat"))
    # HALCON's legacy tuple of a telecentric camera is the equivalent Focus = 0 one (magnification 1, object-side
    # Sx, Sy, Kappa): compare what both cameras do. 1e-9 px: 15 significant digits of values near 1e-4 m.
    points = np.column_stack([np.linspace(-0.03, 0.03, 25), np.linspace(0.02, -0.02, 25), np.full(25, 0.3)])
    assert np.abs(back.project(points) - result.camera.project(points)).max() < 1e-9
    assert [f["format"] for f in doc["refined_camera"]["files"]] == ["halcon"]


@pytest.mark.parametrize(
    "camera, fmt, named",
    [
        # A HALCON model from a ViSP or OpenCV source: only the .dat holds it (the .yaml is a fit, maybe not written).
        ("division", "visp_xml", "camera_refined.dat"),
        ("division", "halcon_dat", "camera_refined.dat"),
        ("pinhole-distorted", "halcon_dat", "camera_refined.yaml"),  # no HALCON file for OpenCV's distortion
        ("pinhole", "halcon_dat", "camera_refined.dat"),  # both exact: the source's format
        ("pinhole", "opencv_yaml", "camera_refined.yaml"),
    ],
)
def test_the_warning_names_a_file_that_holds_the_refined_camera(camera, fmt, named):
    from graphcal.app.refined_camera import camera_file_diagnostic
    from graphcal.cameras import DivisionCamera

    k = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    cameras = {
        "division": DivisionCamera(
            focus=0.008, kappa=-2000.0, sx=5e-6, sy=5e-6, cx=320.0, cy=240.0, width=640, height=480
        ),
        "pinhole-distorted": PinholeCamera(k, np.array([0.1, 0.0, 0.0, 0.0, 0.0]), 640, 480),
        "pinhole": PinholeCamera(k, np.zeros(5), 640, 480),
    }
    refined = cameras[camera]
    scale = "focus" if camera == "division" else "fx"
    given = refined.parameters()[scale]
    fake = _fake({scale: given / 1.1}, {scale: given}, {scale: 1e-9})
    fake.camera = refined
    found = camera_file_diagnostic(fake, {"camera": {"format": fmt, "file": "cam.any"}}, refined)
    assert found is not None and found.parameters["file"] == named
