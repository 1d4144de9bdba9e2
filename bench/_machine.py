"""What every benchmark prints about the machine it ran on (shared by the bench scripts)."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (or what platform knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as /proc/loadavg gives them ('?' elsewhere)."""
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def git_state(root: Path = _REPO) -> str:
    """'graphcal at commit <hash>, clean' or '..., with uncommitted changes in <files>' ('git state unknown' without
    git): which code a benchmark measured."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--", "graphcal"], cwd=root, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return "git state unknown"
    dirty = [line[3:] for line in status.splitlines() if line.strip()]
    return f"graphcal at commit {head}" + (f", with uncommitted changes in {', '.join(dirty)}" if dirty else ", clean")
