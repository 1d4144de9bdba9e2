"""Detection in a second thread while the main thread imports (graphcal.datasets.background, load_dataset's
``meanwhile``): the same detections bit for bit, the same errors in the same order, no import in the thread.

Truth: the same loading without the thread (detection in the calling thread, as before), on the real sets of
../shared/data (a chessboard, a dot grid, a ChArUco board) and on folders with known mistakes.
"""

from __future__ import annotations

import shutil
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from graphcal.datasets import load_dataset
from graphcal.datasets.background import detection_thread
from graphcal.datasets.detection import _detect_one
from graphcal.errors import GraphcalError

REPO = Path(__file__).resolve().parents[1]
VISP = "visp_tutorial_eye_in_hand_2022"
SETS = (VISP, "rct_test_set_10x10_eye_in_hand", "rct_test_set_charuco_static_camera")


def _manifest(name: str) -> Path:
    return REPO / "examples" / "datasets" / f"{name}.yaml"


def _same_dataset(a, b) -> None:
    assert a.failures == b.failures and a.image_names == b.image_names
    np.testing.assert_array_equal(a.base_H_tool, b.base_H_tool)  # bit for bit
    assert len(a.observations) == len(b.observations)
    for x, y in zip(a.observations, b.observations):
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x.pixels, y.pixels)
            np.testing.assert_array_equal(x.points_cal, y.points_cal)


def test_visp_set_loads_the_same_with_the_imports_meanwhile(data_dir):
    folder = data_dir / VISP
    ran = []
    threaded = load_dataset(folder, _manifest(VISP), previews=True, meanwhile=lambda: ran.append(1))
    serial = load_dataset(folder, _manifest(VISP), previews=True)
    assert ran == [1]
    _same_dataset(threaded, serial)
    for p, q in zip(threaded.previews, serial.previews):
        assert (p is None) == (q is None)
        if p is not None:
            assert p == q  # the same JPEG bytes and size


@pytest.mark.parametrize("name", SETS)
def test_the_thread_detects_every_image_without_importing(data_dir, name):
    """The first images of each real set: the thread's observations are the serial ones, and none went back to the
    main thread (an import or an exception in the thread would have sent it back)."""
    serial = load_dataset(data_dir / name, _manifest(name), previews=False)
    names = serial.image_names[:4]
    one = lambda i: _detect_one(names[i], serial.folder, serial.camera, serial.target, False)  # noqa: E731
    with detection_thread(len(names), one) as take:
        got = [take(i) for i in range(len(names))]
    assert take.redone == []
    for (obs, reason, _), want in zip(got, serial.observations[: len(names)]):
        assert (obs is None) == (want is None), reason
        if obs is not None:
            np.testing.assert_array_equal(obs.pixels, want.pixels)


def test_an_import_in_the_thread_sends_the_image_to_the_main_thread(tmp_path, monkeypatch):
    (tmp_path / "graphcal_bg_probe.py").write_text("import threading\nIMPORTED_BY = threading.current_thread()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "graphcal_bg_probe", raising=False)
    before = list(sys.meta_path)

    def one(i):
        if i == 1:
            try:
                import graphcal_bg_probe  # noqa: F401
            except ImportError:  # a caught import is still noticed (the guard's error is no ImportError anyway)
                pass
            except BaseException:
                pass  # even this is noticed
        return i * 10, threading.current_thread()

    with detection_thread(3, one) as take:
        got = [take(i) for i in range(3)]
    assert [v for v, _ in got] == [0, 10, 20]
    assert take.redone == [1]
    assert got[1][1] is threading.main_thread() and got[0][1] is not threading.main_thread()
    assert sys.modules["graphcal_bg_probe"].IMPORTED_BY is threading.main_thread()
    assert sys.meta_path == before


def test_an_error_in_the_thread_is_raised_by_the_main_thread():
    calls = []

    def one(i):
        calls.append((i, threading.current_thread() is threading.main_thread()))
        if i == 1:
            raise GraphcalError(f"image {i} is broken")
        return i

    with pytest.raises(GraphcalError, match="image 1 is broken"):
        with detection_thread(3, one) as take:
            for i in range(3):
                take(i)
    assert (1, False) in calls and (1, True) in calls  # tried in the thread, raised again here


def test_meanwhile_raising_stops_the_thread_and_restores_the_interpreter():
    interval, meta = sys.getswitchinterval(), list(sys.meta_path)
    started = threading.Event()

    def one(i):
        started.set()
        return i

    with pytest.raises(KeyError):
        with detection_thread(1000, one):
            started.wait(5)
            raise KeyError("meanwhile failed")
    assert sys.getswitchinterval() == interval and sys.meta_path == meta
    assert not any(t.name == "graphcal-detect" for t in threading.enumerate())


# ============================================================================================ errors, same order
@pytest.fixture()
def visp_copy(tmp_path, data_dir) -> Path:
    folder = tmp_path / VISP
    shutil.copytree(data_dir / VISP, folder)
    return folder


def _error(folder: Path, meanwhile) -> str:
    with pytest.raises(GraphcalError) as caught:
        load_dataset(folder, _manifest(VISP), previews=False, meanwhile=meanwhile)
    return f"{type(caught.value).__name__}: {caught.value}"


@pytest.mark.parametrize(
    "break_it",
    [
        pytest.param(lambda f: (f / "pose_fPe_3.yaml").write_text("rows: 6\ndata:\n - [oops]\n"), id="pose-file"),
        pytest.param(lambda f: (f / "camera.xml").write_text("<root><camera>"), id="camera-file"),
        pytest.param(
            lambda f: ((f / "camera.xml").write_text("<root/>"), (f / "pose_fPe_2.yaml").unlink()),
            id="camera-and-pose-file",
        ),
        pytest.param(lambda f: (f / "pose_fPe_8.yaml").unlink(), id="missing-pose"),
    ],
)
def test_the_same_error_is_raised_with_and_without_the_thread(visp_copy, break_it):
    break_it(visp_copy)
    assert _error(visp_copy, lambda: None) == _error(visp_copy, None)


def test_an_error_of_meanwhile_propagates(visp_copy):
    def meanwhile():
        raise GraphcalError("meanwhile said no")

    with pytest.raises(GraphcalError, match="meanwhile said no"):
        load_dataset(visp_copy, _manifest(VISP), previews=False, meanwhile=meanwhile)


def test_the_thread_stays_a_few_images_ahead_and_detects_one_at_a_time():
    from graphcal.datasets import background

    done, running, overlap = [], [0], []

    def one(i):
        running[0] += 1
        overlap.append(running[0])
        done.append(i)
        running[0] -= 1
        return i

    with detection_thread(200, one) as take:
        threading.Event().wait(0.3)  # meanwhile: the thread runs ahead, up to its bound
        ahead = len(done)
        got = [take(i) for i in range(200)]
    assert ahead == background._AHEAD and got == list(range(200)) and max(overlap) == 1
