"""The graphcal command end to end: demo, calibrate, check, convert, exit codes, one-line errors, no overwriting."""

from __future__ import annotations

import atexit
import base64
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from graphcal.cli import EXIT_CHECK, EXIT_DIAGNOSED, EXIT_EXISTS, EXIT_FAILED, EXIT_INPUT, EXIT_INTERNAL, EXIT_OK, main
from graphcal.io.pose_files import read_halcon_pose_file
from graphcal.io.results import read_result
from graphcal.pose import halcon_pose_to_matrix, invert, rotation_angle

REPO = Path(__file__).resolve().parents[1]


def run(capsys, *argv):
    """main(argv) -> (exit code, stdout, stderr)."""
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(err: str, *words: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("graphcal: error:")]
    assert len(errors) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in errors[0], (word, errors[0])


_DEMO: dict = {}


def demo_output() -> Path:
    """`graphcal demo --images 4` (rendered images; the default is 12), run once per session: tests copy from it."""
    if "out" not in _DEMO:
        base = Path(tempfile.mkdtemp(prefix="graphcal-test-demo-"))
        atexit.register(shutil.rmtree, base, True)
        out = base / "graphcal-demo"
        assert main(["demo", "--out", str(out), "--images", "4", "--quiet"]) == EXIT_OK
        _DEMO["out"] = out
    return _DEMO["out"]


@pytest.fixture(scope="module")
def demo():
    return demo_output()


# ------------------------------------------------------------------------------------------------ demo
def test_demo_writes_data_sets_results_and_reports(demo):
    summary = json.loads((demo / "demo.json").read_text())
    assert summary["rendered"] and set(summary["setups"]) == {"moving", "stationary"}
    for setup, names in (
        ("moving", ("cam_H_tool", "base_H_cal", "tool_H_cam")),
        ("stationary", ("cam_H_base", "tool_H_cal", "base_H_cam")),
    ):
        s = summary["setups"][setup]
        assert s["converged"] and s["images_used"] == 4
        for err in s["errors_against_truth"].values():  # detected marks on rendered images: close to the truth
            assert err["rotation_deg"] < 0.05 and err["translation"] < 0.5e-3, err
        assert s["halcon_facade"]["NumErrors"][-1] < 1e-4
        res = demo / setup
        for name in names:
            assert (res / f"{name}.dat").is_file()
        assert (res / "report.html").is_file() and read_result(res / "result.json").converged
        page = (res / "report.html").read_text(encoding="utf-8")
        assert page.count('src="data:image/jpeg;base64,') == 4  # one overlay per image, in the page
        links = re.findall(r'href="([^"]*)"', page)  # only to files beside the page (it works from a zip)
        assert links and all((res / link).is_file() for link in links), links
        assert not (res / "figures").exists()  # the page is the report: nothing stored twice
        data = demo / "data" / setup
        assert (
            (data / "graphcal.yaml").is_file() and (data / "camera.dat").is_file() and (data / "caltab.descr").is_file()
        )
        images = sorted((data / "images").glob("*.png"))
        assert len(images) == 4 and cv2.imread(str(images[0])).shape[:2] == (1024, 1280)
    assert (demo / "index.html").is_file()


def test_demo_rewrites_its_own_folder_and_nothing_else(tmp_path, capsys):
    out = tmp_path / "graphcal-demo"
    assert run(capsys, "demo", "--out", out, "--images", "4", "--no-render", "--setup", "moving")[0] == EXIT_OK
    stale = out / "moving" / "report.html"
    assert "image-4" in stale.read_text(encoding="utf-8")  # the 4th image's overlay
    code, stdout, _ = run(capsys, "demo", "--out", out, "--images", "3", "--no-render", "--setup", "moving")
    assert code == EXIT_OK and "error of cam_H_tool against the truth" in stdout
    assert "image-4" not in stale.read_text(encoding="utf-8")  # nothing stale from the earlier run
    written = json.loads((out / "demo.json").read_text())["files"]
    assert sorted(written + ["demo.json"]) == sorted(
        p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()
    )
    (out / "moving" / "my-notes.txt").write_text("not graphcal's")  # a file graphcal did not write: refused (issue 14)
    code, _, err = run(capsys, "demo", "--out", out, "--images", "3", "--no-render", "--setup", "moving")
    assert code == EXIT_EXISTS
    assert_one_line_error(err, "moving/my-notes.txt")
    assert (out / "moving" / "my-notes.txt").read_text() == "not graphcal's"
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    code, _, err = run(capsys, "demo", "--out", foreign, "--images", "3", "--no-render")
    assert code == EXIT_EXISTS
    assert_one_line_error(err, str(foreign))
    assert (foreign / "notes.txt").read_text() == "keep me"


# ------------------------------------------------------------------------------------------------ calibrate
def test_calibrate_a_generated_data_set_end_to_end(demo, tmp_path, capsys, monkeypatch):
    data = demo / "data" / "moving"
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "calibrate", data)
    assert code == EXIT_OK, err
    results = tmp_path / "graphcal-moving"  # the default: ./graphcal-<data-set folder name>
    for word in ("cam_H_tool", "base_H_cal", "tool_H_cam", "+-", "reprojection RMS", "3D error", str(results)):
        assert word in out
    saved = read_result(results / "result.json")
    truth = json.loads((demo / "demo.json").read_text())["setups"]["moving"]
    assert saved.converged and saved.document["dataset"]["name"] == "graphcal-demo-moving"
    for name in ("cam_H_tool", "base_H_cal"):
        pose = halcon_pose_to_matrix(read_halcon_pose_file(results / f"{name}.dat"))
        np.testing.assert_allclose(pose, saved.poses[name], atol=1e-12)
    np.testing.assert_allclose(
        halcon_pose_to_matrix(read_halcon_pose_file(results / "tool_H_cam.dat")),
        invert(saved.poses["cam_H_tool"]),
        atol=1e-12,
    )
    assert truth["errors_against_truth"]  # the demo's own run agrees with this one
    page = (results / "report.html").read_text(encoding="utf-8")
    overlays = re.findall(r'src="data:image/jpeg;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(overlays) == 4  # one per image, embedded
    for data in overlays:
        assert cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR) is not None
    assert sorted(saved.document["files"]) == sorted(
        p.relative_to(results).as_posix() for p in results.rglob("*") if p.is_file() and p.name != "result.json"
    )


def test_calibrate_never_overwrites_without_force(demo, tmp_path, capsys):
    data = demo / "data" / "stationary"
    out = tmp_path / "res"
    assert run(capsys, "calibrate", data, "--out", out, "-q", "--no-report")[0] == EXIT_OK
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    code, _, err = run(capsys, "calibrate", data, "--out", out)
    assert code == EXIT_EXISTS
    assert_one_line_error(err, str(out / "result.json"), "--force")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    code, _, err = run(capsys, "calibrate", data, "--out", out, "--force", "-q", "--pixel-sigma", "0.05", "--no-report")
    assert code == EXIT_OK, err
    assert read_result(out / "result.json").document["covariance"]["scale"] == "declared"


def test_results_are_written_atomically(demo, tmp_path, capsys, monkeypatch):
    import graphcal.app.outputs

    data = demo / "data" / "moving"
    out = tmp_path / "res"

    def crash(*args, **kwargs):
        raise RuntimeError("power cut while writing the exports")

    # (A figure that raises is a 'report-failed' warning, the folder written: tests/faults/test_report_failure.py.)
    monkeypatch.setattr(graphcal.app.outputs, "write_exports", crash)
    code, _, err = run(capsys, "calibrate", data, "--out", out, "-q")
    assert code == EXIT_INTERNAL
    assert_one_line_error(err, "power cut", "--debug")
    assert list(tmp_path.iterdir()) == []  # no results folder, no partial folder
    monkeypatch.undo()
    assert run(capsys, "calibrate", data, "--out", out, "-q", "--no-report")[0] == EXIT_OK
    first = (out / "result.json").read_bytes()
    import graphcal.io.results

    monkeypatch.setattr(graphcal.io.results, "write_result", crash)  # after the pose files, before result.json
    assert run(capsys, "calibrate", data, "--out", out, "-q", "--force", "--no-report")[0] == EXIT_INTERNAL
    assert (out / "result.json").read_bytes() == first  # the earlier result survives a failed --force run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def _with_start(data: Path, folder: Path, name: str) -> Path:
    """A copy of the demo data set ``data`` whose manifest gives ``name``'s start pose: its reference (the rendered
    truth, as a measured pose would be given)."""
    import yaml

    copy = folder / data.name
    shutil.copytree(data, copy)
    manifest = yaml.safe_load((copy / "graphcal.yaml").read_text())
    manifest["start"] = {name: manifest["reference"][name]}
    (copy / "graphcal.yaml").write_text(yaml.safe_dump(manifest))
    return copy


def test_calibrate_options_and_json(demo, tmp_path, capsys):
    data = _with_start(demo / "data" / "stationary", tmp_path, "tool_H_cal")
    code, out, err = run(
        capsys,
        "calibrate",
        data,
        "--out",
        tmp_path / "r",
        "--json",
        "--robust",
        "huber",
        "--hold",
        "tool_H_cal.tz",
        "--max-iterations",
        "50",
        "--no-report",
    )
    assert code == EXIT_OK, err
    doc = json.loads(out)  # stdout is pure JSON
    assert doc["command"] == "calibrate" and doc["exit_code"] == 0
    result = doc["result"]
    assert result["setup"] == "stationary" and result["converged"]
    assert result["poses"]["tool_H_cal"]["sigmas"][2] == 0.0  # held
    assert np.array(result["poses"]["cam_H_base"]["matrix"]).shape == (4, 4)
    assert len(result["poses"]["cam_H_base"]["halcon_pose"]) == 7
    saved = read_result(tmp_path / "r" / "result.json")
    assert saved.document["held"]["tool_H_cal"] == ["tz"]
    assert saved.document["options"]["robust"] == "huber"
    assert result["poses"]["tool_H_cal"]["matrix"][2][3] == 0.08  # held at the manifest's start value, exactly


def test_hold_without_a_start_pose_is_refused(demo, tmp_path, capsys):
    # The value held would be graphcal's own closed-form estimate: a trial saw it 23 sigmas from the free fit,
    # with exit 0 and nothing said. Refused before the calibration, naming the option and the manifest's remedy.
    code, out, err = run(capsys, "calibrate", demo / "data" / "moving", "--out", tmp_path / "r", "--hold",
                         "base_H_cal.tz", "--no-report")  # fmt: skip
    assert code == EXIT_INPUT and not (tmp_path / "r").exists()
    assert_one_line_error(err, "--hold: holds base_H_cal.tz at the start value, but the data set gives no start pose")
    assert "start:" in err


def test_not_converged_is_exit_1_with_results(demo, tmp_path, capsys):
    code, out, err = run(
        capsys, "calibrate", demo / "data" / "moving", "--out", tmp_path / "r", "--max-iterations", "1", "--no-report"
    )
    assert code == EXIT_FAILED and "NOT CONVERGED" in out
    assert not read_result(tmp_path / "r" / "result.json").converged
    # One iteration from start values that are not the optimum: the error fell, so the advice is to run longer.
    said = " ".join((out + err).split())
    assert "error was still falling" in said and "allow more (--max-iterations)" in said, said


def test_bad_calibration_options_name_the_option(demo, tmp_path, capsys):
    data = demo / "data" / "moving"
    code, _, err = run(capsys, "calibrate", data, "--out", tmp_path / "r", "--hold", "cam_H_base.tz")
    assert code == EXIT_INPUT
    assert_one_line_error(err, "cam_H_base")
    code, _, err = run(capsys, "calibrate", data, "--hold", "tz")
    assert code == EXIT_INPUT
    assert_one_line_error(err, "--hold")
    code, _, err = run(capsys, "calibrate", data, "--hold", "cam_H_tool.tq")  # a parameter of no pose: the option
    assert code == EXIT_INPUT
    assert_one_line_error(err, "--hold: 'cam_H_tool.tq'")
    code, _, err = run(capsys, "calibrate", data, "--robust", "tukey")
    assert code == EXIT_INPUT
    assert_one_line_error(err, "--robust")


# ------------------------------------------------------------------------------------------------ bad data sets
def _broken(demo, tmp_path, how):
    folder = tmp_path / how
    if how == "empty":
        folder.mkdir()
        return folder, "is empty"
    shutil.copytree(demo / "data" / "moving", folder)
    if how == "missing-camera-file":
        (folder / "camera.dat").unlink()
        return folder, "camera.dat"
    if how == "missing-pose-file":
        (folder / "robot_poses" / "base_H_tool-2.dat").unlink()
        return folder, "base_H_tool-2.dat"
    if how == "unknown-unit":
        manifest = folder / "graphcal.yaml"
        manifest.write_text(manifest.read_text().replace("unit: m,", "unit: inch,"))
        return folder, "graphcal.yaml"
    if how == "pose-file-does-not-parse":
        pose = folder / "robot_poses" / "base_H_tool-3.dat"
        pose.write_text(pose.read_text().replace("\nt ", "\nt 0.1 oops "))
        return folder, "base_H_tool-3.dat"
    if how == "manifest-does-not-parse":
        (folder / "graphcal.yaml").write_text("setup: [moving\n")
        return folder, "graphcal.yaml"
    raise AssertionError(how)


@pytest.mark.parametrize("command", ["calibrate", "check"])
@pytest.mark.parametrize(
    "how",
    [
        "empty",
        "missing-camera-file",
        "missing-pose-file",
        "unknown-unit",
        "pose-file-does-not-parse",
        "manifest-does-not-parse",
    ],
)
def test_bad_data_sets_give_one_line_naming_the_file(demo, tmp_path, capsys, command, how):
    folder, word = _broken(demo, tmp_path, how)
    code, out, err = run(capsys, command, folder, *(["--out", tmp_path / "out"] if command == "calibrate" else []))
    assert code == EXIT_INPUT
    assert_one_line_error(err, word)
    assert not (tmp_path / "out").exists()
    if how == "unknown-unit":
        assert "inch" in err


def test_missing_folder_and_json_errors(tmp_path, capsys):
    code, out, err = run(capsys, "calibrate", tmp_path / "nowhere", "--json")
    assert code == EXIT_INPUT
    assert_one_line_error(err, "nowhere")
    message = err.strip().removeprefix("graphcal: error: ")
    assert json.loads(out) == {"exit_code": EXIT_INPUT, "error": message, "error_type": "InputError"}


def test_debug_shows_the_traceback(tmp_path, capsys):
    code, _, err = run(capsys, "check", tmp_path / "nowhere", "--debug")
    assert code == EXIT_INPUT and "Traceback" in err


def test_usage_errors_are_exit_2(capsys):
    for argv, word in (
        ((), "a command is required"),
        (("calibrate",), "DATASET"),
        (("frobnicate",), "invalid choice"),
        (("check", "x", "--bogus"), "--bogus"),
        (("demo", "--images", "many"), "--images"),
    ):
        code, _, err = run(capsys, *argv)
        assert code == EXIT_INPUT
        assert_one_line_error(err, word, "--help")
        assert len(err.strip().splitlines()) == 1  # no usage block: one line
    code, out, _ = run(capsys, "--help")
    assert code == EXIT_OK and "exit codes" in out and "calibrate" in out


# ------------------------------------------------------------------------------------------------ check
def test_check_of_pose_pairs_prints_one_line_for_them(shared_dir, capsys):
    # Pose pairs have no marks and no plate-pose fit: a row each (1,686 on a stream set) would be empty columns.
    name = "moveit_calibration_eye_to_hand_poses"
    code, out, _ = run(capsys, "check", shared_dir / "data" / name, "--manifest", f"examples/datasets/{name}.yaml")
    assert re.search(r"^\d+ pose pairs \(measured target poses", out, flags=re.MULTILINE), out
    assert "pose pair  " not in out and "PnP RMS" not in out


def test_check_of_many_images_lists_the_failed_ones(capsys):
    from types import SimpleNamespace

    from graphcal.app.terminal import Out
    from graphcal.cli import _print_check_rows

    def row(i, status):
        return SimpleNamespace(index=i, name=f"image-{i}.png", status=status, marks=49, pnp_rms_px=0.2, reason="x")

    _print_check_rows(
        Out(SimpleNamespace(json=False, quiet=True)), [row(i, "failed" if i == 7 else "marks") for i in range(45)]
    )
    out = capsys.readouterr().out
    assert "image-7.png" in out and "FAILED" in out and "image-8.png" not in out
    assert "... and 44 images with a plate found" in out


def test_check_reports_detections_and_the_input_pose_check(demo, tmp_path, capsys):
    code, out, _ = run(capsys, "check", demo / "data" / "moving")
    assert code == EXIT_OK and "ready to calibrate" in out and "images/image-4.png" in out
    folder = tmp_path / "d"
    shutil.copytree(demo / "data" / "moving", folder)
    (folder / "images" / "image-2.png").unlink()
    # Robot pose 4 paired with the wrong image: the input-pose check must see it.
    shutil.copy(folder / "robot_poses" / "base_H_tool-1.dat", folder / "robot_poses" / "base_H_tool-4.dat")
    code, out, err = run(capsys, "check", folder, "--json")
    assert code == EXIT_CHECK
    doc = json.loads(out)
    assert [r["status"] for r in doc["images"]] == ["marks", "failed", "marks", "marks"]
    assert "image file not found" in doc["images"][1]["reason"]
    # The sentences as printed (the image's file); the record keeps its data-set number.
    warned = doc["input_pose_warnings"]
    assert any("robot pose of image images/image-4.png disagrees" in w for w in warned), warned
    # The records behind the sentences: codes, data-set image numbers, and the sentence as printed (file names).
    found = {d["code"]: d for d in doc["diagnostics"]}
    assert found["input-pose-image"]["images"] == [3] and "images/image-4.png" in found["input-pose-image"]["text"]
    # Robot pose 1 is now image 4's too: a repeated pose, named by both files (a warning: two pictures could be a
    # deliberate re-shot; that image 4's plate pose disagrees with the pose is the input-pose finding above).
    assert found["repeated-poses"]["images"] == [0, 3] and found["repeated-poses"]["severity"] == "warning"
    assert "Images images/image-1.png, images/image-4.png repeat one robot pose" in found["repeated-poses"]["text"]
    # HALCON's tolerances given: its semantics, every inconsistent pair listed.
    code, out, _ = run(capsys, "check", folder, "--rotation-tolerance", "2.86", "--translation-tolerance", "5")
    assert code == EXIT_CHECK and "Inconsistent pose pair (images/image-1.png,images/image-4.png)" in out


def test_calibrate_names_images_by_their_files_and_options_by_their_flags(tmp_path, capsys):
    """A swapped image's diagnostic names its file on the command line; result.json keeps the records with codes."""
    assert (
        main(["demo", "--out", str(tmp_path / "demo"), "--images", "8", "--setup", "moving", "--no-report", "-q"]) == 0
    )
    folder = tmp_path / "demo" / "data" / "moving"
    shutil.copy(folder / "images" / "image-1.png", folder / "images" / "image-3.png")  # image 3 shows view 1
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, "calibrate", folder, "--out", out_dir, "--no-report", "--json", "-q")
    doc = json.loads(out)
    texts = {d["code"]: d["text"] for d in doc["diagnostics"]}
    # The command's words in plain_warnings and each record's text (session 11: a new user read the JSON fields),
    # the library's in each record's message.
    assert doc["plain_warnings"] == [d["text"] for d in doc["diagnostics"]]
    assert doc["result"]["warnings"] == [d["text"] for d in doc["result"]["diagnostics"]]
    assert {d["code"] for d in doc["result"]["diagnostics"]} <= {d["code"] for d in doc["diagnostics"]}
    saved = read_result(out_dir / "result.json")
    codes = [d["code"] for d in saved.diagnostics]
    assert "input-pose-image" in codes  # the input-pose check names the image whose pose it does not fit
    assert [d["text"] for d in saved.diagnostics] == saved.warnings
    assert all(set(d) == {"code", "severity", "message", "images", "parameters", "text"} for d in saved.diagnostics)
    assert texts["outlier-image"].startswith("Image images/image-3.png does not fit the others")
    assert "--robust huber" in texts["outlier-marks"] and "robust='huber'" not in texts["outlier-marks"]
    assert "--drop-outlier-images leaves it out" in texts["outlier-image"]
    outlier = next(d for d in saved.diagnostics if d["code"] == "outlier-image")
    assert outlier["images"] == [2] and outlier["severity"] == "error"  # problem image 2 is images/image-3.png
    assert outlier["message"].startswith("Image 2 does not fit the others")
    # An image that does not belong to its robot pose: the result is written, and the exit code says not to trust it.
    assert code == EXIT_DIAGNOSED and doc["exit_code"] == EXIT_DIAGNOSED == saved.verdict["exit_code"]
    assert saved.verdict["status"] == "untrusted" and "outlier-image" in {e["code"] for e in saved.verdict["errors"]}


# ------------------------------------------------------------------------------------------------ convert
def test_convert_halcon_file_quaternion_and_invert(tmp_path, capsys):
    from graphcal import halcon

    pose = [0.1, -0.2, 0.3, 10.0, 20.0, 30.0, 0]
    halcon.write_pose(pose, str(tmp_path / "p.dat"))
    code, out, _ = run(capsys, "convert", tmp_path / "p.dat", "--json")
    assert code == EXIT_OK
    doc = json.loads(out)
    np.testing.assert_allclose(doc["matrix"], halcon_pose_to_matrix(pose), atol=1e-12)
    np.testing.assert_allclose(doc["halcon_pose"][:6], pose[:6], atol=1e-9)
    q = doc["quaternion_wxyz"]
    code, out, _ = run(
        capsys,
        "convert",
        "--quaternion",
        *q,
        "--translation",
        100,
        -200,
        300,
        "--unit",
        "mm",
        "--out-unit",
        "m",
        "--type",
        2,
        "--json",
    )
    doc2 = json.loads(out)
    assert doc2["halcon_pose"][6] == 2
    np.testing.assert_allclose(halcon_pose_to_matrix(doc2["halcon_pose"]), halcon_pose_to_matrix(pose), atol=1e-9)
    code, out, _ = run(capsys, "convert", "--halcon", *pose, "--invert", "--write", tmp_path / "inv.dat", "--json")
    assert code == EXIT_OK
    np.testing.assert_allclose(read_halcon_pose_file(tmp_path / "inv.dat"), halcon.pose_invert(pose), atol=1e-9)
    code, _, err = run(capsys, "convert", "--halcon", *pose, "--write", tmp_path / "inv.dat")
    assert code == EXIT_EXISTS
    assert_one_line_error(err, "inv.dat", "--force")
    code, out, _ = run(capsys, "convert", "--matrix", *np.eye(4).ravel())
    assert code == EXIT_OK and "HALCON pose (type 0)" in out


@pytest.mark.parametrize(
    "argv, word",
    [
        (["convert"], "exactly one pose"),
        (["convert", "--quaternion", 1, 0, 0, 0], "--translation"),
        (["convert", "--quaternion", 2, 0, 0, 0, "--translation", 0, 0, 0], "unit quaternion"),
        (["convert", "--halcon", 0, 0, 0, 0, 0, 0, 7], "7"),
        (["convert", "--matrix", 1, 2, 3], "12"),
        (["convert", "--matrix", *np.eye(4).ravel(), "--type", 6], "--type"),
        (["convert", "--unit", "inch", "--matrix", *np.eye(4).ravel()], "inch"),
        (["convert", "nope.dat"], "nope.dat"),
    ],
)
def test_convert_errors(capsys, argv, word):
    code, _, err = run(capsys, *argv)
    assert code == EXIT_INPUT
    assert_one_line_error(err, word)


def test_convert_names_the_bad_line_of_a_pose_file(tmp_path, capsys):
    bad = tmp_path / "bad.dat"
    bad.write_text("f 0\nr 1 2\nt 0 0 0\n")
    code, _, err = run(capsys, "convert", bad)
    assert code == EXIT_INPUT
    assert_one_line_error(err, "bad.dat", "line 2")


# ------------------------------------------------------------------------------------------------ installed
def test_python_dash_m_and_the_console_script():
    proc = subprocess.run([sys.executable, "-m", "graphcal", "--version"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("graphcal ")
    script = Path(sys.executable).parent / "graphcal"
    if not script.exists():
        pytest.skip(f"console script not installed at {script} (pip install -e .)")
    proc = subprocess.run(
        [str(script), "convert", "--halcon", "0", "0", "0", "0", "0", "90", "0", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["quaternion_wxyz"][0] == pytest.approx(np.sqrt(0.5))


# ------------------------------------------------------------------------------------------------ real data
def test_calibrate_a_real_data_set(data_dir, tmp_path, capsys):
    folder = data_dir / "visp_tutorial_eye_in_hand_2022"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    manifest = REPO / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"
    code, out, err = run(
        capsys, "calibrate", folder, "--manifest", manifest, "--out", tmp_path / "visp", "--json", "-q"
    )
    assert code == EXIT_OK, err
    doc = json.loads(out)["result"]
    assert doc["setup"] == "moving" and doc["converged"] and doc["rms_pixels"] < 1.5
    saved = read_result(tmp_path / "visp" / "result.json")
    page = (tmp_path / "visp" / "report.html").read_text(encoding="utf-8")
    assert len(saved.images) == 8 and page.count('src="data:image/jpeg;base64,') == 8
    ref = json.loads(out)["result"]["reference_errors"]["tool_H_cam"]
    assert ref["rotation_deg"] < 2.0 and ref["translation"] < 0.02  # the published result: near, not equal
    tool_H_cam = saved.derived["tool_H_cam"]
    assert np.degrees(rotation_angle(tool_H_cam[:3, :3], invert(saved.poses["cam_H_tool"])[:3, :3])) < 1e-9
