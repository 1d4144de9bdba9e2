"""Detection in a forked child while the parent imports (graphcal.datasets.detection_process, `graphcal calibrate
--no-report` on Linux): the same detections bit for bit, the same errors, whatever the child could not do done by
the parent; and the program's own process settings (graphcal.app.process_settings).

Truth: the same loading without a child (detection in the calling thread), on the real sets of ../shared/data (a
chessboard, a dot grid, a ChArUco board), and children made to fail in known ways.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from graphcal.datasets import detection_process, load_dataset
from graphcal.datasets.detection import _detect_one
from graphcal.datasets.detection_process import detection_process as in_child
from graphcal.errors import GraphcalError

REPO = Path(__file__).resolve().parents[1]
VISP = "visp_tutorial_eye_in_hand_2022"
SETS = (VISP, "rct_test_set_10x10_eye_in_hand", "rct_test_set_charuco_static_camera")

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the child is forked on Linux only")


@pytest.fixture(autouse=True)
def _one_thread():
    if threading.active_count() != 1:  # (a fork copies one thread: graphcal never forks then, nor do these tests)
        pytest.skip("another thread runs in this test process")


def _manifest(name: str) -> Path:
    return REPO / "examples" / "datasets" / f"{name}.yaml"


def _same_observations(got, want) -> None:
    assert len(got) == len(want)
    for x, y in zip(got, want):
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x.pixels, y.pixels)  # bit for bit
            np.testing.assert_array_equal(x.points_cal, y.points_cal)
            assert not x.pixels.flags.writeable and not x.points_cal.flags.writeable  # as the constructor makes them


@pytest.mark.parametrize("name", SETS)
def test_the_child_detects_every_image_as_this_process_does(data_dir, name):
    serial = load_dataset(data_dir / name, _manifest(name), previews=False)
    names = serial.image_names[:5]
    one = lambda i: _detect_one(names[i], serial.folder, serial.camera, serial.target, False)  # noqa: E731
    with in_child(len(names), one) as take:
        got = [take(i) for i in range(len(names))]
    assert take.redone == []
    want = [one(i) for i in range(len(names))]
    assert [reason for _, reason, _ in got] == [reason for _, reason, _ in want]
    _same_observations([obs for obs, _, _ in got], [obs for obs, _, _ in want])


def test_load_dataset_with_the_child_allowed_is_the_serial_loading(data_dir, monkeypatch):
    monkeypatch.setattr(detection_process, "_ALLOWED", [True])
    forks = []
    real_fork = os.fork
    monkeypatch.setattr(os, "fork", lambda: forks.append(1) or real_fork())
    ran = []
    forked = load_dataset(data_dir / VISP, _manifest(VISP), previews=False, meanwhile=lambda: ran.append(1))
    serial = load_dataset(data_dir / VISP, _manifest(VISP), previews=False)
    assert ran == [1] and forks == [1]
    assert forked.failures == serial.failures and forked.image_names == serial.image_names
    np.testing.assert_array_equal(forked.base_H_tool, serial.base_H_tool)
    _same_observations(forked.observations, serial.observations)
    # The report's previews are made in the child: the same JPEG bytes as this process makes.
    forked = load_dataset(data_dir / VISP, _manifest(VISP), previews=True, meanwhile=lambda: None)
    serial = load_dataset(data_dir / VISP, _manifest(VISP), previews=True)
    assert forks == [1, 1]
    _same_observations(forked.observations, serial.observations)
    assert len(forked.previews) == len(serial.previews) and all(p is not None for p in serial.previews)
    assert forked.previews == serial.previews  # (frozen dataclasses: the JPEG bytes and the sizes)


def _parent_pid_marker():
    parent = os.getpid()
    return lambda: os.getpid() == parent


def test_what_the_child_could_not_do_the_parent_does():
    in_parent = _parent_pid_marker()

    def one(i):
        if not in_parent():
            if i == 1:
                raise GraphcalError("only the child fails here")
            if i == 2:
                return (lambda: None), "a result that does not pickle", None
            if i == 4:
                os._exit(3)  # the child dies: the parent detects 4 and 5 itself
        return None, f"image {i} in {'parent' if in_parent() else 'child'}", None

    with in_child(6, one) as take:
        got = [take(i) for i in range(6)]
    assert take.redone == [1, 2, 4, 5]
    assert [reason for _, reason, _ in got] == [
        "image 0 in child",
        "image 1 in parent",
        "image 2 in parent",
        "image 3 in child",
        "image 4 in parent",
        "image 5 in parent",
    ]


def test_an_error_in_the_child_is_raised_by_the_parent():
    def one(i):
        if i == 1:
            raise GraphcalError(f"image {i} is broken")
        return None, "fine", None

    with pytest.raises(GraphcalError, match="image 1 is broken"):
        with in_child(3, one) as take:
            for i in range(3):
                take(i)


def test_leaving_the_block_early_ends_the_child(tmp_path):
    started = tmp_path / "started"

    def one(i):
        started.touch()
        threading.Event().wait(0.01)
        return None, str(i), None

    with pytest.raises(KeyError):
        with in_child(100_000, one) as take:
            take(0)
            raise KeyError("meanwhile failed")
    assert started.exists()
    assert detection_process.reap_children() == []  # killed, then reaped
    with pytest.raises(ChildProcessError):  # no child left
        os.waitpid(-1, os.WNOHANG)


@pytest.fixture()
def visp_copy(tmp_path, data_dir) -> Path:
    folder = tmp_path / VISP
    shutil.copytree(data_dir / VISP, folder)
    return folder


@pytest.mark.parametrize(
    "break_it",
    [
        pytest.param(lambda f: (f / "image-3.png").write_bytes(b"not a png"), id="unreadable-image"),
        pytest.param(lambda f: (f / "image-5.png").unlink(), id="missing-image"),
        pytest.param(lambda f: (f / "pose_fPe_8.yaml").unlink(), id="missing-pose"),
    ],
)
def test_the_same_data_set_or_error_with_and_without_the_child(visp_copy, monkeypatch, break_it):
    break_it(visp_copy)

    def load(allowed):
        monkeypatch.setattr(detection_process, "_ALLOWED", [allowed])
        try:
            ds = load_dataset(visp_copy, _manifest(VISP), previews=False, meanwhile=lambda: None)
        except GraphcalError as exc:
            return f"{type(exc).__name__}: {exc}"
        return ds.failures, [None if o is None else o.pixels.tobytes() for o in ds.observations]

    assert load(True) == load(False)


# ============================================================================================ the process settings
_PROBE = """
import json, os, sys
from graphcal.app.process_settings import configure_process
from graphcal.datasets import detection_process
configure_process()
import numpy
print(json.dumps({"blas": os.environ.get("OPENBLAS_NUM_THREADS"), "fork": detection_process.can_fork()}))
"""


@pytest.mark.parametrize(
    ("env", "blas"),
    [({}, "1"), ({"OPENBLAS_NUM_THREADS": "2"}, "2"), ({"OMP_NUM_THREADS": "2"}, None)],
    ids=["unset", "openblas-set", "omp-set"],
)
def test_the_program_asks_for_one_blas_thread_unless_the_user_chose(tmp_path, env, blas):
    clean = {
        k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
    }
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env={**clean, **env, "PYTHONPATH": str(REPO)},
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"blas": blas, "fork": True}


def test_the_program_and_main_give_the_same_calibration(tmp_path, data_dir):
    """`python -m graphcal calibrate --no-report` (one BLAS thread, the detection in a child) against
    graphcal.cli.main in a plain interpreter (the thread, OpenBLAS's own thread count): the same printed lines and
    the same files, to the byte, apart from the run's date."""
    args = ["calibrate", str(data_dir / VISP), "--manifest", str(_manifest(VISP)), "--force", "--no-report",
            "--no-cross-check"]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    env["PYTHONPATH"] = str(REPO)
    runs = {}
    for how, argv in (
        ("program", [sys.executable, "-m", "graphcal"]),
        ("main", [sys.executable, "-c", "import sys; from graphcal.cli import main; sys.exit(main(sys.argv[1:]))"]),
    ):
        out = tmp_path / how
        proc = subprocess.run([*argv, *args, "--out", str(tmp_path / "out")], capture_output=True, text=True,
                              timeout=300, cwd=tmp_path, env=env)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        shutil.move(tmp_path / "out", out)
        files = {}
        for f in sorted(out.rglob("*")):
            text = f.read_text(encoding="utf-8")
            if f.name == "result.json":
                record = json.loads(text)
                record.pop("created", None)
                text = json.dumps(record, sort_keys=True)
            files[f.name] = "\n".join(line for line in text.splitlines() if not line.startswith("# graphcal "))
        stdout = [line for line in proc.stdout.splitlines() if "calibrated in" not in line]
        runs[how] = (stdout, proc.stderr, files)
    assert runs["program"] == runs["main"]


def _many_images(folder: Path, data_dir: Path, count: int) -> Path:
    """The ViSP set's eight images and poses, repeated to ``count`` (links), with a manifest for them."""
    src = data_dir / VISP
    folder.mkdir()
    for name in ("camera.xml",):
        (folder / name).symlink_to(src / name)
    for k in range(1, count + 1):
        j = (k - 1) % 8 + 1
        (folder / f"image-{k}.png").symlink_to(src / f"image-{j}.png")
        (folder / f"pose_fPe_{k}.yaml").symlink_to(src / f"pose_fPe_{j}.yaml")
    text = _manifest(VISP).read_text(encoding="utf-8")
    text = text.replace("indices: [1, 2, 3, 4, 5, 6, 7, 8]", f"indices: [{', '.join(map(str, range(1, count + 1)))}]")
    assert "indices: [1, 2, 3, 4, 5, 6, 7, 8, 9," in text
    manifest = folder / "graphcal.yaml"
    manifest.write_text(text, encoding="utf-8")
    return manifest


def _processes_naming(text: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                pass
    return found


def test_a_stopped_program_leaves_no_child_detecting(tmp_path, data_dir):
    """SIGTERM while the child detects: the program ends with 143, its partial folder removed, and the child (whose
    command line is the program's) is gone with it."""
    import signal
    import time

    folder = tmp_path / "many"
    manifest = _many_images(folder, data_dir, 400)
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    env["PYTHONPATH"] = str(REPO)
    argv = [sys.executable, "-m", "graphcal", "calibrate", str(folder), "--manifest", str(manifest), "--no-report",
            "--no-cross-check", "--quiet", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(_processes_naming(str(manifest))) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)  # until the child is forked (two processes with the program's command line)
    time.sleep(1.0)  # the parent's imports done (a signal inside an extension's initialisation is another matter)
    assert proc.poll() is None, proc.communicate()
    assert len(_processes_naming(str(manifest))) == 2  # the child still detects (400 images take a few seconds)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert "stopped by SIGTERM" in stderr
    time.sleep(0.2)
    assert _processes_naming(str(manifest)) == []
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_a_fork_that_fails_leaves_the_detection_to_the_thread(monkeypatch):
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    with in_child(3, lambda i: (None, f"image {i} in {threading.current_thread().name}", None)) as take:
        got = [take(i) for i in range(3)]
    assert [reason for _, reason, _ in got] == [f"image {i} in graphcal-detect" for i in range(3)]
