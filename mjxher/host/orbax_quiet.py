"""Orbax's and TensorStore's noise around a failure, held back: the caller says what
failed in one line."""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings
from pathlib import Path


@contextlib.contextmanager
def quiet_orbax(level: int = logging.CRITICAL):
    """Orbax logs every failure (with its traceback) before raising it, and each
    read-only manager's settings as warnings; the caller says what failed in one line,
    so its log is held to `level` here."""
    logger = logging.getLogger("absl")
    previous = logger.level
    logger.setLevel(level)
    try:
        yield
    finally:
        logger.setLevel(previous)


def _closed_loop_report(error: BaseException | None) -> bool:
    return isinstance(error, RuntimeError) and str(error) == "Event loop is closed"


# Set once an orbax call has failed: only then are its abandoned reads' reports dropped.
_FAILED = {"orbax": False}


def _abandoned_read_report(unraisable) -> bool:
    """An orbax coroutine that raised as it was discarded: a read given up on after a
    failed restore (each one prints "Exception ignored in: <coroutine ...>")."""
    code = getattr(unraisable.object, "cr_code", None)
    return _FAILED["orbax"] and code is not None and "orbax" in Path(code.co_filename).parts


def drop_closed_loop_reports() -> None:
    """When an orbax call fails, the I/O it gave up on still ends later: TensorStore's
    callbacks then find orbax's event loop closed, and the coroutines of the reads it
    abandoned raise as they are discarded, each printed with its traceback (as an
    uncaught or an unraisable exception; hundreds for one restore of a sweep). The
    caller says what failed in one line: those reports, and only those, are dropped. It
    replaces the process's exception hooks, so the program's entry point calls it
    (train.py), never the library."""
    if getattr(sys.excepthook, "drops_closed_loop_reports", False):
        return
    excepthook, unraisablehook = sys.excepthook, sys.unraisablehook

    def on_exception(kind, error, traceback):
        if not _closed_loop_report(error):
            excepthook(kind, error, traceback)

    def on_unraisable(unraisable):
        if not (_closed_loop_report(unraisable.exc_value) or _abandoned_read_report(unraisable)):
            unraisablehook(unraisable)

    on_exception.drops_closed_loop_reports = True
    sys.excepthook, sys.unraisablehook = on_exception, on_unraisable


def quiet_after_failure() -> None:
    """After a failed orbax call, asyncio also logs the tasks whose errors orbax never
    read, and warns of coroutines it never awaited: dropped from then on."""
    _FAILED["orbax"] = True
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    warnings.filterwarnings("ignore", r"coroutine .* was never awaited", RuntimeWarning)
