"""Session 9's two message leftovers, through the command line: what a manifest user is named for an input mistake.

- One image's corners detected in reversed order (graphcal.corner_order) reached a manifest user as
  ``observations: the corners of image-3.png look reversed ... calibrate's drop_outlier_images does``: a Python
  argument and a Python keyword. The refusal now names the image file (no manifest key orders an image's corners)
  and the option (``--drop-outlier-images``); the result's diagnostic, where the others still calibrate, too.
- The library now names its own users the Python argument (``base_H_tool``, ``base_H_tool[k]``; tests/test_mistakes.py,
  tests/test_array_mistakes.py); a manifest user keeps the manifest key (``robot_poses.files``) in the result's
  diagnostic, as in the refusal (the command says the library's finding in the data set's words).

No data-set file makes a detector list one image's marks in reverse (the demo's HALCON plate and the ViSP
chessboard are detected in their own order), so the reversed rows reverse one image's detected marks where the data
set builds its problem (``Dataset.problem``), what a chessboard detector that started from the other end gives.
Truth: the demo's 6 images (a noise-free robot) and the ViSP 2022 eye-in-hand set, each right as shipped.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_DIAGNOSED, EXIT_INPUT
from graphcal.datasets.dataset import Dataset
from graphcal.io.pose_files import read_halcon_pose_file, write_halcon_pose_file
from graphcal.problem import HandEyeProblem, Observation

_REPO = Path(__file__).resolve().parents[2]
_VISP = _REPO.parent / "shared" / "data" / "visp_tutorial_eye_in_hand_2022"
_VISP_MANIFEST = _REPO / "examples" / "datasets" / "visp_tutorial_eye_in_hand_2022.yaml"


def _reverse_marks(monkeypatch, image: int) -> None:
    """Every data set's problem gets problem image ``image``'s marks paired with the plate points in reverse."""
    built = Dataset.problem

    def problem(self) -> HandEyeProblem:
        p = built(self)
        obs = list(p.observations)
        obs[image] = Observation(obs[image].points_cal, obs[image].pixels[::-1].copy())
        return HandEyeProblem(p.setup, p.camera, obs, p.base_H_tool, image_names=p.image_names)

    monkeypatch.setattr(Dataset, "problem", problem)


def _visp(f: Path):
    if not _VISP.is_dir():
        pytest.skip(f"real data set not found at {_VISP}")
    return ["calibrate", _VISP, "--manifest", _VISP_MANIFEST, "--out", f / "r"]


def _demo(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-cross-check"]


def _demo_pose_turned(f: Path):
    """Image 4's robot pose turned by 5 deg about its x axis: the others still calibrate (start values fit)."""
    path = f / "moving/robot_poses/base_H_tool-4.dat"
    pose = list(read_halcon_pose_file(path))
    pose[3] += 5.0
    write_halcon_pose_file(pose, path, overwrite=True)
    return _demo(f)


# (row, the problem image whose marks are reversed, or None)
ROWS = [
    # ViSP's image-3.png (problem image 2) reversed: no start values fit, the refusal names the file and the option.
    (Fault("reversed corners refused: the image file named", _visp, EXIT_INPUT, "InputMistakeError",
           ("image-3.png: the corners of image-3.png look reversed", "--drop-outlier-images does")), 2),
    # The demo's image-4.png (problem image 3) reversed: calibrated, the result's diagnostic in the same words.
    (Fault("reversed corners calibrated: the diagnostic names the option", _demo, EXIT_DIAGNOSED, None,
           ("the corners of images/image-4.png look reversed", "--drop-outlier-images does")), 3),
    # One bad robot pose that still calibrates: the result's diagnostic keeps the manifest key.
    (Fault("one bad pose calibrated: the diagnostic keeps the manifest key", _demo_pose_turned, EXIT_DIAGNOSED, None,
           ("robot pose of images/image-4.png does not fit", "check that image's pose file")), None),
]  # fmt: skip


@pytest.mark.parametrize("row, reversed_image", ROWS, ids=ids([r for r, _ in ROWS]))
def test_fault(row, reversed_image, folder, capsys, monkeypatch):
    if reversed_image is not None:
        _reverse_marks(monkeypatch, reversed_image)
    outcome = check_fault(row, folder, capsys)
    # What the user reads (stderr, the error record) has no Python words; the JSON diagnostics' "message" keeps the
    # library's by design, beside their "text" in the command's.
    said = outcome.err + json.dumps(outcome.error_record or {})
    assert "observations" not in said and "drop_outlier_images" not in said, said
    if outcome.code == EXIT_DIAGNOSED:  # result.json's record of the finding: the key a manifest user changes
        record = json.loads((folder / "r" / "result.json").read_text())
        found = [d for d in record["diagnostics"] if d["code"] == "input-mistake"]
        assert len(found) == 1, [d["code"] for d in record["diagnostics"]]
        want = "images/image-4.png" if reversed_image is not None else "robot_poses.files"
        assert found[0]["parameters"]["key"] == want, found[0]
