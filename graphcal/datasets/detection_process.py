"""Detection in a forked child process while the parent imports (``graphcal calibrate`` on Linux).

:mod:`graphcal.datasets.background` detects in a second thread while the main thread imports; the two share the
interpreter lock, and the main thread's imports hold it for long stretches (gtsam's module initialisation holds it
for about 50 ms in one call), so the thread, back from an OpenCV call, waits: on the ViSP set the eight images took
0.14-0.19 s in the thread against 0.08 s alone (docs/benchmarks.md, branch s10-cli). A child forked once the
detector is built has its own interpreter and lock: it detects while the parent imports, on the other core.

The child runs the same function on the same bytes (``detect_one(i)``, the observations therefore the same to the
bit) and sends each image's result through a pipe, pickled; the parent builds each observation again through its
constructor (``dataclasses.replace``: its arrays read-only, as a detection in this process makes them). Whatever the
child could not do, the parent does itself, as without the child: an image whose detection raised in the child (the
parent then raises it, or detects it), a result that does not unpickle, and every image after the pipe closed early
(a child that died). The child ends with ``os._exit`` (no ``atexit`` function, no flush of the parent's buffers: it
writes nothing but the pipe), closes every descriptor but the pipe's (the results folder's lock stays the
parent's alone) and stops at the first write that fails (a parent that went away). A block left early kills the
child; the parent reaps it without waiting (a child still ending, which has sent everything, is reaped later by
:func:`reap_children`, or by the kernel with the program: waiting for the kernel to free its memory took 2-3 ms).

Only the ``graphcal`` program's own process forks (:func:`allow`, called by :func:`graphcal.cli.command`; tests and
scripts that call :func:`graphcal.cli.main` or :func:`graphcal.load_dataset` keep the thread), only on Linux, only
when no other thread runs (a fork copies one thread: a lock another thread held would stay locked in the child).
A report's previews are made in the child (:func:`graphcal.io.previews.make_preview`, the same JPEG bytes): the
decoded images are not sent through the pipe. Where the pipe or the fork fails (no descriptor left, a process
limit), the thread detects instead.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["allow", "can_fork", "detection_process", "reap_children"]

_ALLOWED = [False]
_UNREAPED: list[int] = []  # children ended or ending, not yet reaped (reap_children)
_HEADER = 8  # bytes of each record's length, little-endian
_PIPE_SIZE = 1 << 20  # the pipe's buffer: the child rarely waits for the parent's imports (Linux's default max)


def allow() -> None:
    """Let :func:`can_fork` say yes in this process (the ``graphcal`` program's own: :func:`graphcal.cli.command`)."""
    _ALLOWED[0] = True


def can_fork() -> bool:
    """True when the detection may run in a forked child here: allowed (:func:`allow`), Linux, one thread."""
    import threading  # (here: `graphcal --help` allows the child too, and needs no thread)

    return _ALLOWED[0] and sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


@contextlib.contextmanager
def detection_process(count: int, detect_one: Callable[[int], Any]) -> Iterator[Callable[[int], Any]]:
    """Run ``detect_one(i)`` for ``i`` in ``range(count)`` in a forked child while the block runs here.

    Parameters
    ----------
    count : int
        The number of images.
    detect_one : callable(int) -> tuple
        Image ``i``'s ``(observation or None, reason, preview or None)`` (as
        :func:`graphcal.datasets.detection.detect_all` makes it for the child): picklable.

    Yields
    ------
    callable(int) -> tuple
        ``take(i)``, as :func:`graphcal.datasets.background.detection_thread`'s: image ``i``'s result from the
        child, or detected here (``take.redone`` lists those), taken in order ``i = 0, 1, ...``.
    """
    import dataclasses
    import fcntl
    import pickle
    import signal

    try:
        read_fd, write_fd = os.pipe()
    except OSError:  # (no descriptors left): the thread instead
        read_fd = write_fd = -1
    with contextlib.suppress(OSError, AttributeError):  # (a smaller buffer only makes the child wait sooner)
        fcntl.fcntl(write_fd, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
    try:
        pid = os.fork() if read_fd >= 0 else -1
    except OSError:  # (a process limit): the thread instead
        pid = -1
    if pid < 0:
        for fd in (read_fd, write_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        from graphcal.datasets.background import detection_thread

        with detection_thread(count, detect_one) as in_thread:
            yield in_thread
        return
    if pid == 0:  # the child: detect, send, and end without any of the parent's exit work
        try:
            os.close(read_fd)
            os.closerange(3, write_fd)
            os.closerange(write_fd + 1, 1 << 16)
            _send_all(count, detect_one, write_fd, pickle)
        finally:
            os._exit(0)
    os.close(write_fd)
    pipe = os.fdopen(read_fd, "rb")
    taken = [0]
    closed = [False]
    redone: list[int] = []

    def received() -> Any:
        """The child's next result, or None when it sent none (a failed detection, a pipe closed early)."""
        if closed[0]:
            return None
        head = pipe.read(_HEADER)
        body = pipe.read(int.from_bytes(head, "little")) if len(head) == _HEADER else b""
        if not body:
            closed[0] = True
            return None
        try:
            got = pickle.loads(body)
        except Exception:  # noqa: BLE001 - not this image's result: detected here
            return None
        if got is None:
            return None
        obs, reason, img = got
        return (None if obs is None else dataclasses.replace(obs)), reason, img

    def take(i: int) -> Any:
        if i != taken[0]:
            raise ValueError(f"images are taken in order: expected {taken[0]}, got {i}")
        taken[0] += 1
        got = received()
        if got is None:
            redone.append(i)
            return detect_one(i)
        return got

    take.redone = redone  # type: ignore[attr-defined]  # the images detected here (for the tests)
    try:
        yield take
    finally:
        pipe.close()
        if taken[0] < count:  # left early: the child's work is no longer needed
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        _UNREAPED.append(pid)
        reap_children(wait=False)  # (a child that is still ending is not waited for: it has sent everything)


def reap_children(*, wait: bool = True) -> list[int]:
    """Collect the exit status of the children this module forked that have ended (all of them, waiting for those
    still ending, with ``wait``); the pids of those still unreaped. A child left unreaped meanwhile holds nothing
    but its process-table entry (it closed its descriptors); the kernel reaps it with the program."""
    for pid in list(_UNREAPED):
        try:
            done, _ = os.waitpid(pid, 0 if wait else os.WNOHANG)
        except ChildProcessError:  # (reaped elsewhere)
            done = pid
        if done == pid:
            _UNREAPED.remove(pid)
    return list(_UNREAPED)


def _send_all(count: int, detect_one: Callable[[int], Any], fd: int, pickle) -> None:
    """The child's work: each image's result pickled (None where its detection raised), until a write fails or a
    signal stops it."""
    for i in range(count):
        try:
            got = detect_one(i)
            body = pickle.dumps(got, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - whatever failed here, the parent meets it again
            body = pickle.dumps(None)
        except BaseException:  # Ctrl-C, a signal: the parent stops too (and kills this process)
            return
        data = len(body).to_bytes(_HEADER, "little") + body
        try:
            while data:
                data = data[os.write(fd, data) :]
        except OSError:  # the parent went away, or closed the pipe: nothing more to do
            return
