"""Exit codes that tell the truth (issue 14, item 2): a result that should not be trusted does not exit 0.

A calibration whose diagnostics hold an error (an image that does not belong to its robot pose, a gross mark)
exits with EXIT_DIAGNOSED (6) and still writes its results, result.json recording the verdict; a healthy set
exits 0; every warning, the images left out included, reaches ``--json`` naming the image file.

The image faults need enough images for the others to outvote the wrong one: they use a 12-image demo set
(made once per session, beside the harness's 6-image sets).
"""

from __future__ import annotations

import atexit
import json
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from _faults import Fault, check_fault, ids, run_cli

from graphcal.app.verdict import VERDICTS
from graphcal.cli import EXIT_CHECK, EXIT_CODES, EXIT_DIAGNOSED, EXIT_OK, main
from graphcal.io.results import read_result

_DEMO12: dict = {}
FAST = ["--no-report", "--no-cross-check"]  # what the rows test does not depend on either


def _moving12(f: Path) -> Path:
    """A copy of a 12-image moving-camera demo set in ``f/m12`` (rendered once per session)."""
    if "data" not in _DEMO12:
        base = Path(tempfile.mkdtemp(prefix="graphcal-faults-demo12-"))
        atexit.register(shutil.rmtree, base, True)
        argv = ["demo", "--out", str(base / "demo"), "--images", "12", "--setup", "moving", "--no-report", "-q"]
        assert main(argv) == EXIT_OK
        _DEMO12["data"] = base / "demo" / "data" / "moving"
    shutil.copytree(_DEMO12["data"], f / "m12")
    return f / "m12"


def _swap(a: Path, b: Path) -> None:
    tmp = a.with_suffix(".swap")
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)


def _mirror(path: Path) -> None:
    cv2.imwrite(str(path), cv2.flip(cv2.imread(str(path), cv2.IMREAD_UNCHANGED), 1))


def _copy12(f: Path):
    d = _moving12(f)
    shutil.copy(d / "images/image-2.png", d / "images/image-9.png")  # image 9 shows view 2
    return ["calibrate", d, "--out", f / "r", *FAST]


def _copy6(f: Path):
    shutil.copy(f / "moving/images/image-2.png", f / "moving/images/image-5.png")
    return ["calibrate", f / "moving", "--out", f / "r", *FAST]


def _swapped12(f: Path):
    d = _moving12(f)
    _swap(d / "images/image-2.png", d / "images/image-8.png")
    return ["calibrate", d, "--out", f / "r", *FAST]


def _mirrored12(f: Path):
    d = _moving12(f)
    _mirror(d / "images/image-3.png")  # the plate detector still finds it; no rigid pose maps it
    return ["calibrate", d, "--out", f / "r", *FAST]


def _copy12_robust(f: Path):
    return _copy12(f) + ["--robust", "huber"]


def _copy12_dropped(f: Path):
    return _copy12(f) + ["--drop-outlier-images"]


def _blob(f: Path) -> Path:
    """The 6-image moving set with a dark blob painted beside mark 20 of images/image-4.png: its detected centre
    moves 1.6 px (160 sigma of this detection's noise) while the plate is still found."""
    from graphcal.datasets import load_dataset

    d = f / "moving"
    x, y = load_dataset(d).observations[3].pixels[20]
    path = d / "images/image-4.png"
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    cv2.circle(image, (int(round(x + 12)), int(round(y))), 10, 0, -1)
    cv2.imwrite(str(path), image)
    return d


def _blob_calibrate(f: Path):
    return ["calibrate", _blob(f), "--out", f / "r", *FAST]


def _blob_check(f: Path):
    return ["check", _blob(f)]


def _good6(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-report"]


def _good_stationary6(f: Path):
    return ["calibrate", f / "stationary", "--out", f / "r", *FAST]


def _help(f: Path):
    return ["--help"]


def _calibrate_help(f: Path):
    return ["calibrate", "--help"]


def _missing_image(f: Path):
    (f / "moving/images/image-3.png").unlink()
    return ["calibrate", f / "moving", "--out", f / "r", *FAST]


def _unreadable_image(f: Path):
    (f / "moving/images/image-3.png").write_bytes(b"this is not a PNG file\n")
    return ["calibrate", f / "moving", "--out", f / "r", *FAST]


UNTRUSTED = "should not be trusted until they are fixed"

FAULTS = [
    Fault("an image replaced by a copy of another", _copy12, EXIT_DIAGNOSED, None,
          ("images/image-9.png does not belong to its robot pose", UNTRUSTED)),
    Fault("an image replaced by a copy of another, 6 images", _copy6, EXIT_DIAGNOSED, None,
          ("images/image-5.png does not belong to its robot pose", UNTRUSTED)),
    Fault("two swapped images", _swapped12, EXIT_DIAGNOSED, None,
          ("images/image-2.png, images/image-8.png do not belong to their robot poses", UNTRUSTED)),
    Fault("a mirrored image", _mirrored12, EXIT_DIAGNOSED, None,
          ("images/image-3.png does not belong to its robot pose", UNTRUSTED)),
    Fault("a copied image under --robust huber", _copy12_robust, EXIT_DIAGNOSED, None,
          ("images/image-9.png does not belong", UNTRUSTED)),
    Fault("a copied image left out by --drop-outlier-images", _copy12_dropped, EXIT_OK, None,
          ("Dropped images images/image-9.png", '"status": "calibrated"')),
    Fault("one mark moved by a blob beside it", _blob_calibrate, EXIT_DIAGNOSED, None,
          ("In images/image-4.png, a mark lies far from where the image's other marks put it", "mark 20 by",
           '"code": "gross-mark"', UNTRUSTED)),
    Fault("check names the same gross mark", _blob_check, EXIT_CHECK, None, ("gross-mark", "mark 20 by")),
    Fault("a good data set", _good6, EXIT_OK, None, ('"status": "calibrated"', '"exit_code": 0')),
    Fault("a good stationary data set", _good_stationary6, EXIT_OK, None, '"status": "calibrated"'),
    Fault("graphcal --help lists exit code 6", _help, EXIT_OK, None,
          ("6    calibrated, but the diagnostics found errors", "records the verdict")),
    Fault("graphcal calibrate --help lists exit code 6", _calibrate_help, EXIT_OK, None,
          "6    calibrated, but the diagnostics found errors"),
    Fault("a missing image file reaches --json", _missing_image, EXIT_OK, None,
          ("images/image-3.png (data-set image 2) was left out: image file not found", '"code": "image-unusable"')),
    Fault("an unreadable image file reaches --json", _unreadable_image, EXIT_OK, None,
          "images/image-3.png (data-set image 2) was left out: cannot be read as an image"),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault, folder, capsys):
    check_fault(fault, folder, capsys)


def _json(outcome) -> dict:
    return json.loads(outcome.out)


def test_one_mark_700_px_off_is_an_error_and_moves_nothing(folder, capsys, monkeypatch):
    """The issue's case, as a detector that returns one mark 700 px off: exit 6 naming the image and the mark,
    and the poses those of the clean set (the mark is left out of the fit: one mark of 294 fewer)."""
    from graphcal.datasets import loading

    clean = _json(run_cli(["calibrate", folder / "moving", "--out", folder / "clean", *FAST], capsys))
    detect = loading.detect_all

    def one_mark_off(*args, **kwargs):
        observations, failures = detect(*args, **kwargs)
        o = observations[3]
        pixels = o.pixels.copy()
        pixels[20, 0] += 700.0
        observations[3] = type(o)(o.points_cal, pixels)
        return observations, failures

    monkeypatch.setattr(loading, "detect_all", one_mark_off)
    fault = Fault("one mark 700 px off", lambda f: ["calibrate", f / "moving", "--out", f / "r", *FAST],
                  EXIT_DIAGNOSED, None, ("In images/image-4.png, a mark lies far", "mark 20 by 700 px"))  # fmt: skip
    doc = _json(check_fault(fault, folder, capsys))
    assert [e["code"] for e in doc["verdict"]["errors"]] == ["gross-mark"]
    for name, pose in clean["result"]["poses"].items():
        # One mark of 294 fewer moves the poses by a fraction of their sigmas (0.01 px noise): under 1e-6 m here.
        np.testing.assert_allclose(doc["result"]["poses"][name]["matrix"], pose["matrix"], atol=1e-6)


def test_an_untrusted_result_is_written_and_records_its_verdict(folder, capsys):
    """Exit 6 still writes every result file; result.json and --json carry the verdict and the errors, named."""
    outcome = check_fault(FAULTS[0], folder, capsys)
    doc = _json(outcome)
    saved = read_result(folder / "r" / "result.json")
    assert doc["exit_code"] == saved.verdict["exit_code"] == EXIT_DIAGNOSED
    assert saved.verdict["status"] == doc["verdict"]["status"] == "untrusted"
    assert saved.verdict["meaning"] == VERDICTS["untrusted"][1]
    errors = saved.verdict["errors"]
    assert {e["severity"] for e in errors} == {"error"} and "image-outside-budget" in {e["code"] for e in errors}
    assert any("images/image-9.png" in e["text"] for e in errors)  # named by file, as the command says it
    assert set(doc["files"]) <= {p.relative_to(folder / "r").as_posix() for p in (folder / "r").rglob("*")}
    assert {"result.json", "cam_H_tool.dat", "base_H_cal.dat", "tool_H_cam.dat"} <= set(doc["files"])


def test_a_trusted_result_records_its_verdict_too(folder, capsys):
    doc = _json(check_fault(FAULTS[8], folder, capsys))
    saved = read_result(folder / "r" / "result.json")
    assert (
        saved.verdict
        == doc["verdict"]
        == {
            "status": "calibrated",
            "exit_code": EXIT_OK,
            "meaning": "calibrated; no diagnostic of severity error",
            "errors": [],
        }
    )


def test_every_warning_reaches_json_and_names_the_image_file(folder, capsys):
    """The images left out are in --json's diagnostics and plain_warnings (they used to be on stderr only)."""
    (folder / "moving/images/image-3.png").unlink()
    (folder / "moving/images/image-5.png").write_bytes(b"not an image")
    outcome = run_cli(["calibrate", folder / "moving", "--out", folder / "r", *FAST], capsys)
    assert outcome.code == EXIT_OK and outcome.err == ""  # --json: nothing but JSON, nowhere else
    doc = _json(outcome)
    unusable = [d for d in doc["diagnostics"] if d["code"] == "image-unusable"]
    assert [(d["parameters"]["name"], d["parameters"]["reason"]) for d in unusable] == [
        ("images/image-3.png", "image file not found"),
        ("images/image-5.png", "cannot be read as an image"),
    ]
    assert all(d["text"] in doc["plain_warnings"] for d in unusable)
    assert all(d["text"].startswith(d["parameters"]["name"]) for d in unusable)
    saved = read_result(folder / "r" / "result.json")
    assert sum(d["code"] == "image-unusable" for d in saved.diagnostics) == 2


def test_the_help_lists_every_exit_code(capsys):
    assert main(["--help"]) == EXIT_OK
    text = capsys.readouterr().out
    for code in EXIT_CODES:
        assert f"\n  {code:<4} " in text, code
