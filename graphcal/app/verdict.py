"""The verdict of a calibration run: whether its result can be trusted, and the exit code that says so.

A run that produced a result ends in one of three ways (``graphcal calibrate`` exits with the code; ``result.json``
records the verdict):

* ``'calibrated'`` (exit 0): the optimiser converged and no diagnostic has severity ``'error'``;
* ``'not-converged'`` (exit 1): the optimiser did not meet its stop criterion (whatever else was found);
* ``'untrusted'`` (exit 6): calibrated, but diagnostics of severity ``'error'`` were found (an image that does not
  belong to its robot pose, a gross mark, a model that does not fit by far, ...; docs/quality.md lists them): the
  result is written, and should not be trusted until they are fixed.

Every error-severity diagnostic counts, whoever adds it: the verdict reads severities, never codes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from graphcal.diagnostics import Diagnostic

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_DIAGNOSED", "VERDICTS", "Verdict", "run_verdict"]

EXIT_OK = 0
EXIT_FAILED = 1  # the calibration failed or did not converge
EXIT_DIAGNOSED = 6  # calibrated, but diagnostics of severity error

#: What each verdict means, with its exit code.
VERDICTS = {
    "calibrated": (EXIT_OK, "calibrated; no diagnostic of severity error"),
    "not-converged": (EXIT_FAILED, "the optimiser did not converge: the poses may be inaccurate"),
    "untrusted": (
        EXIT_DIAGNOSED,
        "calibrated, but the diagnostics found errors: the result is written and should not be trusted until "
        "they are fixed",
    ),
}


@dataclass(frozen=True)
class Verdict:
    """The verdict of a calibration run.

    Attributes
    ----------
    status : {'calibrated', 'not-converged', 'untrusted'}
    exit_code : int
        The exit code of ``graphcal calibrate`` (0, 1 or 6).
    meaning : str
        The verdict in words.
    errors : tuple of Diagnostic
        The diagnostics of severity ``'error'``, in the run's order.
    """

    status: str
    exit_code: int
    meaning: str
    errors: tuple = ()

    @property
    def trusted(self) -> bool:
        """True for ``'calibrated'``."""
        return self.status == "calibrated"

    def as_dict(self, image_name: Callable[[int], str] | None = None, option_words=None) -> dict:
        """JSON values: status, exit_code, meaning, and each error's record (:meth:`Diagnostic.as_dict`) with its
        ``text`` naming images by ``image_name`` and options by ``option_words`` (:meth:`Diagnostic.format`)."""
        return {
            "status": self.status,
            "exit_code": self.exit_code,
            "meaning": self.meaning,
            "errors": [dict(d.as_dict(), text=d.format(image_name, option_words)) for d in self.errors],
        }


def run_verdict(converged: bool, diagnostics: Iterable[Diagnostic]) -> Verdict:
    """The verdict of a run whose optimiser ``converged`` (or not) and that found ``diagnostics`` (all of them:
    :func:`graphcal.report.summary.run_diagnostics`)."""
    errors = tuple(d for d in diagnostics if d.severity == "error")
    status = "not-converged" if not converged else ("untrusted" if errors else "calibrated")
    code, meaning = VERDICTS[status]
    return Verdict(status, code, meaning, errors)
