"""How the ``graphcal`` process ends: its exit work done, then at once, without tearing the interpreter down.

A ``graphcal calibrate`` process has imported numpy, OpenCV and gtsam and holds some 50,000 objects; tearing the
interpreter down (freeing every module and object, then the libraries' C++ destructors) took about 60 ms of its
0.6 s on the ViSP set (bench/job.py; docs/benchmarks.md), for nothing the user sees. The process therefore ends with
``os._exit`` once the exit work that does matter is done, in the order the interpreter would do it: the other
non-daemon threads joined (and the detection's forked child reaped, :mod:`graphcal.datasets.detection_process`),
the ``atexit`` functions run (the ``logging`` handlers' shutdown among them), stdout and stderr flushed. Every file
graphcal writes is closed before (results folders are renamed into place), and the results folder's lock is a
``flock`` that the kernel releases with the descriptor.

Only the command's entry points (``python -m graphcal``, the ``graphcal`` script) end this way;
:func:`graphcal.cli.main` itself returns its exit code (tests and scripts call it in their own process).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
from typing import NoReturn

__all__ = ["end_process"]

EXIT_STDOUT_CLOSED = 141  # as graphcal.cli: 128 + SIGPIPE
EXIT_INTERRUPTED = 130  # as graphcal.cli: 128 + SIGINT


def end_process(code: int) -> NoReturn:
    """End the process with exit code ``code`` (``os._exit``) after its exit work (module notes).

    A stdout that a reader closed meanwhile (``graphcal ... | head``) ends it with 141, as :func:`graphcal.cli.main`
    does when the pipe closes earlier.
    """
    main = threading.main_thread()
    try:
        for thread in threading.enumerate():
            # (a thread that a Ctrl-C stopped inside its start() is listed but not alive: join() would raise)
            if thread is not main and not thread.daemon and thread.is_alive():
                thread.join()
    except KeyboardInterrupt:  # Ctrl-C while the program waits for its threads: it ends as interrupted
        code = EXIT_INTERRUPTED
    children = sys.modules.get("graphcal.datasets.detection_process")
    if children is not None:  # the detection's child, long done: reaped (its CPU time counted in the program's)
        children.reap_children()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except BrokenPipeError:
            code = EXIT_STDOUT_CLOSED if stream is sys.stdout else code
        except (OSError, ValueError):  # a closed or broken stream: nothing more can be said on it
            pass
    os._exit(int(code))
