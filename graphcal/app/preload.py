"""A library the job needs later loaded in a thread while the main thread detects the plate.

``graphcal calibrate`` imports gtsam (about 0.1 s, its largest import) only when it calibrates, after detecting the
plate in every image (about 0.1 s for a small set, mostly inside OpenCV, which releases the GIL). Python's import
of an extension module holds the GIL while the dynamic loader maps and relocates the shared library (gtsam's: 39 MB,
about 35 ms) and while the module initialises (about 50 ms), so an import in a thread would stall the detection
rather than overlap it. The thread therefore first maps the library through ``ctypes`` (whose ``dlopen`` releases
the GIL): that part overlaps the detection on a second core, and the import that follows finds the library loaded.
(docs/architecture.md, "Imports follow the work".)

Only third-party packages that import no graphcal module are preloaded, so that no two threads import the same
graphcal modules in opposite orders. A preload that fails does nothing: the main thread's own import reports the
error where the module is needed.
"""

from __future__ import annotations

import importlib
import sys
import threading
from collections.abc import Sequence

__all__ = ["preload"]


def preload(module: str, extensions: Sequence[str] = ()) -> threading.Thread | None:
    """Start importing ``module`` in a thread; None when it is imported already.

    Parameters
    ----------
    module : str
        The module's dotted name (e.g. ``'gtsam'``).
    extensions : sequence of str
        Its extension modules to map first, outside the GIL (dotted names, e.g. ``'gtsam.gtsam'``).

    Returns
    -------
    threading.Thread or None
        The thread. It is not a daemon: an interpreter that exits meanwhile waits for the import to end rather
        than stop it half way. A main-thread ``import`` of the same module waits for the thread's (import lock).
    """
    if module in sys.modules:
        return None

    def work() -> None:
        for name in extensions:
            _map_shared_library(name)
        try:
            importlib.import_module(module)
        except Exception:  # noqa: BLE001,S110 - the main thread's own import raises it where it is needed
            pass

    thread = threading.Thread(target=work, name=f"graphcal-preload-{module}", daemon=False)
    thread.start()
    return thread


def _map_shared_library(name: str) -> None:
    """The shared library of extension module ``name`` (``package.module``) mapped and relocated by the dynamic
    loader, without importing the package (its ``__init__`` would import the extension itself)."""
    import importlib.machinery
    import importlib.util
    import os

    package, _, leaf = name.rpartition(".")
    try:
        spec = importlib.util.find_spec(package) if package else None
        folders = list(spec.submodule_search_locations or []) if spec is not None else []
        for folder in folders:
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = os.path.join(folder, leaf + suffix)
                if os.path.isfile(path):
                    import ctypes

                    ctypes.CDLL(path, mode=os.RTLD_NOW)  # kept loaded: the import's dlopen finds it
                    return
    except (OSError, ImportError, ValueError, AttributeError):
        return
