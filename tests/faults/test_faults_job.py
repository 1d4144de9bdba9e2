"""Faults on the paths the job's shortcuts changed (issue 17): YAML read by libyaml, a results folder flushed at once.

Each refusal must read as it did before the shortcuts (the pure-Python loader's words, the file named), and a good
run must still write a complete folder.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT, EXIT_OK


def _control_character(f: Path):
    manifest = f / "moving/graphcal.yaml"
    manifest.write_text(manifest.read_text().replace("setup: moving", "setup: moving\u0007"))
    return ["calibrate", f / "moving", "--out", f / "r"]


def _duplicate_key(f: Path):
    manifest = f / "moving/graphcal.yaml"
    manifest.write_text(manifest.read_text() + "setup: stationary\n")
    return ["calibrate", f / "moving", "--out", f / "r"]


def _alias_flood(f: Path):
    manifest = f / "moving/graphcal.yaml"
    lines = "".join(f"extra_{i}: *a\n" for i in range(1001))
    manifest.write_text(manifest.read_text() + "anchor_key: &a [1, 2]\n" + lines)
    return ["calibrate", f / "moving", "--out", f / "r"]


def _good_without_report(f: Path):
    return ["calibrate", f / "moving", "--out", f / "r", "--no-report", "--no-cross-check"]


FAULTS = [
    Fault("a control character in the manifest", _control_character, EXIT_INPUT, "FileFormatError",
          ("graphcal.yaml", "not allowed")),
    Fault("a key given twice in the manifest", _duplicate_key, EXIT_INPUT, "FileFormatError",
          ("graphcal.yaml", "'setup' is given twice")),
    Fault("1001 aliases in the manifest", _alias_flood, EXIT_INPUT, "FileFormatError",
          ("graphcal.yaml", "more than 1000 aliases")),
    Fault("a good data set, no report, no cross-check", _good_without_report, EXIT_OK, None, "tool_H_cam"),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
    if fault.code == EXIT_OK:
        assert (folder / "r" / "result.json").is_file() and (folder / "r" / "cam_H_tool.dat").is_file()


def test_a_flush_that_fails_is_a_write_error_and_leaves_nothing(folder: Path, capsys, monkeypatch):
    """The disk reports the failure only when the folder's files are flushed (delayed allocation on a full disk)."""
    from _faults import run_cli

    from graphcal.io import atomic

    def failing(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", failing)
    outcome = run_cli(["calibrate", folder / "moving", "--out", folder / "r", "--no-report"], capsys)
    assert outcome.code == EXIT_INPUT, outcome.err
    assert outcome.error_record["error_type"] == "OutputWriteError"
    assert "No space left on device" in outcome.err and f"{folder / 'r'}/" in outcome.err
    assert not (folder / "r").exists() and not [p for p in folder.iterdir() if ".partial-" in p.name]
