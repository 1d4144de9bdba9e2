"""Session 11's new-user trial, what users read: the command line's JSON fields in its own words (images by their
files, options by their flags), options it would otherwise ignore, and the messages' wording (docs/cli.md, "JSON
output")."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids, run_cli

import graphcal.io.atomic as atomic
from graphcal.cli import EXIT_EXISTS, EXIT_FAILED, EXIT_INPUT, EXIT_STREAM, main

#: A diagnostic sentence that names an image by its problem index ("Image 2 does not fit", "images 2, 6 do not").
_INDEXED = re.compile(r"\b[Ii]mages? \d")
#: The Python API's words for options the command line spells as flags.
_PYTHON_WORDS = ("robust='huber'", "drop_outlier_images=True", "refine_intrinsics=True", "model='pixel-noise'")


def _swapped(folder: Path) -> Path:
    """The moving demo set with images/image-2.png and image-5.png swapped (problem images 1 and 4)."""
    images = folder / "moving" / "images"
    (images / "image-2.png").rename(images / "tmp.png")
    (images / "image-5.png").rename(images / "image-2.png")
    (images / "tmp.png").rename(images / "image-5.png")
    return folder / "moving"


def _in_cli_words(sentences: list[str]) -> None:
    assert sentences
    for s in sentences:
        assert not _INDEXED.search(s), s
        assert not any(w in s for w in _PYTHON_WORDS), s
    assert any("images/image-2.png" in s for s in sentences), sentences


def test_calibrate_json_warnings_name_image_files_and_flags(folder: Path, capsys):
    data = _swapped(folder)
    out = folder / "out"
    outcome = run_cli(["calibrate", data, "--out", out], capsys)
    doc = json.loads(outcome.out)
    _in_cli_words(doc["plain_warnings"])
    _in_cli_words(doc["result"]["warnings"])
    saved = json.loads((out / "result.json").read_text())
    _in_cli_words(saved["warnings"])
    # the machine-readable fields keep the problem's indices and the library's words
    records = [d for d in saved["diagnostics"] if d["images"]]
    assert records and all(isinstance(i, int) for d in records for i in d["images"])
    assert any(_INDEXED.search(d["message"]) for d in records)
    assert all(d["text"] for d in saved["diagnostics"])


def test_check_json_problems_name_image_files(folder: Path, capsys):
    data = _swapped(folder)
    outcome = run_cli(["check", data], capsys)
    doc = json.loads(outcome.out)
    _in_cli_words(doc["problems"])
    _in_cli_words(doc["input_pose_warnings"])
    assert any(_INDEXED.search(d["message"]) for d in doc["diagnostics"])


_EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "datasets"


def _pose_pair_set(data_dir: Path, folder: Path, name: str) -> Path:
    """A copy of the real pose-pair set ``name`` with its manifest from examples/datasets as its graphcal.yaml."""
    target = folder / name
    shutil.copytree(data_dir / name, target)
    shutil.copy(_EXAMPLES / f"{name}.yaml", target / "graphcal.yaml")
    return target


def test_pose_pairs_are_named_by_their_pose_files(data_dir: Path, tmp_path: Path, capsys):
    """ViSP's 2018 pose pairs with pose_fPe_3.yaml and pose_fPe_6.yaml swapped: the message names those files (not
    "pose 2, pose 5", 0-based numbers of files numbered from 1)."""
    data = _pose_pair_set(data_dir, tmp_path, "visp_tutorial_poses_2018")
    (data / "pose_fPe_3.yaml").rename(data / "tmp.yaml")
    (data / "pose_fPe_6.yaml").rename(data / "pose_fPe_3.yaml")
    (data / "tmp.yaml").rename(data / "pose_fPe_6.yaml")
    outcome = run_cli(["calibrate", data, "--out", tmp_path / "out"], capsys)
    assert outcome.code == EXIT_INPUT, outcome.err
    assert "pose_fPe_3.yaml, pose_fPe_6.yaml do not fit" in outcome.err, outcome.err
    assert not re.search(r"\bpose \d", outcome.err), outcome.err
    (error,) = [line for line in outcome.err.splitlines() if line.startswith("graphcal: error:")]
    assert "the chain of the other pairs misses each of their target poses" in error and "image" not in error


def test_pose_pairs_of_one_file_are_named_by_its_entries(data_dir: Path, tmp_path: Path, capsys):
    """camodocal's pairs are entries of one file: the repeated robot pose names them ``<file> #n`` (from 1) and
    calls them pose pairs, not images."""
    data = _pose_pair_set(data_dir, tmp_path, "camodocal_example_eye_to_hand")
    outcome = run_cli(["check", data], capsys)
    doc = json.loads(outcome.out)
    repeated = next(d for d in doc["diagnostics"] if d["code"] == "repeated-poses")
    assert repeated["images"] == [28, 29]  # 0-based, for programs
    assert repeated["text"].startswith("Pose pairs TransformPairsInput.yml #29, TransformPairsInput.yml #30 repeat")
    assert "keep one pair per pose" in repeated["text"] and "image" not in repeated["text"]


def _pose_sigmas_on_images(f: Path):
    return ["calibrate", f / "moving", "--out", f / "out", "--pose-sigmas", "0.1", "1", "--no-report"]


def _convert_to_without_table(f: Path):
    return ["convert", "--ur", "0.5", "0.1", "0.8", "0", "3.1", "0.2", "--to", "kuka"]


def _convert_from_without_table(f: Path):
    return ["convert", "--ur", "0.5", "0.1", "0.8", "0", "3.1", "0.2", "--from", "kuka"]


FAULTS = [
    Fault("--pose-sigmas on an image set", _pose_sigmas_on_images, EXIT_INPUT, "InputError",
          ("--pose-sigmas", "pose-pair data sets", "holds images", "--pixel-sigma")),
    Fault("convert --to without --table", _convert_to_without_table, EXIT_INPUT, "InputError",
          ("--to", "applies to --table only", "every form")),
    Fault("convert --from without --table", _convert_from_without_table, EXIT_INPUT, "InputError",
          ("--from", "applies to --table only")),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
    assert not (folder / "out").exists()  # refused before anything is written


def test_pixel_sigma_on_pose_pairs_is_refused(data_dir: Path, tmp_path: Path, capsys):
    """Tabb's pose pairs have no marks: --pixel-sigma would change nothing (exit 0) and is refused, as --robust is."""
    data = _pose_pair_set(data_dir, tmp_path, "tabb_rwhe_dataset1")
    argv = ["calibrate", data, "--out", tmp_path / "out", "--pixel-sigma", "0.3"]
    phrases = ("--pixel-sigma", "pose pairs (no marks)", "--pose-sigmas")
    check_fault(
        Fault("--pixel-sigma on pose pairs", lambda f: argv, EXIT_INPUT, "InputError", phrases), tmp_path, capsys
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("model", ["intrinsics", "intrinsics+per-image", "per-image"])
def test_a_model_on_pose_pairs_is_refused_naming_the_option(data_dir: Path, tmp_path: Path, capsys, model):
    """Tabb's pose pairs (no camera): every --model is refused alike, never "the intrinsics of a NoneType"."""
    data = _pose_pair_set(data_dir, tmp_path, "tabb_rwhe_dataset1")
    argv = ["calibrate", data, "--out", tmp_path / "out", "--model", model]
    phrases = ("--model", "needs images with marks", "pose pairs")
    outcome = check_fault(Fault(f"--model {model} on pose pairs", lambda f: argv, EXIT_INPUT, "InputError", phrases),
                          tmp_path, capsys)  # fmt: skip
    assert "NoneType" not in outcome.err + outcome.out


_REPO = Path(__file__).resolve().parents[2]


def _full(folder: Path, stream: str, *options: str) -> subprocess.CompletedProcess:
    """``graphcal [options] calibrate moving --out out`` with ``stream`` (stdout or stderr) on /dev/full (a disk that
    is full), the other captured."""
    env = dict(os.environ, PYTHONPATH=str(_REPO))
    argv = [sys.executable, "-m", "graphcal", *options, "calibrate", str(folder / "moving"), "--out",
            str(folder / "out"), "--no-report", "--no-cross-check"]  # fmt: skip
    with open("/dev/full", "w") as full:
        where = {"stdout": full} if stream == "stdout" else {"stderr": full}
        other = {"stderr": subprocess.PIPE} if stream == "stdout" else {"stdout": subprocess.PIPE}
        return subprocess.run(argv, cwd=folder, env=env, text=True, timeout=300, **where, **other)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("options", [(), ("--json",)], ids=["text", "json"])
def test_a_full_stdout_is_named_and_the_results_folder_said_written(folder: Path, options):
    """stdout on a full disk: no traceback, exit 7, and stderr says it was stdout and that the results are there."""
    run = _full(folder, "stdout", *options)
    assert run.returncode == EXIT_STREAM, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    assert "stdout could not be written (No space left on device)" in run.stderr, run.stderr
    assert f"the results folder {folder / 'out'} is written" in run.stderr, run.stderr
    assert (folder / "out" / "result.json").is_file()


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_stderr_is_named_on_stdout(folder: Path):
    """stderr on a full disk (its first note cannot be written: the command stops there), said on stdout."""
    run = _full(folder, "stderr")
    assert run.returncode == EXIT_STREAM, run.stdout
    assert "Traceback" not in run.stdout
    assert "graphcal: error: stderr could not be written (No space left on device)" in run.stdout, run.stdout
    assert "no results folder was written" in run.stdout and not (folder / "out").exists()


# ------------------------------------------------------------------------------------------------ wording
def test_one_iteration_is_singular(folder: Path, capsys):
    argv = ["calibrate", folder / "moving", "--out", folder / "out", "--max-iterations", "1", "--no-report",
            "--no-cross-check"]  # fmt: skip
    assert main([str(a) for a in argv]) == EXIT_FAILED
    captured = capsys.readouterr()
    assert "1 iteration, NOT CONVERGED" in captured.out, captured.out
    assert "The optimiser stopped after 1 iteration without converging" in captured.err, captured.err
    assert "1 iterations" not in captured.out + captured.err


@pytest.mark.parametrize(
    "scale, words",
    [(3.7351, "the plate is 3.7 times as large as declared (not a few percent off"),
     (0.27, "the plate is 0.27 times as large as declared"),
     (1.005, "the plate is 0.5 % larger than declared"),
     (0.99, "the plate is 1 % smaller than declared")],
)  # fmt: skip
def test_a_plate_scale_far_from_1_reads_as_a_factor(scale, words):
    """The swapped-image trial's 'the plate is 2.7e+02 % larger': a factor of 2 or more is said as a factor."""
    import numpy as np

    from graphcal.plate_scale import PlateScale, plate_scale_diagnostic

    found = PlateScale(scale, 1e-5, np.full(6, 1e-3), np.full(6, 1e-2))
    (d,) = plate_scale_diagnostic(found, ("cam_H_tool", "base_H_cal"), np.eye(12) * 1e-6)
    assert words in d.message, d.message
    assert not re.search(r"e\+\d+ %", d.message) and d.parameters["scale"] == scale  # no "2.7e+02 %"


def test_demo_over_a_folder_with_a_user_file_does_not_suggest_force(tmp_path: Path, capsys, folder: Path):
    """demo takes no --force: its refusal says what demo replaces instead."""
    out = tmp_path / "d"
    assert main(["demo", "--out", str(out), "--images", "3", "--no-render", "--no-report", "-q"]) == 0
    (out / "mine.txt").write_text("my notes")
    capsys.readouterr()
    assert main(["demo", "--out", str(out), "--images", "3", "--no-render", "--no-report", "-q"]) == EXIT_EXISTS
    err = capsys.readouterr().err
    assert "graphcal demo replaces only the files graphcal wrote" in err and "mine.txt" in err, err
    assert "--force" not in err
    assert (out / "mine.txt").read_text() == "my notes"


def test_a_read_only_file_system_says_so(folder: Path, capsys, monkeypatch):
    """A read-only mount (emulated: os.access says no, statvfs says ST_RDONLY): the system's reason, not
    'permission denied'."""
    ro = folder / "ro"
    ro.mkdir()
    real_access, real_statvfs = os.access, os.statvfs
    monkeypatch.setattr(os, "access", lambda p, *a, **k: False if Path(p) == ro else real_access(p, *a, **k))
    monkeypatch.setattr(
        os, "statvfs", lambda p: types.SimpleNamespace(f_flag=os.ST_RDONLY) if Path(p) == ro else real_statvfs(p)
    )
    outcome = run_cli(["calibrate", folder / "moving", "--out", ro / "r"], capsys)
    assert outcome.code == EXIT_INPUT and outcome.error_record["error_type"] == "OutputWriteError"
    assert "is not writable (Read-only file system)" in outcome.err and "--out" in outcome.err, outcome.err


def test_a_full_disk_names_out_and_a_new_folder_was_not_made(folder: Path, capsys, monkeypatch):
    """Every write fails as on a full disk: the error names --out (the option), and says a folder that was not
    there before was not made (not 'is as it was')."""
    real = atomic._write_file

    def write(fd, data):
        raise OSError(28, os.strerror(28))

    monkeypatch.setattr(atomic, "_write_file", write)
    outcome = run_cli(["calibrate", folder / "moving", "--out", folder / "new", "--no-report"], capsys)
    assert real is not None and outcome.code == EXIT_INPUT, outcome.err
    assert outcome.err.startswith("graphcal: error: --out: cannot write"), outcome.err
    assert "No space left on device" in outcome.err and "is as it was" not in outcome.err
    assert f"{folder / 'new'} was not made" in outcome.err and not (folder / "new").exists()


@pytest.mark.parametrize("flag", ["--pixel-sigma", "--robust-threshold"])
def test_a_bad_number_names_the_flag(folder: Path, capsys, flag):
    extra = ["--robust", "huber"] if flag == "--robust-threshold" else []
    outcome = run_cli(["calibrate", folder / "moving", "--out", folder / "out", flag, "-1", *extra], capsys)
    assert outcome.code == EXIT_INPUT and outcome.error_record["error_type"] == "InputError"
    assert f"graphcal: error: {flag}: must be a finite number > 0, got -1" in outcome.err, outcome.err


# ------------------------------------------------------------------------------------------------ exports
_COMMENTED_EXPORTS = (
    "static_transform_publisher.sh", "camera_tf.launch.py", "graphcal_handeye.calib", "moveit_camera_pose.launch",
    "opencv.yaml", "cam_H_tool.dat", "base_H_cal.dat", "tool_H_cam.dat",
)  # fmt: skip


@pytest.mark.parametrize("model", ["intrinsics", "pixel-noise"])
def test_exports_say_when_the_pose_holds_only_with_the_refined_camera(folder: Path, capsys, model):
    """--model intrinsics refines the demo's pinhole camera: every export with comments says the transform holds
    with the refined camera's files (those result.json records as exact) only, as the summary and `graphcal export`
    do; a held camera, none."""
    out = folder / "out"
    argv = ["calibrate", folder / "moving", "--out", out, "--model", model, "--no-report", "--no-cross-check"]
    code = main([str(a) for a in argv])
    printed = capsys.readouterr().out
    refined = model == "intrinsics"
    record = json.loads((out / "result.json").read_text())["refined_camera"] or {"files": []}
    exact = [f["file"] for f in record["files"] if f["written"] and f["exact"]]
    assert code == 0 and bool(exact) == refined and all((out / f).is_file() for f in exact)
    names = " or ".join(exact)
    assert (f"the poses hold with the refined camera only ({names})" in printed) == refined, printed
    holds = f"this transform holds with the refined camera only ({names}, beside result.json)"
    for name in _COMMENTED_EXPORTS:
        assert (holds in (out / name).read_text()) == refined, name
    assert main(["export", str(out / "result.json"), "--out", str(folder / "again")]) == 0
    printed = capsys.readouterr().out
    assert (f"holds with {' or '.join(str(out / f) for f in exact)} only" in printed) == refined, printed
    for name in _COMMENTED_EXPORTS:
        assert (holds in (folder / "again" / name).read_text()) == refined, name


# ------------------------------------------------------------------------------------------------ the library's
def test_the_librarys_checks_of_options_that_would_be_ignored():
    """graphcal.options' refusals for the lead to call from calibrate() (calibration.py is not this branch's):
    pixel_sigma and a model on pose pairs, pose_sigmas without measured target poses."""
    from graphcal.errors import InputError
    from graphcal.options import check_mark_options, check_pose_pair_options

    check_pose_pair_options(None, False)  # nothing asked that marks would need
    check_mark_options(None, False)
    check_mark_options((0.01, 0.001), True)
    with pytest.raises(InputError, match=r"^pixel_sigma: is the marks' noise in pixels"):
        check_pose_pair_options(None, False, 0.3)
    with pytest.raises(InputError, match=r"^model: 'intrinsics' needs images with marks"):
        check_pose_pair_options(None, False, None, "intrinsics")
    with pytest.raises(InputError, match=r"^pose_sigmas: is the noise of measured target poses"):
        check_mark_options((0.01, 0.001), False)
