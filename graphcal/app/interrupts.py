"""How a command ends early: a signal (Ctrl-C, SIGTERM, SIGHUP) or a reader that closed stdout (``| head``).

SIGTERM and SIGHUP are handled like Ctrl-C: they raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main
thread, so the partial results folder is removed on the way out exactly as for Ctrl-C, and the command exits with
128 + the signal's number, as a shell reports a process the signal ended (130 SIGINT, 129 SIGHUP, 143 SIGTERM).
A closed stdout ends the command quietly with 141 (128 + SIGPIPE), following the Python documentation's recipe
(stdout is pointed at the null device, so that nothing else fails on the way out). A signal that arrives while an
extension module initialises comes out as that module's ImportError: :func:`interruption_behind` finds the
signal behind it, and the command ends as for the signal.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "exit_code", "handle_signals", "interruption_behind", "stdout_closed"]

_RECEIVED: list[int] = []  # the signals handle_signals' handler turned into Interrupted, in order


class Interrupted(KeyboardInterrupt):
    """A signal asked the command to stop (SIGTERM, SIGHUP); handled wherever Ctrl-C is."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.signame = signal.Signals(self.signum).name
        super().__init__(f"{self.signame} received")


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal that ended the command (SIGINT for a plain KeyboardInterrupt)."""
    return 128 + int(getattr(exc, "signum", signal.SIGINT))


def _raise(signum: int, _frame) -> None:
    _RECEIVED.append(int(signum))
    raise Interrupted(signum)


def interruption_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The interruption that caused ``exc``, an exception other than the interruption itself, or None.

    A signal's exception raised while an extension module initialises (numpy's, gtsam's: the first quarter second of
    ``graphcal calibrate``) comes out as that module's ``ImportError`` ("initialization failed", "Importing the
    numpy C-extensions failed"), with the interruption as its cause or context, or lost: a SIGTERM or SIGHUP that
    :func:`handle_signals` turned into :class:`Interrupted` is remembered here, and a Ctrl-C found in the chain.
    """
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return Interrupted(_RECEIVED[-1]) if _RECEIVED else None


@contextlib.contextmanager
def handle_signals() -> Iterator[None]:
    """While the block runs, SIGTERM and SIGHUP raise :class:`Interrupted` (main thread only; put back after).

    A signal that is ignored (``nohup``, ``trap '' TERM``) is left ignored.
    """
    names = ("SIGTERM", "SIGHUP")
    wanted = [getattr(signal, n) for n in names if hasattr(signal, n)]
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _RECEIVED.clear()  # (this command's signals only: tests run several in one process)
    # A signal ignored when graphcal started stays ignored: `nohup graphcal ...` must survive its SIGHUP.
    before = {s: signal.signal(s, _raise) for s in wanted if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def stdout_closed() -> None:
    """After a BrokenPipeError: point stdout at the null device, so that nothing more fails on the way out."""
    with contextlib.suppress(OSError, ValueError, AttributeError):  # (a test's captured stdout has no descriptor)
        fd = sys.stdout.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
