"""A signal that arrives while an extension module initialises (graphcal.app.interrupts.interruption_behind).

numpy's and gtsam's initialisation turn the signal's exception into their own ImportError ("initialization failed",
"Importing the numpy C-extensions failed"), the interruption as its cause, its context, or lost. Before, such a
run of `graphcal calibrate` stopped by SIGTERM in its first quarter second ended with exit 5 (an internal error)
in 7 of 16 tries; the command must end as for any SIGTERM: 143, "stopped by SIGTERM".
"""

from __future__ import annotations

import signal

import pytest

from graphcal.app import interrupts
from graphcal.app.interrupts import Interrupted, exit_code, handle_signals, interruption_behind


def _import_error_from(cause: BaseException, how: str) -> ImportError:
    try:
        try:
            raise cause
        except BaseException as exc:
            if how == "cause":
                raise ImportError("initialization failed") from exc
            raise ImportError("initialization failed")  # noqa: B904 - the context, as a C extension leaves it
    except ImportError as err:
        return err


@pytest.mark.parametrize("how", ["cause", "context"])
def test_an_interruption_in_the_chain_is_found(how):
    found = interruption_behind(_import_error_from(KeyboardInterrupt(), how))
    assert isinstance(found, KeyboardInterrupt) and exit_code(found) == 130
    found = interruption_behind(_import_error_from(Interrupted(signal.SIGTERM), how))
    assert isinstance(found, Interrupted) and exit_code(found) == 143


def test_a_lost_interruption_is_the_signal_handled_last():
    with handle_signals():
        assert interruption_behind(ImportError("PyCapsule_Import could not import module")) is None
        with pytest.raises(Interrupted):
            signal.raise_signal(signal.SIGTERM)
        found = interruption_behind(ImportError("PyCapsule_Import could not import module"))
        assert isinstance(found, Interrupted) and found.signame == "SIGTERM" and exit_code(found) == 143
    with handle_signals():  # the next command starts afresh
        assert interruption_behind(ImportError("a real import error")) is None
    assert interrupts._RECEIVED == []


def test_an_error_without_a_signal_is_no_interruption():
    assert interruption_behind(_import_error_from(ValueError("broken"), "cause")) is None
