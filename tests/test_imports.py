"""Imports follow the work (issue 17): the light commands load neither the solver nor the plotting library.

Each case runs ``graphcal.cli.main`` in a fresh interpreter (a subprocess: this test session has imported everything
already) and reads which modules it loaded. ``--help``, ``--version`` and ``convert`` must not import gtsam,
matplotlib or scipy; ``calibrate --no-report`` must not import matplotlib nor scipy; ``calibrate`` with its report
imports neither matplotlib nor PIL (graphcal draws the report's figures as SVG itself).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import graphcal

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("gtsam", "matplotlib", "scipy")

# Runs main(argv) and prints, as JSON, its exit code and which of the watched modules it loaded.
_PROBE = """
import contextlib, io, json, sys
from graphcal.cli import main
argv = json.loads(sys.argv[1])
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    code = main(argv)
print(json.dumps({"code": code, "loaded": sorted(m for m in json.loads(sys.argv[2]) if m in sys.modules)}))
"""


def _loaded(argv: list[str], cwd: Path, watched=HEAVY) -> tuple[int, list[str]]:
    env_path = str(REPO)
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(list(watched))],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin", "HOME": str(cwd)},
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    return record["code"], record["loaded"]


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["--version"],
        ["calibrate", "--help"],
        ["convert", "--halcon", "0.1", "0", "0.5", "10", "20", "30", "0"],
        ["convert", "--quaternion", "1", "0", "0", "0", "--translation", "0", "0", "1", "--invert", "--json"],
        ["convert", "--kuka", "100", "0", "500", "10", "20", "30", "--unit", "mm", "--write", "pose.dat"],
    ],
    ids=["help", "version", "calibrate-help", "convert-halcon", "convert-quaternion", "convert-kuka-write"],
)
def test_light_commands_load_no_solver_and_no_plots(argv, tmp_path):
    code, loaded = _loaded(argv, tmp_path)
    assert code == 0
    assert loaded == [], f"graphcal {' '.join(argv)} imported {loaded}"
    if "--write" in argv:
        assert (tmp_path / "pose.dat").is_file()  # the command did its work


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["calibrate", "--help"], ["plan", "--help"]])
def test_help_and_version_load_not_even_numpy(argv, tmp_path):
    """The parser and the version need no arrays: not importing numpy keeps them well below the issue's 1.3x of
    `python -c "import numpy"` (numpy is 55 ms of a 0.09 s interpreter start)."""
    code, loaded = _loaded(argv, tmp_path, watched=("numpy", *HEAVY))
    assert code == 0
    assert loaded == [], f"graphcal {' '.join(argv)} imported {loaded}"


def test_convert_of_a_controller_table_loads_no_solver(tmp_path):
    """A whole KUKA table to FANUC rows in one process (issue 15), without the solver or plots."""
    (tmp_path / "poses.csv").write_text("X,Y,Z,A,B,C\n100,0,500,10,20,30\n120,5,480,-15,25,170\n", encoding="utf-8")
    argv = ["convert", "--table", "poses.csv", "--from", "kuka", "--to", "fanuc", "--write", "fanuc.csv"]
    code, loaded = _loaded(argv, tmp_path)
    assert code == 0 and loaded == [], f"graphcal {' '.join(argv)} imported {loaded}"
    assert len((tmp_path / "fanuc.csv").read_text(encoding="utf-8").strip().splitlines()) == 3  # header + 2 rows


def test_convert_of_a_pose_file_loads_no_solver(tmp_path):
    (tmp_path / "in.dat").write_text(
        "f 0\nr 10.0 20.0 30.0\nt 0.1 0.2 0.3\n", encoding="utf-8"
    )  # a HALCON pose file, rotation in degrees
    code, loaded = _loaded(["convert", "in.dat", "--type", "2", "--json"], tmp_path)
    assert code == 0 and loaded == []


def test_the_watch_can_fail(tmp_path):
    """The probe sees an import when there is one: `convert --rotvec` uses gtsam's exponential map."""
    code, loaded = _loaded(["convert", "--rotvec", "0", "0", "1", "--translation", "0", "0", "0"], tmp_path)
    assert code == 0 and loaded == ["gtsam"]


def test_calibrate_without_report_loads_no_plots(shared_dir, tmp_path):
    folder = shared_dir / "data" / "visp_tutorial_eye_in_hand_2022"
    manifest = REPO / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"
    if not folder.is_dir():
        pytest.skip(f"{folder} is not there")
    argv = ["calibrate", str(folder), "--manifest", str(manifest), "--out", "out", "--no-report", "--quiet"]
    code, loaded = _loaded(argv, tmp_path, watched=("matplotlib", "gtsam", "scipy"))
    assert code == 0
    # The solver ran; the plotting library was never imported, nor scipy: the chain test of the usual input mistakes
    # fits with its own Levenberg-Marquardt (scipy.optimize cost a third of a second to import), the error model's
    # tests take their distributions from graphcal._distributions (scipy.special cost 0.2 s).
    assert loaded == ["gtsam"]
    assert (tmp_path / "out" / "result.json").is_file()
    versions = json.loads((tmp_path / "out" / "result.json").read_text(encoding="utf-8"))["versions"]
    assert versions["scipy"] not in ("", "unknown")  # still recorded, from the installed package's metadata


def test_calibrate_with_the_report_loads_no_plotting_library(shared_dir, tmp_path):
    """The report's figures are SVG written by graphcal.report.svg: neither matplotlib nor PIL is imported."""
    folder = shared_dir / "data" / "visp_tutorial_eye_in_hand_2022"
    manifest = REPO / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"
    if not folder.is_dir():
        pytest.skip(f"{folder} is not there")
    argv = ["calibrate", str(folder), "--manifest", str(manifest), "--out", "out", "--no-cross-check", "--quiet"]
    code, loaded = _loaded(argv, tmp_path, watched=("matplotlib", "PIL", "gtsam"))
    assert code == 0 and loaded == ["gtsam"]
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert page.count('<svg xmlns="http://www.w3.org/2000/svg" class="figure"') == 3  # the figures were drawn


def test_calibrate_of_streams_without_report_loads_no_plots(tmp_path):
    """Stream data (issue 18): the time-alignment figure is drawn with the report only, so no matplotlib."""
    from graphcal.streams.simulate import make_streams, write_stream_folder

    s = make_streams(2, duration=6.0, offset=0.05, robot_rate=50.0, camera_rate=10.0)
    folder = write_stream_folder(s, tmp_path / "streams")
    argv = ["calibrate", str(folder), "--out", "out", "--no-report", "--no-cross-check", "--quiet"]
    code, loaded = _loaded(argv, tmp_path, watched=("matplotlib", "gtsam"))
    assert code == 0
    assert loaded == ["gtsam"]  # the streams were aligned and calibrated; no figure was drawn
    doc = json.loads((tmp_path / "out" / "result.json").read_text(encoding="utf-8"))
    assert doc["time_offset"]["seconds"] is not None and not (tmp_path / "out" / "time_alignment.png").exists()


def test_public_names_are_lazy_but_complete():
    """`from graphcal import X` works for every name of __all__, dir() lists them, unknown names raise."""
    names = set(graphcal.__all__)
    assert names <= set(dir(graphcal))
    for name in names:
        assert getattr(graphcal, name) is not None
    from graphcal import HandEyeProblem, calibrate
    from graphcal.calibration import calibrate as defined
    from graphcal.problem import HandEyeProblem as problem_class

    assert calibrate is defined and HandEyeProblem is problem_class
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        graphcal.not_a_name  # noqa: B018
    from graphcal import app, report

    for package in (app, report):
        for name in package.__all__:
            assert getattr(package, name) is not None and name in dir(package)
