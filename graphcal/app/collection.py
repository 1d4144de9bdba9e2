"""The cyclic garbage collector paused while the ``graphcal`` process imports its modules and reads its data set.

A ``graphcal calibrate`` process creates some 50,000 lasting objects as it imports numpy, OpenCV, gtsam and its own
modules (classes, functions, dataclasses' generated methods): the collector ran about a hundred times meanwhile,
13-19 ms of the ViSP set's 0.45 s (docs/benchmarks.md, "branch i17-visp"), and could free almost none of them
(a few hundred cycles the imports leave, frozen with the rest: a few kilobytes kept to the process's end). The
command's entry point (:func:`graphcal.cli.command`) pauses it (:func:`pause`); once the job has its modules and
data set (:func:`resume`, before the calibration) the objects made so far are frozen (``gc.freeze``: never scanned
again, as they live to the process's end anyway) and the collector runs as usual on what the computation makes.

Only the command's own process is touched: :func:`graphcal.cli.main`, which tests and scripts call in their own
process, leaves their collector as it is.
"""

from __future__ import annotations

import gc

__all__ = ["pause", "resume"]

_PAUSED = [False]


def pause() -> None:
    """Stop the collector (the command's process only: :func:`graphcal.cli.command`)."""
    if gc.isenabled():
        gc.disable()
        _PAUSED[0] = True


def resume() -> None:
    """Freeze the objects made so far and start the collector again, if :func:`pause` stopped it."""
    if _PAUSED[0]:
        _PAUSED[0] = False
        gc.freeze()
        gc.enable()
