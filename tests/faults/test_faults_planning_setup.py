"""Fault classes of ``graphcal plan``'s rough setup and workspace: unit mistakes named by key and length, the
no-view case naming its likely cause, and ``--next``'s workspace options (``--box``, ``--setup``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids
from test_faults_planning import _ROUGH  # the moving rough setup of the planning faults, on the demo's files

from graphcal.cli import EXIT_INPUT

_STATIONARY = """graphcal_plan: 1
setup: stationary
camera: {format: halcon_dat, file: stationary/camera.dat}
target: {kind: halcon_caltab, file: stationary/caltab.descr}
base_H_cam: [0.5, 0.0, 1.2, 180, 0, 0, 0]
tool_H_cal: [0.0, 0.0, 0.05, 0, 0, 0, 0]
workspace: {min: [-1, -1, -1], max: [2, 2, 2]}
poses: 3
"""


def _rough(f: Path, old: str = "", new: str = "", text: str = _ROUGH) -> Path:
    if old:
        assert old in text, old
        text = text.replace(old, new)
    (f / "rough.yaml").write_text(text)
    return f / "rough.yaml"


def _hand_eye_in_mm(f: Path):
    return ["plan", _rough(f, "[0.031, -0.018, 0.083,", "[60, -30, -70,")]


def _plate_in_mm(f: Path):
    return ["plan", _rough(f, "[0.55, 0.1, 0.02,", "[550, 100, 20,")]


def _box_in_mm(f: Path):
    return ["plan", _rough(f, "{min: [-1, -1, -1], max: [2, 2, 2]}", "{min: [200, -300, 100], max: [900, 500, 800]}")]


def _stationary_camera_in_mm(f: Path):
    return ["plan", _rough(f, "[0.5, 0.0, 1.2,", "[500, 0, 1200,", _STATIONARY)]


def _stationary_plate_offset_in_mm(f: Path):
    return ["plan", _rough(f, "[0.0, 0.0, 0.05,", "[0, 0, 50,", _STATIONARY)]


def _plate_facing_away(f: Path):
    # The plate's z axis up (rx 0) instead of down (rx 179): its views come from below, the box is above it.
    text = _ROUGH.replace("179.02, 2.3, 330.0", "0, 0, 330.0")
    return [
        "plan",
        _rough(f, "{min: [-1, -1, -1], max: [2, 2, 2]}", "{min: [0, -0.5, 0.1], max: [1.2, 0.7, 1.0]}", text),
    ]


def _box_too_small(f: Path):
    return [
        "plan",
        _rough(f, "{min: [-1, -1, -1], max: [2, 2, 2]}", "{min: [0.5, 0.05, 0.3], max: [0.501, 0.051, 0.301]}"),
    ]


def _box_out_of_reach(f: Path):
    return ["plan", _rough(f, "{min: [-1, -1, -1], max: [2, 2, 2]}", "{min: [5, 5, 5], max: [6, 6, 6]}")]


def _cone_too_narrow(f: Path):
    return ["plan", _rough(f, "{cone_deg: 40}", "{cone_deg: 5, nominal: [0, 0, 0, 0, 0, 0, 0]}")]


def _box_behind_the_camera(f: Path):
    # The camera 1.2 m up looking down (rx 180): the plate's views are below it, the box above it.
    box = "{min: [-1, -1, -1], max: [2, 2, 2]}"
    return ["plan", _rough(f, box, "{min: [0, -0.5, 1.5], max: [1, 0.5, 2.0]}", _STATIONARY)]


def _next(f: Path, *extra):
    return ["plan", f / "moving", "--next", "2", *map(str, extra)]


def _box_inverted(f: Path):
    return _next(f, "--box", 0.9, 0.2, -1, 1, 0, 1)


def _box_option_in_mm(f: Path):
    return _next(f, "--box", 200, 900, -300, 500, 100, 800)


def _box_and_setup(f: Path):
    return _next(f, "--box", 0, 1, -1, 1, 0, 1, "--setup", _rough(f))


def _box_with_rough_setup(f: Path):
    return ["plan", _rough(f), "--box", 0, 1, -1, 1, 0, 1]


def _box_excludes_every_candidate(f: Path):
    return _next(f, "--box", 5, 6, -1, 1, 0, 1)


def _setup_missing(f: Path):
    return _next(f, "--setup", f / "nothere.yaml")


def _setup_other_camera(f: Path):
    return _next(f, "--setup", _rough(f, text=_STATIONARY))


def _setup_is_a_manifest(f: Path):
    return _next(f, "--setup", f / "moving" / "graphcal.yaml")


def _setup_cone_excludes_every_candidate(f: Path):
    return _next(f, "--setup", _rough(f, "{cone_deg: 40}", "{cone_deg: 1, nominal: [0, 0, 0, 0, 0, 0, 0]}"))


FAULTS = [
    Fault("tool_H_cam in mm", _hand_eye_in_mm, EXIT_INPUT, "FileFormatError",
          ("rough.yaml", "tool_H_cam", "tool-to-camera offset is 96.95 m", "at most 2 m", "metres")),
    Fault("base_H_cal in mm", _plate_in_mm, EXIT_INPUT, "FileFormatError",
          ("base_H_cal", "base-to-plate offset is 559.4 m", "at most 20 m")),
    Fault("workspace in mm", _box_in_mm, EXIT_INPUT, "FileFormatError", ("workspace", "reaches 900 m", "metres")),
    Fault("stationary base_H_cam in mm", _stationary_camera_in_mm, EXIT_INPUT, "FileFormatError",
          ("base_H_cam", "base-to-camera offset is 1300 m")),
    Fault("stationary tool_H_cal in mm", _stationary_plate_offset_in_mm, EXIT_INPUT, "FileFormatError",
          ("tool_H_cal", "tool-to-plate offset is 50 m")),
    Fault("plate facing away from the box", _plate_facing_away, EXIT_INPUT, "InputError",
          ("workspace", "on the other side of the plate", "faces away", "base_H_cal's rotation")),
    Fault("stationary box behind the camera", _box_behind_the_camera, EXIT_INPUT, "InputError",
          ("workspace", "on the other side of the camera", "behind the camera", "base_H_cam's rotation")),
    Fault("box too small", _box_too_small, EXIT_INPUT, "InputError", ("workspace", "overlap", "too small")),
    Fault("box out of reach", _box_out_of_reach, EXIT_INPUT, "InputError", ("workspace", "out of reach", "m from")),
    Fault("cone too narrow", _cone_too_narrow, EXIT_INPUT, "InputError", ("orientation", "cone_deg 5")),
    Fault("--box min above max", _box_inverted, EXIT_INPUT, "InputError", ("--box", "must be below max", "x: min 0.9")),
    Fault("--box in mm", _box_option_in_mm, EXIT_INPUT, "InputError", ("--box", "reaches 900 m", "metres")),
    Fault("--box and --setup", _box_and_setup, EXIT_INPUT, "InputError", ("--box", "not both")),
    Fault("--box on a rough setup", _box_with_rough_setup, EXIT_INPUT, "InputError", ("--box", "own workspace")),
    Fault("--box no candidate inside", _box_excludes_every_candidate, EXIT_INPUT, "InputError",
          ("--box", "none of", "flange positions span")),
    Fault("--setup missing", _setup_missing, EXIT_INPUT, "InputError", ("--setup", "nothere.yaml")),
    Fault("--setup of a stationary camera", _setup_other_camera, EXIT_INPUT, "InputError",
          ("--setup", "stationary camera's setup")),
    Fault("--setup is a manifest", _setup_is_a_manifest, EXIT_INPUT, "FileFormatError",
          ("graphcal.yaml", "not a rough setup")),
    Fault("--setup cone keeps no candidate", _setup_cone_excludes_every_candidate, EXIT_INPUT, "InputError",
          ("--setup", "none the tool z axis in the cone")),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_plan_setup_fault(fault, folder, capsys):
    check_fault(fault, folder, capsys)


# A rough setup's keys are checked as a manifest's: a typo is named, not dropped (``pose: 3`` planned 12 poses).
def _rough_typo(key_from: str, key_to: str):
    def build(f: Path):
        return ["plan", _rough(f, key_from, key_to)]

    return build


TYPOS = [
    Fault("rough setup: pose for poses", _rough_typo("poses: 3", "pose: 3"), EXIT_INPUT, "FileFormatError",
          ("pose: is not a key of a rough setup", "poses")),
    Fault("rough setup: orientation.cone", _rough_typo("cone_deg: 40", "cone: 40"), EXIT_INPUT, "FileFormatError",
          ("orientation.cone: is not a key of orientation", "cone_deg")),
    Fault("rough setup: workspace.mn", _rough_typo("min: [", "mn: ["), EXIT_INPUT, "FileFormatError",
          ("workspace.mn: is not a key of workspace",)),
]  # fmt: skip


@pytest.mark.parametrize("fault", TYPOS, ids=ids(TYPOS))
def test_rough_setup_typo(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
