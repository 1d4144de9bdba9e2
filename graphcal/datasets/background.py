"""Detection in a second thread while the main thread does other work (``graphcal calibrate``: its imports).

Most of a plate's detection is OpenCV (decoding the image, the corner or blob search, the sub-pixel refinement),
which releases the interpreter lock; most of what ``graphcal calibrate`` does meanwhile (importing gtsam and the
calibration's modules, reading the robot poses) holds it. On two cores the two overlap.

The thread imports nothing: a module imported by two threads at once can be handed half initialised to one of them
(docs/architecture.md, "Imports follow the work"). A finder at the head of ``sys.meta_path`` stops any import the
thread starts (a :class:`BaseException`, which no ``except Exception`` or ``except ImportError`` swallows, and
remembered in case something swallows it anyway); the image is then detected again by the main thread, as is any
image whose detection in the thread raised: whatever the thread could not do is done exactly as without it. An image
the thread did detect gets the same observation (the same function of the same bytes; detection is deterministic).
One image is detected at a time (a detector's OpenCV objects are not shared between threads), and the thread runs
at most :data:`_AHEAD` images ahead of the caller (a decoded image is kept until taken when previews are).
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["detection_thread"]

# The main thread's imports hold the interpreter lock for the switch interval (5 ms) before the thread, back from
# an OpenCV call, gets it; a shorter interval while both run lets the thread start its next call sooner.
_SWITCH_INTERVAL = 0.0005
# At most this many images detected ahead of the caller (their decoded images are kept when previews are).
_AHEAD = 16


class _ImportInThread(BaseException):
    """The detection thread started an import (of a module not yet imported): its image goes to the main thread."""


class _NoImportsIn:
    """A meta-path finder that stops every import of one thread (the others' imports pass on to the next finder)."""

    def __init__(self) -> None:
        self.ident: int | None = None
        self.tried = 0  # imports stopped so far

    def find_spec(self, name, path=None, target=None):
        if threading.get_ident() == self.ident:
            self.tried += 1
            raise _ImportInThread(name)
        return None


_REDO = object()  # a result slot: the main thread detects this image again


@contextlib.contextmanager
def detection_thread(count: int, detect_one: Callable[[int], Any]) -> Iterator[Callable[[int], Any]]:
    """Run ``detect_one(i)`` for ``i`` in ``range(count)`` in a second thread while the block runs here.

    Parameters
    ----------
    count : int
        The number of images.
    detect_one : callable(int) -> object
        Image ``i``'s detection (whatever the caller keeps per image); it should use only modules already imported
        (an import it starts sends the image to the main thread).

    Yields
    ------
    callable(int) -> object
        ``take(i)``: image ``i``'s result, waiting for the thread if needed, or detected here by ``detect_one(i)``
        when the thread could not (an import, or an exception: then raised here as it would be without the
        thread). Taken in order, ``i = 0, 1, ...``; ``take.redone`` lists the images detected here again. When the
        block ends (or raises) the thread is stopped after its current image and joined.
    """
    import numpy.ma  # noqa: F401 - np.median's first call imports it (every detector calls it): here, not there

    results: list = [None] * count
    ready = threading.Semaphore(0)  # images detected and not yet taken
    room = threading.Semaphore(_AHEAD)  # how many more the thread may detect before they are taken
    busy = threading.Lock()  # one detection at a time (a detector's OpenCV objects are not shared across threads)
    stop = threading.Event()
    guard = _NoImportsIn()

    def work() -> None:
        guard.ident = threading.get_ident()
        for i in range(count):
            room.acquire()
            if stop.is_set():
                break
            with busy:
                tried = guard.tried
                try:
                    results[i] = detect_one(i)
                except BaseException:  # noqa: BLE001 - whatever failed here, the main thread meets it again
                    results[i] = _REDO
                if guard.tried != tried:  # an import was stopped (even if something caught it): not its result
                    results[i] = _REDO
            ready.release()

    taken = [0]
    redone: list[int] = []

    def take(i: int) -> Any:
        if i != taken[0]:
            raise ValueError(f"images are taken in order: expected {taken[0]}, got {i}")
        taken[0] += 1
        ready.acquire()
        got, results[i] = results[i], None
        room.release()
        if got is _REDO:
            redone.append(i)
            with busy:
                return detect_one(i)
        return got

    take.redone = redone  # type: ignore[attr-defined]  # the images detected here again (for the tests)

    thread = threading.Thread(target=work, name="graphcal-detect", daemon=True)
    interval = sys.getswitchinterval()
    sys.meta_path.insert(0, guard)
    sys.setswitchinterval(min(interval, _SWITCH_INTERVAL))
    try:
        thread.start()
        yield take
    finally:
        stop.set()
        room.release(_AHEAD)  # a thread waiting for room sees the stop
        if thread.ident is not None:
            thread.join()
        sys.setswitchinterval(interval)
        with contextlib.suppress(ValueError):  # (unless something else took it out meanwhile)
            sys.meta_path.remove(guard)
