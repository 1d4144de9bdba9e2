"""Settings of the ``graphcal`` program's own process, made before it imports numpy (:func:`graphcal.cli.command`).

- **One BLAS thread.** numpy's OpenBLAS and the one OpenCV bundles each start a worker thread per core when they
  load, and each worker spins on its core for a while after loading and after every BLAS call that used it (about
  0.1 s) before it sleeps. On the 2-core machine of docs/benchmarks.md that spinning took 0.15 s of CPU of a 0.6 s
  ``graphcal calibrate --no-report`` on the ViSP set and competed with the detection for the second core; the
  calibration's matrices on real data sets are small (a few hundred rows: OpenBLAS runs such products in one thread
  anyway). So the process asks OpenBLAS for one thread (``OPENBLAS_NUM_THREADS=1``) unless the user set its thread
  count (``OPENBLAS_NUM_THREADS``, ``GOTO_NUM_THREADS`` or ``OMP_NUM_THREADS``) or numpy is imported already (too
  late: the setting would then only reach child processes). OpenBLAS threads a matrix product by splitting its
  output (the sums stay as they are): the ten real sets' outputs are the same to the byte (docs/benchmarks.md,
  branch s10-cli).
- **The detection in a child process** (:mod:`graphcal.datasets.detection_process`), allowed here only.

Tests and scripts that call :func:`graphcal.cli.main` in their own process keep their settings.
"""

from __future__ import annotations

import os
import sys

__all__ = ["configure_process", "BLAS_THREAD_VARIABLES"]

#: The variables by which OpenBLAS takes its thread count (the first one set wins): a user's choice is kept.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def configure_process() -> None:
    """One OpenBLAS thread unless the user chose a count (or numpy is loaded), and the forked detection allowed."""
    from graphcal.datasets.detection_process import allow

    if "numpy" not in sys.modules and not any(os.environ.get(name) for name in BLAS_THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
    allow()
