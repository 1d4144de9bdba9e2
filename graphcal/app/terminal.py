"""What a command prints: human lines on stdout, notes, warnings and errors on stderr, or one JSON document.

Shared by :mod:`graphcal.cli` and the commands that live beside their jobs in :mod:`graphcal.app`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

__all__ = [
    "Out",
    "json_default",
    "StreamWriteError",
    "guarded_streams",
    "note_results",
    "results_written",
    "say_stream_failed",
]


class StreamWriteError(OSError):
    """stdout or stderr could not be written (a full disk, ``/dev/full``, an I/O error; not a closed pipe, which
    ends the command quietly). ``stream`` is ``'stdout'`` or ``'stderr'``, ``reason`` the system's words,
    ``results`` the results folder the command had written by then (None: none).

    An OSError, so that the code that lets the disk's errors through (a report that fails on a figure is kept
    going, one that fails on the disk is not) lets this one through too."""

    def __init__(self, stream: str, reason: str):
        super().__init__(None, reason)
        self.stream = stream
        self.reason = reason
        self.results: Path | None = None

    def __str__(self) -> str:
        return f"{self.stream} could not be written ({self.reason})"


class _Guarded:
    """A text stream whose write and flush failures name the stream (:class:`StreamWriteError`)."""

    def __init__(self, stream, name: str):
        self._stream = stream
        self._name = name

    def _guard(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            # (no errno: the results folder's handler would take ENOSPC for a file of its own, graphcal.io.folders)
            raise StreamWriteError(self._name, exc.strerror or str(exc)) from exc

    def write(self, text: str):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


#: The results folder a command has written (for the message when its output then cannot be written).
_RESULTS: list = []


def note_results(folder: Path) -> None:
    """The command has written its results folder ``folder`` (what :class:`StreamWriteError`'s message says)."""
    _RESULTS.append(Path(folder))


def results_written() -> Path | None:
    """The results folder :func:`note_results` recorded during this command, or None."""
    return _RESULTS[-1] if _RESULTS else None


class guarded_streams:
    """``with guarded_streams():`` sys.stdout and sys.stderr raise :class:`StreamWriteError` when they cannot be
    written; the streams and the recorded results folder are restored afterwards."""

    def __enter__(self):
        self._saved = (sys.stdout, sys.stderr)
        _RESULTS.clear()
        if sys.stdout is not None:
            sys.stdout = _Guarded(sys.stdout, "stdout")
        if sys.stderr is not None:
            sys.stderr = _Guarded(sys.stderr, "stderr")
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        sys.stdout, sys.stderr = self._saved
        if isinstance(exc, StreamWriteError):
            exc.results = results_written()
        _RESULTS.clear()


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


def say_stream_failed(exc: StreamWriteError, want_json: bool, code: int) -> None:
    """Say on the other stream (the streams unguarded again) that ``exc.stream`` could not be written, and whether
    the results folder was: a line on stderr, or on stdout (a JSON error record with --json); nothing when that
    stream fails too (the exit code ``code`` says it)."""
    where = f"the results folder {exc.results} is written" if exc.results else "no results folder was written"
    message = f"{exc}: {where}"
    try:
        if exc.stream == "stderr" and want_json:
            record = {"exit_code": code, "error": message, "error_type": type(exc).__name__}
            print(json.dumps(record), file=sys.stdout, flush=True)
        else:
            print(f"graphcal: error: {message}", file=sys.stdout if exc.stream == "stderr" else sys.stderr, flush=True)
    except OSError:
        pass
