"""Output folders that appear complete or not at all, and that replace only what graphcal wrote.

A results folder (``graphcal calibrate --out``, ``graphcal demo --out``) is written into a hidden partial folder
``.NAME.partial-PID-XXXXXXXX`` beside it, which becomes ``NAME`` by a rename once every file is written and
flushed to the disk (all at once, just before the rename: :func:`graphcal.io.atomic.flushes_deferred`). The
folder's marker file (``result.json``, the demo's ``demo.json``) records every file written beside it (its
``files`` entry), so a later ``--force`` replaces the folder only when it holds nothing else; a folder written by
an older graphcal, whose marker has no ``files`` entry, counts as graphcal's when every file in it is one graphcal
writes (:data:`KNOWN_FILES`). A run holds the lock beside the folder (:mod:`graphcal.io.locks`) from its check to
its final rename, so a second run into the same folder fails instead of replacing it, and the partial and
moved-aside folders of runs that died (SIGKILL, a power cut) are removed by the next run into that folder. The
final renames are not interrupted by SIGINT, SIGTERM or SIGHUP (the signal waits until they are done).
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import json
import os
import re
import signal
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from graphcal.errors import GraphcalWarning, InputError
from graphcal.io import locks
from graphcal.io.atomic import (
    OutputExistsError,
    OutputWriteError,
    current_umask,
    flush_files,
    flushes_deferred,
    fresh_folder,
    reason,
)

__all__ = ["KNOWN_FILES", "check_results_folder", "results_folder", "written_files"]

_MARKER = "result.json"
_FORMATS = {"result.json": "graphcal-result", "demo.json": "graphcal-demo"}
_POSES = ("cam_H_tool", "base_H_cal", "tool_H_cam", "cam_H_base", "tool_H_cal", "base_H_cam")
_EXPORTS = (  # graphcal.io.exports.EXPORT_FORMATS (not imported: folders are lower down)
    "static_transform_publisher.sh",
    "camera_tf.launch.py",
    "graphcal_handeye.calib",
    "moveit_camera_pose.launch",
    "opencv.yaml",
)
_RESULT_FILES = (
    ("result.json", "report.html", "figures/*.png", "figures/images/*.png")
    + tuple(f"{name}.dat" for name in _POSES)
    + _EXPORTS
)
_DATA_FILES = (
    "graphcal.yaml",
    "camera.dat",
    "caltab.descr",
    "images/image-*.png",
    "robot_poses/base_H_tool-*.dat",
)
# The files graphcal writes, by marker: what a folder of an older graphcal (a marker without 'files') may hold.
KNOWN_FILES = {
    "result.json": _RESULT_FILES,
    "demo.json": ("demo.json", "index.html")
    + tuple(f"{setup}/{p}" for setup in ("moving", "stationary") for p in _RESULT_FILES)
    + tuple(f"data/{setup}/{p}" for setup in ("moving", "stationary") for p in _DATA_FILES),
}
_MAX_MARKER_BYTES = 256 * 2**20  # a result.json of thousands of images is a few MB
_NAME_MAX = 255
_SHOWN = 8  # foreign files named in a message


# ------------------------------------------------------------------------------------------ what a folder holds
def written_files(folder: Path) -> list[str]:
    """Every entry of ``folder`` that is not a folder (files, symbolic links, ...), relative, '/'-separated, sorted.

    A symbolic link is an entry of its own (never followed); a sub-folder that cannot be read is listed with a
    trailing '/' (what it holds is unknown).
    """
    folder = Path(folder)
    found: list[str] = []

    def unreadable(exc: OSError) -> None:
        if exc.filename and Path(exc.filename) != folder and Path(exc.filename).is_relative_to(folder):
            found.append(Path(exc.filename).relative_to(folder).as_posix() + "/")

    for root, dirs, files in os.walk(folder, onerror=unreadable):
        here = Path(root)
        links = [d for d in dirs if (here / d).is_symlink()]
        dirs[:] = [d for d in dirs if d not in links]
        found.extend((here / name).relative_to(folder).as_posix() for name in files + links)
    return sorted(found)


def _matches(rel: str, pattern: str) -> bool:
    """``rel`` matches ``pattern`` part by part ('*' never crosses a '/')."""
    parts, want = rel.split("/"), pattern.split("/")
    return len(parts) == len(want) and all(fnmatch.fnmatchcase(p, w) for p, w in zip(parts, want))


# The last marker parsed: (its bytes, its document). A run checks its results folder four or five times (before
# detecting, before and under the lock, before the final rename); an earlier result's marker is read each time and
# parsed again only when its bytes changed (a result.json of 100 kB takes about 1 ms to parse, 20 us to read).
_MARKER_READ: list = [None, None]


def _read_marker(path: Path) -> Any:
    """The marker's JSON document (shared with the next call that reads the same bytes: read it, do not change it),
    or None when it is not a readable JSON file of sane size."""
    try:
        if not path.is_file() or path.is_symlink() or path.stat().st_size > _MAX_MARKER_BYTES:
            return None
        raw = path.read_bytes()
        if raw != _MARKER_READ[0]:
            _MARKER_READ[:] = None, json.loads(raw)
            _MARKER_READ[0] = raw
        return _MARKER_READ[1]
    except (OSError, ValueError):
        return None


def _ownership(folder: Path, marker: str) -> Callable[[str], bool] | str:
    """Which entries of ``folder`` graphcal wrote, from its marker; or why the marker is not graphcal's."""
    doc = _read_marker(folder / marker)
    wanted = _FORMATS.get(marker)
    if not isinstance(doc, dict) or (wanted is not None and doc.get("format") != wanted):
        kind = f"a {wanted} file" if wanted else "graphcal's"
        return f"its {marker} is not {kind}, so graphcal did not write this folder"
    files = doc.get("files")
    if isinstance(files, list) and all(isinstance(f, str) for f in files):
        own = {marker, *files}
        return lambda rel: rel in own
    known = KNOWN_FILES.get(marker, (marker,))  # an older graphcal's folder: the files graphcal writes
    return lambda rel: any(_matches(rel, p) for p in known)


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:_SHOWN])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _SHOWN else "")


#: Who replaces an earlier folder of each marker (the demo rewrites its own folder without --force).
_REPLACER = {"demo.json": "graphcal demo replaces"}


def _replaceable(target: Path, marker: str) -> Callable[[str], bool]:
    """The ownership test of the results folder ``target``, if ``--force`` may replace it; else OutputExistsError."""
    own = _ownership(target, marker)
    who = _REPLACER.get(marker, "--force replaces")
    if isinstance(own, str):
        raise OutputExistsError(target, f"{who} only a folder graphcal wrote: {own}; choose another --out")
    foreign = [rel for rel in written_files(target) if not own(rel)]
    if foreign:
        raise OutputExistsError(
            target,
            f"{who} only the files graphcal wrote, and this folder also holds {len(foreign)} other "
            f"file(s): {_listing(foreign)}; move them elsewhere, or choose another --out",
        )
    return own


# ------------------------------------------------------------------------------------------ the target path
def _target_path(out: Any, parameter: str) -> Path:
    """The absolute output folder ``out`` names; InputError for paths that cannot be one."""
    try:
        text = os.fspath(out)
    except TypeError:
        raise InputError(parameter, f"must be a folder path, got {type(out).__name__}") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text.strip() or "\0" in text:
        raise InputError(parameter, f"must be a folder path, got {text!r}")
    target = Path(os.path.abspath(text))
    if target.name == "":
        raise InputError(parameter, f"{target} is the root of the file system, not a results folder")
    if target.is_symlink():
        if not target.exists():
            raise InputError(
                parameter,
                f"{target} is a symbolic link to {os.readlink(target)}, which does not exist; remove the link or "
                "make the folder it points to",
            )
        if target.is_dir():  # write where the link points (its parent receives the partial folder)
            target = Path(os.path.realpath(target))
    if len(f".{target.name}.partial-{os.getpid()}-xxxxxxxx".encode()) > _NAME_MAX:
        raise InputError(parameter, f"the folder name {target.name[:40]}... is too long ({len(target.name)} chars)")
    ancestor = target.parent
    while not os.path.lexists(ancestor):
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        what = "a symbolic link to nothing" if ancestor.is_symlink() and not ancestor.exists() else "not a folder"
        raise InputError(parameter, f"{target} cannot be made: {ancestor} is {what}")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        if _read_only(ancestor):  # (os.access says no there too: the system's reason is another)
            raise OutputWriteError(
                parameter, target, f"{ancestor} is not writable (Read-only file system)", errno.EROFS
            )
        raise OutputWriteError(parameter, target, f"{ancestor} is not writable (permission denied)", errno.EACCES)
    return target


def _read_only(folder: Path) -> bool:
    """Whether ``folder`` is on a file system mounted read-only."""
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):  # (no statvfs: Windows)
        return False


def check_results_folder(out: Any, *, force: bool = False, marker: str = _MARKER, parameter: str = "out") -> Path:
    """Check, without writing anything, that :func:`results_folder` may write ``out``; returns its absolute path.

    Parameters
    ----------
    out : str or os.PathLike
    force, marker
        As :func:`results_folder` takes them.
    parameter : str
        The caller's name of ``out`` (the command line's ``--out``), for error messages.

    Raises
    ------
    OutputExistsError
        ``out`` is a file; a non-empty folder without ``marker``; holds an earlier result and ``force`` is False;
        or ``force`` is given and the folder holds files graphcal did not write (they are named); or another run
        holds the lock beside it.
    InputError
        ``out`` cannot be a folder: empty, a dangling symbolic link, under a file, a name too long, or in a
        folder that cannot be written (:class:`graphcal.io.atomic.OutputWriteError`).
    """
    target = _target_path(out, parameter)
    pid = locks.holder(target)
    if pid is not None and pid != str(os.getpid()):  # (this process, under its own lock, checks again)
        raise locks.busy(target, pid)
    if os.path.lexists(target):
        if not target.is_dir():
            raise OutputExistsError(target, "exists and is not a folder; choose another output folder")
        entries = written_files(target)
        if entries and not (target / marker).exists():
            raise OutputExistsError(
                target,
                f"is a folder with other files in it (no {marker}: {_listing(entries)}); choose a new or empty "
                "output folder",
            )
        if (target / marker).exists() and not force:
            raise OutputExistsError(
                target / marker, "an earlier result is there; pass --force to replace it, or --out to write elsewhere"
            )
        if entries:
            _replaceable(target, marker)
    return target


# ------------------------------------------------------------------------------------------ signals, leftovers
_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP until the block is done (renames and clean-ups are not cut in half)."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _leftovers(target: Path, kind: str) -> list[tuple[Path, int | None]]:
    """The partial (``kind='partial'``) or moved-aside (``'old'``) folders of ``target``, with their PIDs."""
    pattern = re.compile(rf"\.{re.escape(target.name)}\.{kind}-(?:(\d+)-)?[a-z0-9_]{{8}}")
    found = []
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            m = pattern.fullmatch(entry.name)
            if m and entry.is_dir(follow_symlinks=False):
                found.append((Path(entry.path), int(m.group(1)) if m.group(1) else None))
    return sorted(found)


def _remove_own(folder: Path, own: Callable[[str], bool], marker: str) -> list[str]:
    """Remove the entries of ``folder`` that graphcal wrote (the marker last), then the emptied folders.

    Returns what is left (entries graphcal did not write); ``folder`` itself is removed when nothing is.
    """
    entries = written_files(folder)
    for rel in sorted(entries, key=lambda r: r == marker):  # the marker, the record, goes last
        if own(rel):
            with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                (folder / rel).unlink()
    for root, _dirs, _files in os.walk(folder, topdown=False):
        with contextlib.suppress(OSError):
            os.rmdir(root)  # only if empty
    return [rel for rel in entries if not own(rel)] if folder.exists() else []


def _clear_leftovers(target: Path, marker: str) -> None:
    """Under the lock: put back an earlier result a killed run had moved aside, remove dead runs' folders.

    Every run into ``target`` holds its lock while its partial folder exists, so once this run has the lock every
    partial and moved-aside folder of ``target`` is a dead run's (SIGKILL, a power cut).
    """
    olds = [path for path, _pid in _leftovers(target, "old")]
    if not os.path.lexists(target):  # killed between moving the earlier result aside and renaming the new one in
        for old in sorted(olds, key=lambda p: p.stat().st_mtime, reverse=True):
            if not isinstance(_ownership(old, marker), str):
                os.rename(old, target)
                olds.remove(old)
                break
    for partial, _pid in _leftovers(target, "partial"):
        _remove_tree(partial)  # only graphcal writes there
    for old in olds:
        own = _ownership(old, marker)
        left = _remove_own(old, (lambda rel: False) if isinstance(own, str) else own, marker)
        if left:
            warnings.warn(
                f"{old} holds files graphcal did not write ({_listing(left)}): left as it is",
                GraphcalWarning,
                stacklevel=3,
            )


def _remove_tree(folder: Path) -> None:
    """``shutil.rmtree(folder, ignore_errors=True)`` (imported here: a run that leaves no partial folder behind
    needs no shutil, whose import loads the bz2 and lzma libraries)."""
    import shutil

    shutil.rmtree(folder, ignore_errors=True)


def _discard_partials(target: Path) -> None:
    """Remove this process's partial folders of ``target``."""
    for partial, pid in _leftovers(target, "partial"):
        if pid == os.getpid():
            _remove_tree(partial)


# ------------------------------------------------------------------------------------------ the folder itself
_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}


def _write_error(
    exc: BaseException, tmp: Path | None, target: Path, parameter: str, existed: bool = True
) -> BaseException:
    """The error to raise for ``exc`` raised while writing ``tmp``: write errors name the file under ``target``
    (``existed``: whether ``target`` was there before, to say it is as it was, or was not made)."""
    done = f"nothing was changed: {target} is as it was" if existed else f"nothing was left: {target} was not made"

    def shown(path: Any) -> str:
        text = str(path or target)
        return text.replace(str(tmp), str(target), 1) if tmp is not None else text

    if isinstance(exc, OutputWriteError):
        return OutputWriteError(parameter, shown(exc.path), f"{exc.reason}; {done}", exc.errno)
    if isinstance(exc, OSError) and exc.errno != errno.EPIPE:
        inside = tmp is not None and str(exc.filename or "").startswith(str(tmp))
        if exc.errno in _NO_ROOM or (inside and exc.errno in (errno.EACCES, errno.EPERM)):
            return OutputWriteError(parameter, shown(exc.filename), f"{reason(exc)}; {done}", exc.errno)
    return exc


def _commit(tmp: Path, target: Path, force: bool, marker: str, parameter: str) -> None:
    """Rename the complete ``tmp`` to ``target``; an earlier ``target`` is moved aside, checked again, removed."""
    if not os.path.lexists(target):
        try:
            os.rename(tmp, target)  # fails on a non-empty folder that appeared meanwhile (nothing is replaced)
        except OSError as exc:
            if exc.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR):
                raise OutputExistsError(target, "appeared while this run was writing; nothing was replaced") from None
            raise
        return
    check_results_folder(target, force=force, marker=marker, parameter=parameter)  # under the lock, just now
    checked = _ownership(target, marker)
    own = (lambda rel: False) if isinstance(checked, str) else checked  # (an empty folder has no marker)
    old = target.parent / f".{target.name}.old-{os.getpid()}-{os.urandom(4).hex()}"
    os.rename(target, old)
    foreign = [rel for rel in written_files(old) if not own(rel)]
    if foreign:  # written in the moment since the check, by something that does not take the lock
        os.rename(old, target)
        raise OutputExistsError(target, f"files appeared while this run was writing: {_listing(foreign)}")
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old, target)
        raise
    _remove_own(old, own, marker)


@contextlib.contextmanager
def results_folder(out: Any, *, force: bool = False, marker: str = _MARKER, parameter: str = "out") -> Iterator[Path]:
    """A folder of results that appears complete or not at all, replacing only what graphcal wrote.

    Yields a fresh partial folder beside ``out`` (mode ``0o777`` less the umask); when the block ends without an
    exception it becomes ``out`` by renames (an earlier ``out`` is moved aside and removed only then), otherwise it
    is deleted and ``out`` is left as it was. The lock beside ``out`` is held throughout.

    Parameters
    ----------
    out : str or os.PathLike
        The results folder. Its parent is created if needed.
    force : bool
        Replace an earlier results folder (one that holds ``marker``), if it holds only files graphcal wrote (the
        marker's ``files`` record, or :data:`KNOWN_FILES` for an older graphcal's folder). Without it an earlier
        result is never replaced. An empty folder is always reused.
    marker : str
        The file that marks a results folder (``result.json``; the demo's folder has ``demo.json``). The block
        writes it, with a ``files`` entry listing every other file it wrote.
    parameter : str
        The caller's name of ``out``, for error messages.

    Raises
    ------
    OutputExistsError
        ``out`` holds an earlier result and ``force`` is False, or it is a file, or a non-empty folder that is not
        a results folder, or it holds files graphcal did not write, or another run is writing it (the lock).
    OutputWriteError
        A file could not be written (read-only location, disk full): nothing is left, ``out`` is as it was.
    """
    target = check_results_folder(out, force=force, marker=marker, parameter=parameter)
    existed = os.path.lexists(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputWriteError(
            parameter, target.parent, f"cannot create the folder: {reason(exc)}", exc.errno
        ) from None
    with locks.output_lock(target, parameter):
        with _signals_held():
            _clear_leftovers(target, marker)
        check_results_folder(target, force=force, marker=marker, parameter=parameter)  # again, under the lock
        tmp = None
        try:
            try:
                made = fresh_folder(target.parent, f".{target.name}.partial-{os.getpid()}-")
            except OSError as exc:
                raise OutputWriteError(parameter, target, reason(exc), exc.errno) from None
            tmp = Path(made)
            os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp makes it private; a results folder is an ordinary one
            with flushes_deferred() as written:
                yield tmp
            flush_files(written, parameter)  # all at once, before the folder appears (graphcal.io.atomic)
            with _signals_held():
                _commit(tmp, target, force, marker, parameter)
        except BaseException as exc:
            with _signals_held():
                _discard_partials(target)
            raised = _write_error(exc, tmp, target, parameter, existed)
            if raised is exc:
                raise
            raise raised from None
