"""Session 9's new-user trial (a robotics engineer's own pipeline), the command line's side: candidate poses given
as tool_H_base are named by ``graphcal plan``, and its output shows the calibration's own sigmas beside the
prediction, with what the prediction leaves out (docs/planning.md, "The model")."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT, main


def _candidates(folder: Path, invert: bool) -> Path:
    """200 views of the moving demo set's plate (graphcal.planning.views.cone_views at its calibration), as
    base_H_tool or inverted, in a JSON file."""
    from graphcal import calibrate
    from graphcal.datasets import load_dataset
    from graphcal.planning.suggest import model_from_result
    from graphcal.planning.views import cone_views

    problem = load_dataset(folder / "moving").problem()
    model, _, _ = model_from_result(problem, calibrate(problem, warn=False))
    poses = cone_views(model, 200, 40.0)
    path = folder / "candidates.json"
    path.write_text(json.dumps((np.linalg.inv(poses) if invert else poses).tolist()))
    return path


def _plan_inverted(f: Path):
    return ["plan", f / "moving", "--next", "3", "--candidates", _candidates(f, invert=True)]


FAULTS = [
    Fault("plan --candidates of tool_H_base poses", _plan_inverted, EXIT_INPUT, "InputError",
          ("look like tool_H_base", "of their inverses do", "invert them")),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)


def _focus(camera_dat: Path, factor: float) -> None:
    text = camera_dat.read_text()
    m = re.search(r"^Focus:foc:\s*([0-9.eE+-]+);", text, flags=re.M)
    assert m, camera_dat
    camera_dat.write_text(text.replace(m.group(0), f"Focus:foc:\t{float(m.group(1)) * factor!r};"))


@pytest.mark.parametrize("factor", [1.0, 1.15])
def test_plan_shows_the_calibrations_sigmas_beside_the_prediction(folder: Path, capsys, factor):
    """The demo set as given (the camera held or barely refined) and with a camera file of another lens (focus x
    1.15: the camera refined, whose uncertainty the prediction leaves out)."""
    _focus(folder / "moving/camera.dat", factor)
    assert main(["plan", str(folder / "moving"), "--next", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    current = doc["current"]
    assert len(current["rotation_deg"]) == 3 and all(v > 0 for v in current["translation_mm"])
    assert main(["plan", str(folder / "moving"), "--next", "2"]) == 0
    out = capsys.readouterr().out
    assert "the calibration of the images so far: rotation" in out and "the prediction holds the camera model" in out
    refined = "intrinsics" in current["left_out_of_prediction"]
    assert refined == ("not the uncertainty of the camera parameters" in out)
    if factor != 1.0:
        assert refined
