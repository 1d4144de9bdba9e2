"""Session 11's new-user trial, what users read: the command line's JSON fields in its own words (images by their
files, options by their flags), options it would otherwise ignore, and the messages' wording (docs/cli.md, "JSON
output")."""

from __future__ import annotations

import json
import re
from pathlib import Path

from _faults import run_cli

#: A diagnostic sentence that names an image by its problem index ("Image 2 does not fit", "images 2, 6 do not").
_INDEXED = re.compile(r"\b[Ii]mages? \d")
#: The Python API's words for options the command line spells as flags.
_PYTHON_WORDS = ("robust='huber'", "drop_outlier_images=True", "refine_intrinsics=True", "model='pixel-noise'")


def _swapped(folder: Path) -> Path:
    """The moving demo set with images/image-2.png and image-5.png swapped (problem images 1 and 4)."""
    images = folder / "moving" / "images"
    (images / "image-2.png").rename(images / "tmp.png")
    (images / "image-5.png").rename(images / "image-2.png")
    (images / "tmp.png").rename(images / "image-5.png")
    return folder / "moving"


def _in_cli_words(sentences: list[str]) -> None:
    assert sentences
    for s in sentences:
        assert not _INDEXED.search(s), s
        assert not any(w in s for w in _PYTHON_WORDS), s
    assert any("images/image-2.png" in s for s in sentences), sentences


def test_calibrate_json_warnings_name_image_files_and_flags(folder: Path, capsys):
    data = _swapped(folder)
    out = folder / "out"
    outcome = run_cli(["calibrate", data, "--out", out], capsys)
    doc = json.loads(outcome.out)
    _in_cli_words(doc["plain_warnings"])
    _in_cli_words(doc["result"]["warnings"])
    saved = json.loads((out / "result.json").read_text())
    _in_cli_words(saved["warnings"])
    # the machine-readable fields keep the problem's indices and the library's words
    records = [d for d in saved["diagnostics"] if d["images"]]
    assert records and all(isinstance(i, int) for d in records for i in d["images"])
    assert any(_INDEXED.search(d["message"]) for d in records)
    assert all(d["text"] for d in saved["diagnostics"])


def test_check_json_problems_name_image_files(folder: Path, capsys):
    data = _swapped(folder)
    outcome = run_cli(["check", data], capsys)
    doc = json.loads(outcome.out)
    _in_cli_words(doc["problems"])
    _in_cli_words(doc["input_pose_warnings"])
    assert any(_INDEXED.search(d["message"]) for d in doc["diagnostics"])
