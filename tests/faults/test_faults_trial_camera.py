"""Session 8's new-user trial, finding B1: a camera file from another lens. The calibration refines the camera and
recovers; the results folder must hold the refined camera (the poses hold with it only), the command line must say
which parameter was off and by how much, and name the camera file (docs/quality.md, "A camera file that does not
describe the camera")."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids, run_cli

from graphcal.cameras import camera_from_halcon
from graphcal.cli import EXIT_OK, main
from graphcal.datasets.readers import read_opencv_matrices
from graphcal.io.camera_files import read_halcon_cam_par_file

_REPO = Path(__file__).resolve().parents[2]
_VISP = _REPO.parent / "shared" / "data" / "visp_tutorial_eye_in_hand_2022"
_VISP_MANIFEST = _REPO / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"


def _scale_focus(camera_dat: Path, factor: float) -> float:
    """Multiply the HALCON file's Focus by ``factor``; returns the original Focus (m)."""
    text = camera_dat.read_text()
    m = re.search(r"^Focus:foc:\s*([0-9.eE+-]+);", text, flags=re.M)
    assert m, camera_dat
    camera_dat.write_text(text.replace(m.group(0), f"Focus:foc:\t{float(m.group(1)) * factor!r};"))
    return float(m.group(1))


def _demo_lens(setup: str, factor: float, *extra: str):
    def build(f: Path):
        _scale_focus(f / setup / "camera.dat", factor)
        # --no-check: the chain test takes a focal length off by 15 % for a plate 13 % too small (trial finding B2).
        return ["calibrate", f / setup, "--out", f / "r", "--no-check", "--no-cross-check", *extra]

    return build


def _visp_lens(f: Path):
    if not _VISP.is_dir():
        pytest.skip(f"{_VISP} is not there")
    shutil.copytree(_VISP, f / "visp")
    xml = f / "visp/camera.xml"
    text = xml.read_text()
    for tag in ("px", "py"):  # another lens: focal lengths x 1.15, as the trial's variant __cam+15
        m = re.search(rf"<{tag}>([0-9.eE+-]+)</{tag}>", text)
        assert m, tag
        text = text.replace(m.group(0), f"<{tag}>{float(m.group(1)) * 1.15!r}</{tag}>")
    xml.write_text(text)
    return ["calibrate", f / "visp", "--manifest", _VISP_MANIFEST, "--out", f / "r", "--no-cross-check"]


FAULTS = [
    Fault(
        "moving camera.dat focus x 1.15",
        _demo_lens("moving", 1.15),
        EXIT_OK,
        None,
        ("The camera file (camera.dat) does not describe this camera (focus 13", "written to camera_refined.dat",
         "camera_refined.yaml"),
    ),
    Fault(
        "stationary camera.dat focus x 0.9",
        _demo_lens("stationary", 0.9),
        EXIT_OK,
        None,
        ("The camera file (camera.dat) does not describe this camera (focus 11", "camera_refined.dat"),
    ),
    Fault(
        "visp camera.xml fx fy x 1.15 (trial variant __cam+15)",
        _visp_lens,
        EXIT_OK,
        None,
        ("The camera file (camera.xml) does not describe this camera (fx 13.5 % off, fy 13.5 % off)",
         "written to camera_refined.yaml"),
    ),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    outcome = check_fault(fault, folder, capsys)
    doc = json.loads((folder / "r/result.json").read_text())
    record = doc["refined_camera"]
    written = [f["file"] for f in record["files"] if f["written"]]
    assert [f for f in doc["files"] if f.startswith("camera_refined")] == written
    listed = outcome.out  # --json: one JSON document
    assert json.loads(listed)["files"] == ["result.json"] + doc["files"]  # the "results in" list is run.files
    refined = {p["name"]: p["refined"] for p in record["parameters"]}
    nodes = read_opencv_matrices(folder / "r/camera_refined.yaml")
    k = np.asarray(nodes["camera_matrix"])
    if "camera_refined.dat" in written:  # a HALCON camera: the .dat holds it exactly (15 significant digits)
        back = camera_from_halcon(read_halcon_cam_par_file(folder / "r/camera_refined.dat")).parameters()
        for name, value in refined.items():
            assert back[name] == pytest.approx(value, rel=1e-14, abs=0)
        assert k[0, 0] == pytest.approx(refined["focus"] / back["sx"], rel=1e-15)
    else:  # a pinhole camera: the .yaml holds it exactly (the shortest decimals that read back as the doubles)
        assert [k[0, 0], k[1, 1], k[0, 2], k[1, 2]] == [refined[n] for n in ("fx", "fy", "cx", "cy")]
    summary = json.loads(listed)["result"]["refined_camera"]  # calibrate --json: the same changes, the files' names
    assert summary["parameters"] == record["parameters"] and summary["files"] == written
    warning = next(d for d in doc["diagnostics"] if d["code"] == "camera-file-mismatch")
    assert warning["severity"] == "warning"
    assert warning["parameters"]["parameters"] == record["far_beyond_calibration_error"]


def test_the_true_focus_is_recovered_and_said(folder: Path, capsys):
    """The refined focus against the demo's own camera file (the truth of its rendered images), and the command
    line's words without --json: the largest changes, the warning on stderr."""
    true_focus = _scale_focus(folder / "moving/camera.dat", 1.15)
    code = main(["calibrate", str(folder / "moving"), "--out", str(folder / "r"), "--no-check", "--no-cross-check"])
    captured = capsys.readouterr()
    assert code == EXIT_OK, captured.err
    line = next(line for line in captured.out.splitlines() if line.startswith("camera refined     "))
    assert re.match(r"camera refined     focus 13\.8 -> 12\.\d+ mm \(-13 %, \+- [0-9.e-]+\), ", line), line
    assert "warning: The camera file (camera.dat) does not describe this camera (focus 13 % off)" in captured.err
    assert "camera_refined.dat, camera_refined.yaml" in captured.out  # the "results in" line
    focus = next(p for p in json.loads((folder / "r/result.json").read_text())["refined_camera"]["parameters"])
    assert focus["name"] == "focus"
    assert abs(focus["refined"] - true_focus) < 5 * focus["sigma"]
    assert focus["change_percent"] == pytest.approx(100 * (1 / 1.15 - 1), abs=0.1)


def _held(f: Path):
    _scale_focus(f / "moving/camera.dat", 1.15)
    return ["calibrate", f / "moving", "--out", f / "r", "--no-check", "--model", "per-image", "--no-cross-check"]


def _right_camera(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-cross-check"]


def _right_camera_refined(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-cross-check", "--model", "intrinsics"]


@pytest.mark.parametrize(
    "build", [_held, _right_camera, _right_camera_refined], ids=["camera held", "the right camera", "refined anyway"]
)
def test_no_warning(build, folder: Path, capsys):
    """Held camera: no refined camera written; the demo's own camera: no warning (refined or not)."""
    outcome = run_cli(build(folder), capsys)
    assert "Traceback" not in outcome.err
    if build is not _held:
        assert outcome.code == EXIT_OK, outcome.err
    text = outcome.out + outcome.err
    assert "does not describe this camera" not in text
    doc = json.loads((folder / "r/result.json").read_text())
    if doc["refined_camera"] is None:
        assert not list((folder / "r").glob("camera_refined*"))
        assert json.loads(outcome.out)["result"]["refined_camera"] is None
    else:  # refined, by no more than a camera calibration's error: written, no warning
        assert doc["refined_camera"]["far_beyond_calibration_error"] == []
        assert (folder / "r/camera_refined.dat").is_file()
    if build is _right_camera_refined:
        assert doc["refined_camera"] is not None
    if build is _held:  # the camera held as given, however wrong: nothing says it was refined
        assert doc["model"] == "per-image" and doc["refined_camera"] is None


def test_following_the_advice(folder: Path, capsys):
    """The warning's advice works: the refined camera file, given back as the data set's camera, calibrates without
    the warning, and then also passes the chain test that blamed the plate with the wrong camera (finding B2)."""
    _scale_focus(folder / "moving/camera.dat", 1.15)
    first = run_cli(["calibrate", folder / "moving", "--out", folder / "r", "--no-check", "--no-cross-check"], capsys)
    assert first.code == EXIT_OK and "does not describe this camera" in first.out + first.err
    shutil.copy(folder / "r/camera_refined.dat", folder / "moving/camera.dat")  # HALCON's read_cam_par layout
    again = run_cli(["calibrate", folder / "moving", "--out", folder / "r2", "--no-cross-check"], capsys)
    assert again.code == EXIT_OK, again.out + again.err
    assert "does not describe this camera" not in again.out + again.err
    record = json.loads((folder / "r2/result.json").read_text())["refined_camera"]
    assert record is None or record["far_beyond_calibration_error"] == []


def test_following_the_advice_opencv(folder: Path, capsys):
    """The same on the trial's ViSP set: camera_refined.yaml as an `opencv_yaml` camera (docs/datasets.md)."""
    argv = _visp_lens(folder)
    first = run_cli(argv, capsys)
    assert first.code == EXIT_OK and "does not describe this camera" in first.out + first.err
    shutil.copy(folder / "r/camera_refined.yaml", folder / "visp/camera_refined.yaml")
    manifest = _VISP_MANIFEST.read_text()
    old = "  format: visp_xml             # factory-like RealSense intrinsics, no distortion\n  file: camera.xml\n"
    assert old in manifest
    (folder / "visp.yaml").write_text(manifest.replace(old, "  format: opencv_yaml\n  file: camera_refined.yaml\n"))
    again = run_cli(["calibrate", folder / "visp", "--manifest", folder / "visp.yaml", "--out", folder / "r2",
                     "--no-cross-check"], capsys)  # fmt: skip
    assert again.code == EXIT_OK, again.out + again.err
    assert "does not describe this camera" not in again.out + again.err
    doc = json.loads((folder / "r2/result.json").read_text())
    first_doc = json.loads((folder / "r/result.json").read_text())
    # The hand-eye pose with the refined camera is the one the first run found with it (the same data, the same
    # camera to 17 digits; the fits start elsewhere): within a tenth of its sigma.
    t1 = np.asarray(first_doc["poses"]["cam_H_tool"]["translation"])
    t2 = np.asarray(doc["poses"]["cam_H_tool"]["translation"])
    sigma = np.asarray(first_doc["poses"]["cam_H_tool"]["readable_sigmas"]["translation_mm"]) / 1000
    assert np.all(np.abs(t2 - t1) < 0.1 * sigma), (t1, t2, sigma)
