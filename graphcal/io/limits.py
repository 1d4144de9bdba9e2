"""Reading a file with a size limit: every reader of graphcal gets its bytes here.

A file pointed at ``/dev/zero``, a log file given as a pose file or a multi-gigabyte file by mistake must be
refused at once, not read until the memory runs out. :func:`read_limited` refuses a regular file larger than its
kind's limit before reading it (from its size on disk), and reads anything else (a device, a pipe) only up to the
limit. The limits are generous for real data: the largest text file of the ten real sets in ``../shared/data`` is
0.36 MB (a CSV pose stream), the largest image 3.4 MB. docs/datasets.md ("File size limits") lists them.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import FileFormatError, InputError

__all__ = ["SIZE_LIMITS", "read_limited", "read_text_limited", "read_image"]

_MIB = 1024 * 1024

#: The largest file graphcal reads, in bytes, by kind: ``'text'`` (pose files, camera files, plate descriptions,
#: the third-party formats), ``'manifest'`` (graphcal.yaml / .json), ``'result'`` (result.json) and ``'image'``.
SIZE_LIMITS = {"text": 64 * _MIB, "manifest": 16 * _MIB, "result": 256 * _MIB, "image": 512 * _MIB}

_WHAT = {"text": "a data file", "manifest": "a manifest", "result": "a result file", "image": "an image"}


def _megabytes(n: int) -> str:
    return f"{n / _MIB:.0f} MB"


def read_limited(path: Any, kind: str = "text", parameter: str = "path") -> bytes:
    """The bytes of a file, refused when it exceeds the limit of its kind.

    Parameters
    ----------
    path : str or os.PathLike
    kind : {'text', 'manifest', 'result', 'image'}
        Which limit of :data:`SIZE_LIMITS` applies.
    parameter : str
        The parameter named when ``path`` is not a path at all.

    Returns
    -------
    bytes

    Raises
    ------
    FileFormatError
        Naming the file: no such file, a folder, a file that cannot be opened, or one larger than the limit (the
        message gives the size and the limit).
    InputError
        ``path`` is not a path (naming ``parameter``).
    """
    limit = SIZE_LIMITS[kind]
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise InputError(parameter, f"must be a file path, got {type(path).__name__}") from None
    try:
        st = p.stat()
    except FileNotFoundError:
        raise FileFormatError(p, "no such file") from None
    except OSError as exc:
        raise FileFormatError(p, f"cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FileFormatError(p, "is a folder, not a file")
    too_big = f"is larger than {_megabytes(limit)}, the limit for {_WHAT[kind]} (is it the right file?)"
    if stat.S_ISREG(st.st_mode) and st.st_size > limit:
        raise FileFormatError(p, f"holds {_megabytes(st.st_size)}: it {too_big}")
    try:
        data = _read_at_most(p, limit + 1, stat.S_ISREG(st.st_mode))
    except OSError as exc:
        raise FileFormatError(p, f"cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise FileFormatError(p, too_big)
    return data


def _read_at_most(p: Path, count: int, regular: bool) -> bytes:
    """At most ``count`` bytes of a file; a device or a pipe (no size) is read to ``count`` or its end."""
    if regular:
        with open(p, "rb") as fh:
            return fh.read(count)
    # A pipe without a writer would block open() for ever: open without blocking, then read blocking (a pipe whose
    # writer is there delivers its data; one without a writer reads as empty).
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        chunks, got = [], 0
        while got < count:
            chunk = os.read(fd, min(count - got, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_text_limited(path: Any, kind: str = "text", parameter: str = "path") -> tuple[Path, str]:
    """``(path, text)`` of a text file read with :func:`read_limited`: UTF-8, else Latin-1 (every byte decodes).

    HALCON on Windows and older tools write the local code page; Latin-1 keeps every byte as one character, so
    line numbers and numbers stay where they are.
    """
    raw = read_limited(path, kind, parameter)
    p = Path(os.fspath(path))
    try:
        return p, raw.decode("utf-8")
    except UnicodeDecodeError:
        return p, raw.decode("latin-1")


def read_image(path: Any) -> np.ndarray | None:
    """An image file decoded by OpenCV (``IMREAD_UNCHANGED``), read with the image size limit.

    Returns
    -------
    ndarray or None
        None when OpenCV cannot decode the bytes (not an image, or a format it does not read).

    Raises
    ------
    FileFormatError
        A missing or unreadable file, a folder, a file beyond the image limit.
    """
    import cv2

    data = read_limited(path, "image")
    if not data:
        return None
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    return img if img is not None and img.size else None
