"""Progress bars on a terminal for the jobs' stages (:data:`graphcal.app.common.Stages`)."""

from __future__ import annotations

import contextlib
import sys
import time

from graphcal.app.common import Stages

__all__ = ["ProgressBar", "progress_bars"]


class ProgressBar:
    """A one-line progress bar on stderr (only when stderr is a terminal; otherwise silent)."""

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, i: int, n: int, name: str) -> None:
        """Item ``i`` of ``n`` (named ``name``) is done."""
        if not self.enabled or n <= 0:
            return
        done = i + 1
        width = 28
        fill = int(round(width * done / n))
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (n - done)
        name = (name or "")[-30:]
        self.stream.write(
            f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{n} {name:<30} "
            f"{elapsed:4.0f} s, {eta:3.0f} s left"
        )
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """Remove the bar from the terminal."""
        if self.shown:
            self.stream.write("\r" + " " * 110 + "\r")
            self.stream.flush()
            self.shown = False


def progress_bars(enabled: bool, width: int) -> Stages:
    """A bar per stage of a job, labelled with the stage's name padded to ``width``, removed when the stage ends."""

    @contextlib.contextmanager
    def stage(name: str):
        bar = ProgressBar(name.ljust(width), enabled=enabled)
        try:
            yield bar
        finally:
            bar.close()

    return stage
