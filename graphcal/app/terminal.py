"""What a command prints: human lines on stdout, notes, warnings and errors on stderr, or one JSON document.

Shared by :mod:`graphcal.cli` and the commands that live beside their jobs in :mod:`graphcal.app`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["Out", "json_default"]


class Out:
    """Where the text goes: human lines on stdout (not with --json), notes and warnings on stderr."""

    def __init__(self, args):
        self.json = bool(getattr(args, "json", False))
        self.quiet = bool(getattr(args, "quiet", False))

    def line(self, text: str = "") -> None:
        if not self.json and not self.quiet:
            print(text, flush=True)

    def result(self, text: str = "") -> None:
        """Lines that are the command's answer: printed even with --quiet (not with --json)."""
        if not self.json:
            print(text, flush=True)

    def note(self, text: str) -> None:
        if not self.quiet and not self.json:
            print(text, file=sys.stderr, flush=True)

    def warn(self, text: str) -> None:
        if not self.json:
            print(f"warning: {text}", file=sys.stderr, flush=True)

    def error(self, text: str) -> None:
        """A diagnostic of severity error (the command goes on; its exit code says so)."""
        if not self.json:
            print(f"error: {text}", file=sys.stderr, flush=True)

    def emit_json(self, document: dict) -> None:
        if self.json:
            print(json.dumps(document, indent=1, allow_nan=False, default=json_default), flush=True)


def json_default(value: Any):
    """JSON for numpy arrays and scalars (their ``tolist``: lists, floats, ints) and paths. numpy is not imported
    here: ``graphcal --help`` and ``--version`` need none of it (a numpy value implies numpy is loaded)."""
    if isinstance(value, Path):
        return str(value)
    to_list = getattr(value, "tolist", None)
    if callable(to_list) and type(value).__module__ == "numpy":
        return to_list()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
