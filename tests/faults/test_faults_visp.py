"""Fault classes of the results folder's quicker checks (issue 17, session 9, branch i17-visp).

An earlier result's marker (result.json) is parsed once per process while its bytes stay the same
(graphcal.io.folders), and the partial folders get names from ``os.urandom`` instead of ``tempfile``: a marker
changed in place after a run in the same process, a file added to that folder, and a dead run's partial folder are
met as before.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_EXISTS, EXIT_OK, main


def _calibrated(f: Path) -> Path:
    """A results folder written by calibrate runs in this process, the second replacing the first (the first's
    marker parsed and kept, then the second's written)."""
    for force in ([], ["--force"]):
        assert main(["calibrate", str(f / "moving"), "--out", str(f / "r"), "--no-report", "--quiet", *force]) == 0
    from graphcal.io import folders

    folders._read_marker(f / "r" / "result.json")  # (the marker as written, parsed and kept)
    return f / "r"


def _marker_changed_in_place(f: Path):
    marker = _calibrated(f) / "result.json"
    text = marker.read_text()
    assert '"format": "graphcal-result"' in text
    marker.write_text(text.replace('"format": "graphcal-result"', '"format": "graphcal-resulx"', 1))  # same size
    return ["calibrate", f / "moving", "--out", f / "r", "--force", "--no-report"]


def _file_added_after_the_run(f: Path):
    (_calibrated(f) / "notes.txt").write_text("mine\n")
    return ["calibrate", f / "moving", "--out", f / "r", "--force", "--no-report"]


def _dead_runs_partial_folder(f: Path):
    partial = f / ".r.partial-999999-0a1b2c3d"  # (no process has that PID: a run killed half way)
    partial.mkdir()
    (partial / "result.json").write_text("{}")
    return ["calibrate", f / "moving", "--out", f / "r", "--no-report"]


FAULTS = [
    Fault("marker changed in place after a run", _marker_changed_in_place, EXIT_EXISTS, "OutputExistsError",
          ("is not a graphcal-result file", "did not write this folder")),
    Fault("file added after a run", _file_added_after_the_run, EXIT_EXISTS, "OutputExistsError",
          ("replaces only the files graphcal wrote", "notes.txt")),
    Fault("dead run's partial folder", _dead_runs_partial_folder, EXIT_OK, None, '"result.json"'),
]  # fmt: skip


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault, folder, capsys):
    check_fault(fault, folder, capsys)
    if fault.code == EXIT_OK:  # the dead run's folder is gone, the new result in place
        assert not (folder / ".r.partial-999999-0a1b2c3d").exists()
        assert (folder / "r" / "result.json").is_file()
