"""Fault rows: a plate whose declared size is off by less than the input check names (0.5-1 %), through the
command line: the calibration's 'plate-scale' diagnostic names the measured scale (graphcal.plate_scale), on
stderr and in result.json; a healthy plate gets none.

The demo's 6 images have a noise-free robot: the input check (graphcal.mistakes) names 1-2 % on the stationary
set before the fit (exit 2, target.file), so these rows use what it leaves: 1 % moving, 0.5 % both ways. On
these sets the refined camera's per-image error keeps the poses' bias within their sigmas: a warning, exit 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids, run_cli

from graphcal.cli import EXIT_OK


def _scaled_descr(path: Path, factor: float) -> None:
    """The HALCON plate description with every length (marks, rim, frame, corner mark) times ``factor``."""
    out = []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts or line.lstrip().startswith("#") or parts[0] in ("r", "c", "z"):
            out.append(line)
            continue
        head = parts[:1] if parts[0] in ("o", "i", "t", "w") else []
        out.append(" ".join(head + [repr(float(x) * factor) for x in parts[len(head) :]]))
    path.write_text("\n".join(out) + "\n")


def _declared(setup: str, factor: float):
    def build(f: Path):
        _scaled_descr(f / setup / "caltab.descr", factor)
        return ["calibrate", f / setup, "--out", f / "r", "--no-report"]

    return build


FAULTS = [
    Fault("plate declared 1 % small, moving", _declared("moving", 0.99), EXIT_OK, None,
          ("measures the plate x 1.01", "square size / the target file", "robot's translation unit/scale")),
    Fault("plate declared 0.5 % small, moving", _declared("moving", 0.995), EXIT_OK, None,
          ("measures the plate x 1.005", "0.5 % larger than declared")),
    Fault("plate declared 0.5 % small, stationary", _declared("stationary", 0.995), EXIT_OK, None,
          ("measures the plate x 1.005", "larger than declared")),
    Fault("plate declared 0.5 % large, moving", _declared("moving", 1.005), EXIT_OK, None,
          ("measures the plate x 0.995", "0.5 % smaller than declared")),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault, folder, capsys):
    check_fault(fault, folder, capsys)
    diagnostics = json.loads((folder / "r" / "result.json").read_text())["diagnostics"]
    (named,) = [d for d in diagnostics if d["code"] == "plate-scale"]
    truth = 1 / (0.99 if "1 %" in fault.name else 0.995 if "small" in fault.name else 1.005)
    # The demo's plate poses are the truth's: the scale within 3 of its sigmas (plus the linearisation's 2 %).
    p = named["parameters"]
    assert abs(p["scale"] - truth) < 3 * p["sigma"] + 0.02 * abs(truth - 1), p


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_healthy_plate_not_named(setup, folder, capsys):
    outcome = run_cli(["calibrate", folder / setup, "--out", folder / "r", "--no-report"], capsys)
    assert outcome.code == EXIT_OK, outcome.err
    diagnostics = json.loads((folder / "r" / "result.json").read_text())["diagnostics"]
    assert not [d for d in diagnostics if d["code"] == "plate-scale"]
