"""Result files: JSON round trip, atomic writes, never overwriting an earlier result without force, results folders."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from graphcal import calibrate
from graphcal.errors import FileFormatError, InputError
from graphcal.io import results as rio
from graphcal.io.results import OutputExistsError, read_result, result_document, results_folder, write_result
from graphcal.pose import halcon_pose_to_matrix, invert, quaternion_wxyz_to_rotation
from graphcal.synthetic import make_scene


@pytest.fixture(scope="module")
def calibrated():
    scene = make_scene("stationary", num_images=6, seed=11)
    return scene, calibrate(scene.problem)


def test_json_round_trips_every_number(calibrated, tmp_path):
    scene, result = calibrated
    names = [f"img{i}.png" for i in range(scene.problem.num_images)]
    path = write_result(
        result,
        tmp_path / "result.json",
        image_names=names,
        base_H_tool=scene.problem.base_H_tool,
        dataset={"name": "synthetic"},
        options={"robust": None},
    )
    saved = read_result(path)
    assert saved.setup == "stationary"
    for name, h in result.poses.items():
        np.testing.assert_array_equal(saved.poses[name], h)  # repr floats: exact
        rec = saved.document["poses"][name]
        np.testing.assert_allclose(halcon_pose_to_matrix(rec["halcon_pose"]), h, atol=1e-12)
        r = quaternion_wxyz_to_rotation(rec["quaternion_wxyz"])
        np.testing.assert_allclose(r, h[:3, :3], atol=1e-12)
        np.testing.assert_array_equal(rec["translation"], h[:3, 3])
    np.testing.assert_array_equal(saved.derived["base_H_cam"], invert(result.poses["cam_H_base"]))
    np.testing.assert_array_equal(saved.covariance, result.covariance.parameters)
    np.testing.assert_array_equal(saved.standard_deviations, result.covariance.standard_deviations)
    assert saved.history_pixels == tuple(result.history_pixels)
    assert saved.history_metres == tuple(result.history_metres)
    for k, res in saved.residuals.items():
        np.testing.assert_array_equal(res, result.residuals[k])
    assert [row["name"] for row in saved.images] == names
    np.testing.assert_array_equal(saved.images[2]["base_H_tool"], scene.problem.base_H_tool[2])
    assert saved.document["versions"]["graphcal"] and saved.document["versions"]["gtsam"]
    # Written again from what was read: the same document.
    again = write_result(saved, tmp_path / "again.json")
    assert json.loads(again.read_text()) == json.loads(path.read_text())


def test_never_overwrites_without_force(calibrated, tmp_path):
    _, result = calibrated
    path = write_result(result, tmp_path / "result.json")
    before = path.read_bytes()
    with pytest.raises(OutputExistsError, match="force"):
        write_result(result, path)
    assert path.read_bytes() == before
    write_result(result_document(result, dataset={"name": "second"}), path, force=True)
    assert read_result(path).document["dataset"] == {"name": "second"}


def test_write_is_atomic(calibrated, tmp_path, monkeypatch):
    _, result = calibrated
    path = write_result(result, tmp_path / "result.json")
    before = path.read_bytes()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(rio.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_result(result, path, force=True)
    assert path.read_bytes() == before  # the earlier result is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]  # no temporary file left


def test_nan_is_written_as_null_not_as_invalid_json(calibrated, tmp_path):
    _, result = calibrated
    doc = result_document(result)
    doc["rms_pixels"] = None
    path = write_result(doc, tmp_path / "r.json")
    json.loads(path.read_text())  # strict JSON
    with pytest.raises(InputError, match="strict JSON"):
        rio.write_json_atomic({"x": float("nan")}, tmp_path / "nan.json")


@pytest.mark.parametrize(
    "text, match",
    [
        ("{not json", "not valid JSON"),
        ('{"format": "something-else"}', "not a graphcal result"),
        ('{"format": "graphcal-result", "format_version": 99}', "format_version 99"),
        ('{"format": "graphcal-result", "format_version": 1}', "has no 'setup'"),
    ],
)
def test_bad_result_files_name_the_file(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(FileFormatError, match=match) as info:
        read_result(path)
    assert str(path) in str(info.value)


def test_a_pose_that_is_not_rigid_is_refused(calibrated, tmp_path):
    _, result = calibrated
    doc = result_document(result)
    doc["poses"]["cam_H_base"]["matrix"][0][0] = 2.0
    path = tmp_path / "r.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match="not a rigid transform"):
        read_result(path)


def test_missing_result_file_is_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="nope.json: no such file"):
        read_result(tmp_path / "nope.json")


def test_results_folder_appears_complete_or_not_at_all(tmp_path):
    out = tmp_path / "res"
    with pytest.raises(RuntimeError):
        with results_folder(out) as tmp:
            (tmp / "result.json").write_text("{}")
            raise RuntimeError("crash half-way")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no partial folder left behind
    with results_folder(out) as tmp:
        (tmp / "result.json").write_text("first")
    assert (out / "result.json").read_text() == "first"
    umask = os.umask(0o022)  # (read the process's umask: set it and put it back)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask  # an ordinary folder, not a private temporary one


def _marker(text: str, files=()) -> str:
    """A result.json as graphcal writes it, as far as results_folder looks: the format and the files written."""
    return json.dumps({"format": "graphcal-result", "text": text, "files": list(files)})


def test_results_folder_refuses_an_earlier_result_and_replaces_it_with_force(tmp_path):
    out = tmp_path / "res"
    with results_folder(out) as tmp:
        (tmp / "result.json").write_text(_marker("first", ["old-only.png"]))
        (tmp / "old-only.png").write_text("x")
    with pytest.raises(OutputExistsError, match="--force"):
        with results_folder(out):
            pass
    with pytest.raises(RuntimeError):  # a failed forced run keeps the earlier result
        with results_folder(out, force=True) as tmp:
            (tmp / "result.json").write_text(_marker("second"))
            raise RuntimeError
    assert json.loads((out / "result.json").read_text())["text"] == "first"
    with results_folder(out, force=True) as tmp:
        (tmp / "result.json").write_text(_marker("second"))
    assert json.loads((out / "result.json").read_text())["text"] == "second"
    assert not (out / "old-only.png").exists()  # the folder is replaced, no stale files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # no partial, moved-aside or lock file left


def test_results_folder_never_deletes_foreign_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    for force in (False, True):
        with pytest.raises(OutputExistsError, match="other files"):
            with results_folder(out, force=force):
                pass
    assert (out / "thesis.tex").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    with results_folder(empty) as tmp:  # an empty folder is reused
        (tmp / "result.json").write_text("{}")
    assert (empty / "result.json").exists()
