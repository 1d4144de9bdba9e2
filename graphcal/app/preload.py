"""The shared library of an extension module mapped in a thread, while the main thread does other work.

``graphcal calibrate`` imports gtsam (about 0.1 s, its largest import) when it calibrates, after its own modules'
imports and the plate's detection (a ViSP data set's theta-u poses import it as they are read, before the
detection). About 35 ms of that import is the dynamic loader mapping and relocating
gtsam's 39 MB library, which Python's import does while holding the GIL (an import in a thread would stall the
main thread rather than overlap it). ``ctypes`` releases the GIL while it calls ``dlopen``: a thread that maps the
library that way overlaps the main thread's work on a second core, and the main thread's import later finds the
library loaded (the dynamic loader counts the references: the same library, mapped once).

Only the library is loaded in the thread, no module is imported there: a module that two threads import at once
can be handed half initialised to one of them (docs/architecture.md, "Imports follow the work"). A library that
cannot be found or loaded is left alone: the main thread's import reports the error where the module is needed.
"""

from __future__ import annotations

# Every module the thread uses is imported here, by the main thread: the thread itself imports nothing (two threads
# importing at once can leave a module half-initialised, docs/architecture.md).
import ctypes
import importlib.machinery
import importlib.util
import os
import sys
import threading

__all__ = ["map_extension_libraries"]

_MAPPED: list = []  # the ctypes handles (never closed: the import uses the same mapping)


def map_extension_libraries(*modules: str) -> threading.Thread:
    """Start mapping the shared libraries of the extension modules ``modules`` (dotted names such as
    ``'gtsam.gtsam'``: ``gtsam/gtsam.cpython-311-x86_64-linux-gnu.so``) in a thread, without importing them or
    their packages.

    Returns
    -------
    threading.Thread
        The thread; not a daemon (an interpreter that exits meanwhile waits the few milliseconds until the
        loader is done rather than stop it half way).
    """
    # The files are found here, by this thread: the other one only calls dlopen (which releases the interpreter lock),
    # so that neither waits for the other's Python code (the lock changes hands every 5 ms when both want it).
    paths = [path for path in map(_library, modules) if path is not None]
    thread = threading.Thread(target=_map_all, args=(paths,), name="graphcal-map-libraries", daemon=False)
    thread.start()
    return thread


def _map_all(paths: list[str]) -> None:
    for path in paths:
        try:
            _MAPPED.append(ctypes.CDLL(path, mode=os.RTLD_NOW))
        except OSError:  # a library not mapped here is the main thread's import to report
            pass


def _library(name: str) -> str | None:
    """The shared library of extension module ``name`` (``package.module``, a top-level package), None when it is
    imported already or not found."""
    package, _, leaf = name.rpartition(".")
    if name in sys.modules or not package or "." in package:
        return None
    try:  # where the import will find the package: its finders run, its __init__ does not
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    for folder in (spec.submodule_search_locations or []) if spec is not None else []:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = os.path.join(folder, leaf + suffix)
            if os.path.isfile(path):
                return path
    return None
