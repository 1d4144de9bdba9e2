"""One robot pose 3 deg off on a real set: two independent tests name its image, and the run is untrusted (exit 6).

The input-pose check (pose pairs against the camera's motions) and the error budget's screening (a fit without the
image) each give a warning alone; together they are the 'bad-robot-pose' error. The clean set stays exit 0.
"""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import yaml

from graphcal.app.verdict import EXIT_DIAGNOSED
from graphcal.cli import EXIT_OK, main

SET = "visp_franka_eye_in_hand_2025"


def _rotate_pose_file(path, degrees: float) -> None:
    """Turn a ViSP pose (tx ty tz, theta-u) about its own z axis by ``degrees``."""
    values = [row[0] for row in yaml.safe_load(path.read_text())["data"]]
    rotation, _ = cv2.Rodrigues(np.array(values[3:]))
    a = np.radians(degrees)
    about_z = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    theta_u, _ = cv2.Rodrigues(rotation @ about_z)
    values[3:] = theta_u.ravel().tolist()
    path.write_text("rows: 6\ncols: 1\ndata:\n" + "".join(f"  - [{v!r}]\n" for v in values))


def _run(folder, out, capsys) -> tuple[int, dict]:
    capsys.readouterr()
    code = main(["calibrate", str(folder), "--out", str(out), "--no-report", "--no-cross-check", "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_a_wrong_robot_pose_named_twice_is_untrusted(shared_dir, tmp_path, capsys):
    folder = tmp_path / SET
    shutil.copytree(shared_dir / "data" / SET, folder)
    shutil.copy(f"examples/datasets/{SET}.yaml", folder / "graphcal.yaml")
    code, doc = _run(folder, tmp_path / "clean", capsys)
    assert code == EXIT_OK and not [d for d in doc["diagnostics"] if d["code"] == "bad-robot-pose"]

    _rotate_pose_file(folder / "franka_pose_rPe_5.yaml", 3.0)
    code, doc = _run(folder, tmp_path / "bad", capsys)
    named = [d for d in doc["diagnostics"] if d["code"] == "bad-robot-pose"]
    assert code == EXIT_DIAGNOSED and doc["verdict"]["status"] == "untrusted", doc["verdict"]
    assert len(named) == 1 and named[0]["images"] == [4], named  # franka_image-5.png, the 5th image
    assert "franka_image-5.png" in named[0]["text"]
    # result.json lists the finding too (a tool scanning its diagnostics for errors finds it).
    saved = json.loads((tmp_path / "bad" / "result.json").read_text())
    assert [d["images"] for d in saved["diagnostics"] if d["code"] == "bad-robot-pose"] == [[4]]
    # The pose files of the untrusted result say so in a comment, as its exports do; they still read back.
    from graphcal.io.pose_files import read_halcon_pose_file

    assert "WARNING" not in (tmp_path / "clean" / "cam_H_tool.dat").read_text()
    text = (tmp_path / "bad" / "cam_H_tool.dat").read_text()
    assert "# WARNING: graphcal's verdict on this result is 'untrusted'" in text
    assert len(read_halcon_pose_file(tmp_path / "bad" / "cam_H_tool.dat")) == 7
