"""Fixtures of the fault tables: a demo data set made once per session, copied fresh for each row."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import pytest

from graphcal.cli import EXIT_OK, main

_DEMO: dict = {}


def demo_sets() -> Path:
    """`graphcal demo --images 6` once per session: its ``data/moving`` and ``data/stationary`` sets."""
    if "out" not in _DEMO:
        base = Path(tempfile.mkdtemp(prefix="graphcal-faults-demo-"))
        atexit.register(shutil.rmtree, base, True)
        out = base / "demo"
        assert main(["demo", "--out", str(out), "--images", "6", "--quiet"]) == EXIT_OK
        _DEMO["out"] = out
    return _DEMO["out"] / "data"


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A fresh folder for one row, with a copy of the demo's two data sets in ``moving/`` and ``stationary/``."""
    data = demo_sets()
    for setup in ("moving", "stationary"):
        shutil.copytree(data / setup, tmp_path / setup)
    return tmp_path
