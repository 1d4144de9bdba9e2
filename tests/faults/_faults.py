"""The harness of the fault tables (issue 14): each fault class is one row, run through the command line.

A row builds its inputs in a fresh folder and returns the command line; the harness runs ``graphcal.cli.main`` in
the test's process with ``--json`` and asserts the exit code, the kind of error (``error_type`` of the JSON error
record, the exception's class name; ``None`` when the command succeeds or reports without raising) and a key
phrase of the message (case-insensitive; stderr and stdout both searched). Each table file is
``tests/faults/test_faults_<area>.py`` and parametrises over its rows with :func:`ids`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from graphcal.cli import main

__all__ = ["Fault", "Outcome", "run_cli", "check_fault", "ids"]


@dataclass(frozen=True)
class Fault:
    """One class of bad input or fault.

    name : a short description, the test id.
    build : ``build(folder) -> argv`` makes the inputs inside ``folder`` (a fresh, empty folder) and returns the
        command line after ``graphcal`` (``--json`` is appended by the harness).
    code : the expected exit code (``graphcal.cli.EXIT_*``).
    error : the expected ``error_type`` (``'InputError'``, ``'FileFormatError'``, ...), or ``None`` when no error
        record is expected (success, or a command that reports findings with its own exit code).
    phrase : text the message must contain (case-insensitive); several phrases for several facts.
    """

    name: str
    build: Callable[[Path], Sequence[str]]
    code: int
    error: str | None
    phrase: str | tuple[str, ...]


@dataclass(frozen=True)
class Outcome:
    code: int
    out: str
    err: str
    error_record: dict | None  # the JSON error record on stdout, if any


def run_cli(argv: Sequence[str], capsys) -> Outcome:
    """``graphcal ARGV --json`` in this process -> the exit code, stdout, stderr and the JSON error record."""
    argv = [str(a) for a in argv]
    if "--json" not in argv:
        argv.append("--json")
    code = main(argv)
    captured = capsys.readouterr()
    record = None
    for line in reversed(captured.out.splitlines()):
        line = line.strip()
        if line.startswith("{") and '"error"' in line:
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            break
    return Outcome(code, captured.out, captured.err, record)


def check_fault(fault: Fault, folder: Path, capsys) -> Outcome:
    """Run one row and assert what it promises; returns the outcome for further checks."""
    outcome = run_cli(fault.build(folder), capsys)
    text = outcome.err + "\n" + outcome.out
    assert outcome.code == fault.code, f"{fault.name}: exit code {outcome.code}, expected {fault.code}\n{text}"
    assert "Traceback" not in outcome.err, f"{fault.name}: a traceback\n{outcome.err}"
    got = outcome.error_record.get("error_type") if outcome.error_record else None
    assert got == fault.error, f"{fault.name}: error_type {got!r}, expected {fault.error!r}\n{text}"
    phrases = (fault.phrase,) if isinstance(fault.phrase, str) else fault.phrase
    for phrase in phrases:
        assert phrase.lower() in text.lower(), f"{fault.name}: {phrase!r} not in the output\n{text}"
    return outcome


def ids(faults: Sequence[Fault]) -> list[str]:
    return [f.name for f in faults]
