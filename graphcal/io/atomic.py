"""Atomic file writes that never replace a file without being asked: every writer of graphcal uses these.

A file appears complete or not at all (a temporary file in the same folder, flushed, then ``os.replace``), with the
mode an ordinary ``open()`` would give it (``0o666`` less the umask: ``mkstemp`` alone makes it private), and a
write that fails (a read-only folder, a full disk) raises :class:`OutputWriteError` naming the file, leaving
nothing behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from graphcal.errors import InputError

__all__ = [
    "OutputExistsError",
    "OutputWriteError",
    "check_target",
    "current_umask",
    "write_atomic",
    "flushes_deferred",
    "flush_files",
    "fresh_file",
    "fresh_folder",
]

# The files of this thread's open flushes_deferred() block (None outside one).
_deferred = threading.local()
# Flushes at once, at most: concurrent fsyncs share the file system's journal commits.
_FLUSH_THREADS = 8


class OutputExistsError(InputError):
    """Something is in the way of an output and ``force`` was not given (or cannot replace it)."""

    def __init__(self, path: Any, problem: str):
        self.path = str(path)
        super().__init__(str(path), problem)


class OutputWriteError(InputError, OSError):
    """An output could not be written: a read-only location, a full disk, a path that is not a folder.

    Both an :class:`InputError` (the caller's output location is at fault: choose another) and an ``OSError``
    (``errno`` is the system's, where known). ``path`` is the file or folder meant, ``reason`` the system's words.
    """

    def __init__(self, parameter: str, path: Any, reason: str, error_number: int | None = None):
        self.path = str(path)
        self.reason = reason
        super().__init__(parameter, f"cannot write {path}: {reason}")
        self.errno = error_number
        self.filename = self.path

    def __str__(self) -> str:  # the InputError's words, not OSError's "[Errno n] ..."
        return f"{self.parameter}: {self.problem}"


def current_umask() -> int:
    """The process's umask (read from /proc where it can be, without changing it even for a moment)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def reason(exc: OSError) -> str:
    """An OSError in words, without the (possibly temporary) file name: 'No space left on device'."""
    return exc.strerror or str(exc) or type(exc).__name__


def check_target(path: Any, overwrite: bool, parameter: str = "path") -> Path:
    """A writable target path: a file path whose folder exists; an existing file only with ``overwrite``.

    Raises InputError naming ``parameter`` otherwise (an existing file or symbolic link, dangling or not, is
    replaced only with ``overwrite``).
    """
    try:
        target = Path(os.fspath(path))
    except TypeError:
        raise InputError(parameter, f"must be a file path, got {type(path).__name__}") from None
    if not str(target) or "\0" in str(target):
        raise InputError(parameter, f"must be a file path, got {str(target)!r}")
    if target.is_dir():
        raise InputError(parameter, f"{target} is a folder, not a file")
    if not target.absolute().parent.is_dir():
        raise InputError(parameter, f"folder {target.parent} does not exist")
    if os.path.lexists(target) and not overwrite:  # (a dangling symbolic link is something, too)
        raise InputError(parameter, f"{target} exists; pass overwrite=True to replace it")
    return target


def _write_file(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` and flush it to the disk, unless a :func:`flushes_deferred` block flushes it
    later (a test replaces this to fill the disk)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]
    if getattr(_deferred, "files", None) is None:
        os.fsync(fd)


@contextlib.contextmanager
def flushes_deferred() -> Iterator[list[Path]]:
    """A block whose :func:`write_atomic` files (written by this thread) are flushed to the disk later, by
    :func:`flush_files` on the list it yields, instead of one by one.

    A results folder (:func:`graphcal.io.folders.results_folder`) flushes all its files at once before it appears
    under its name: one flush (``fsync``) costs a journal commit, about 3 ms on the benchmark's virtual disk, and
    ten at once cost about as much as one (docs/benchmarks.md, "The job around calibrate()"). A file is as durable
    as before when the folder appears; until then it is in the partial folder, which a crash leaves to be removed.
    """
    outer = getattr(_deferred, "files", None)
    files: list[Path] = []
    _deferred.files = files
    try:
        yield files
    finally:
        _deferred.files = outer


def flush_files(paths: Sequence[Path], parameter: str = "path") -> None:
    """Flush the written files ``paths`` to the disk (``fsync``), several at once.

    Raises
    ------
    OutputWriteError
        A file could not be flushed (a full disk that the write itself did not report, an I/O error), naming it.
    """
    paths = list(dict.fromkeys(paths))  # a file written twice is flushed once
    errors: list[tuple[Path, OSError]] = []

    def flush(part: list[Path]) -> None:
        for path in part:
            try:
                fd = _open_to_flush(path)
                if fd is None:  # removed again inside the block: nothing of it to keep
                    continue
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError as exc:
                errors.append((path, exc))
                return

    count = min(len(paths), _FLUSH_THREADS)
    threads = [threading.Thread(target=flush, args=(paths[i::count],)) for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        path, exc = errors[0]
        raise OutputWriteError(parameter, path, reason(exc), exc.errno)


def _open_to_flush(path: Path) -> int | None:
    """A descriptor of ``path`` to fsync (read-only, else write-only where a umask left the owner no read bit);
    None when the file is gone."""
    try:
        return os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    except PermissionError:
        return os.open(path, os.O_WRONLY)


# A fresh name's random part: 8 hexadecimal characters [0-9a-f] from os.urandom (tempfile's would import random).
_NAME_TRIES = 100


def _fresh(folder: Any, prefix: str, suffix: str, make: Callable[[str], Any]) -> tuple[Any, str]:
    """``(what make returned, path)`` for the first ``folder/prefix + 8 random characters + suffix`` that ``make``
    could create (FileExistsError: another name is tried)."""
    for _ in range(_NAME_TRIES):
        path = os.path.join(os.path.abspath(folder), f"{prefix}{os.urandom(4).hex()}{suffix}")
        try:
            return make(path), path
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name found", os.fspath(folder))


def fresh_file(folder: Any, prefix: str, suffix: str = "") -> tuple[int, str]:
    """``(descriptor, path)`` of a new, empty, private (``0o600``) file in ``folder`` (``tempfile.mkstemp``'s way:
    created exclusively, never through a symbolic link), without importing tempfile and random."""
    flags = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    return _fresh(folder, prefix, suffix, lambda path: os.open(path, flags, 0o600))


def fresh_folder(parent: Any, prefix: str) -> str:
    """The path of a new, empty, private (``0o700``) folder in ``parent`` (``tempfile.mkdtemp``'s way)."""
    return _fresh(parent, prefix, "", lambda path: os.mkdir(path, 0o700))[1]


def write_atomic(path: Any, data: bytes | str, *, overwrite: bool = False, parameter: str = "path") -> Path:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, flushed, then ``os.replace``.

    Parameters
    ----------
    path : str or os.PathLike
    data : bytes or str
        A str is written as UTF-8 with the line ends it has.
    overwrite : bool
        False: an existing file is never replaced (InputError).
    parameter : str
        The caller's name of the path parameter, for error messages.

    Returns
    -------
    pathlib.Path
        The file written, mode ``0o666`` less the umask. A reader sees either the old file or the whole new one,
        never a part.

    Raises
    ------
    OutputWriteError
        The file could not be written (read-only folder, disk full, ...): nothing is left behind and an earlier
        file is as it was.
    """
    target = check_target(path, overwrite, parameter)
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    folder = target.absolute().parent
    try:
        fd, tmp = fresh_file(folder, f".{target.name}.", ".tmp")
    except OSError as exc:
        raise OutputWriteError(parameter, target, reason(exc), exc.errno) from None
    try:
        try:
            os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp makes it 0600: colleagues could not read it
            _write_file(fd, raw)
        finally:
            os.close(fd)
        os.replace(tmp, target)
        pending = getattr(_deferred, "files", None)
        if pending is not None:
            pending.append(target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputWriteError) and exc.errno != errno.EPIPE:
            raise OutputWriteError(parameter, target, reason(exc), exc.errno) from None
        raise
    return target
