"""A report that raises (a bug in a figure) costs neither the result nor its files: the results folder is written
without report.html, result.json and the command's output carry a 'report-failed' warning, the exit code is the
calibration's."""

from __future__ import annotations

import json

from graphcal.cli import EXIT_OK, main


def test_a_failing_report_keeps_the_result(folder, monkeypatch, capsys):
    import graphcal.report

    def broken(*args, **kwargs):
        (args[0] / "report.html").write_text("half a page")  # what a report failing half way leaves
        raise ValueError("cannot convert float NaN to integer")

    monkeypatch.setattr(graphcal.report, "write_report", broken)
    out = folder / "r"
    code = main(["calibrate", str(folder / "moving"), "--out", str(out), "--no-cross-check", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_OK
    assert "The report could not be drawn (ValueError: cannot convert float NaN to integer)" in err
    doc = json.loads((out / "result.json").read_text(encoding="utf-8"))
    failed = [d for d in doc["diagnostics"] if d["code"] == "report-failed"]
    assert len(failed) == 1 and failed[0]["severity"] == "warning"
    assert not (out / "report.html").exists()
    assert "report.html" not in doc["files"] and "cam_H_tool.dat" in doc["files"]
    assert (out / "cam_H_tool.dat").is_file()
