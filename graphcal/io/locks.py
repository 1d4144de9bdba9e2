"""The lock beside an output folder: one graphcal run at a time writes ``--out``.

The lock is the file ``.NAME.lock`` in the output folder's parent, locked with ``flock`` (the kernel releases it
when the process ends, however it ends: a killed run leaves no stale lock) and holding the holder's PID (for the
message a second run gets). Where ``fcntl`` does not exist the file is created with ``O_EXCL`` instead, and a
lock file whose PID is no longer running is taken over. The file is removed when the lock is released.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from graphcal.io.atomic import OutputExistsError, OutputWriteError, reason

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["busy", "holder", "lock_path", "output_lock"]


def lock_path(target: Path) -> Path:
    """The lock file of the output folder ``target`` (an absolute path): ``.NAME.lock`` beside it."""
    return target.parent / f".{target.name}.lock"


def _holder(path: Path) -> str:
    """The PID in a lock file, as text ('unknown' when it cannot be read)."""
    try:
        text = path.read_text(encoding="ascii", errors="replace").strip()[:20]
    except OSError:
        return "unknown"
    return text if text.isdigit() else "unknown"


def busy(target: Path, pid: str) -> OutputExistsError:
    """The error a second run into ``target`` gets while process ``pid`` writes it."""
    return OutputExistsError(
        target,
        f"another graphcal run (process {pid}) is writing this output folder now; wait for it to end or choose "
        f"another --out (lock {lock_path(target).name})",
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    except OSError:  # pragma: no cover
        return True
    return True


def _open(path: Path, flags: int, parameter: str, target: Path) -> int:
    try:
        return os.open(path, flags | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except FileExistsError:
        raise
    except OSError as exc:
        raise OutputWriteError(parameter, target.parent, f"cannot create the lock {path.name}: {reason(exc)}") from None


def _flock(path: Path, parameter: str, target: Path) -> int:
    """Open and lock ``path`` (fcntl.flock); the open descriptor. A lock held elsewhere: OutputExistsError."""
    assert fcntl is not None
    while True:
        fd = _open(path, os.O_RDWR | os.O_CREAT, parameter, target)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise busy(target, _holder(path)) from None
        # The holder removes the file before it unlocks: the lock is good only on the file the path still names.
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


def _exclusive(path: Path, parameter: str, target: Path) -> int:  # pragma: no cover - systems without fcntl
    """Create ``path`` with O_EXCL; a lock file of a process that no longer runs is taken over."""
    for _ in range(3):
        try:
            return _open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, parameter, target)
        except FileExistsError:
            pid = _holder(path)
            if pid.isdigit() and _alive(int(pid)):
                raise busy(target, pid) from None
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
    raise busy(target, _holder(path))


def holder(target: Path) -> str | None:
    """The PID (as text) of the run that holds ``target``'s lock now, or None; takes nothing, writes nothing."""
    path = lock_path(target)
    if fcntl is None:  # pragma: no cover - systems without fcntl
        pid = _holder(path) if path.exists() else None
        return pid if pid is not None and pid.isdigit() and _alive(int(pid)) else None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return _holder(path)
    finally:
        os.close(fd)  # (releases the lock if it was taken)
    return None


@contextlib.contextmanager
def output_lock(target: Path, parameter: str = "out") -> Iterator[Path]:
    """Hold the lock of the output folder ``target`` (absolute; its parent exists) while the block runs.

    Raises
    ------
    OutputExistsError
        Another run holds the lock (the message names its PID).
    OutputWriteError
        The lock cannot be created (a read-only parent folder, ...).
    """
    path = lock_path(target)
    fd = _flock(path, parameter, target) if fcntl is not None else _exclusive(path, parameter, target)
    try:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # before unlocking: a run waiting on this file sees that it is gone, and retries
        os.close(fd)
