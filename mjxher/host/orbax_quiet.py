"""Orbax's and TensorStore's noise around a failure, held back: the caller says what
failed in one line."""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings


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


def drop_closed_loop_reports() -> None:
    """When an orbax call fails, the I/O it gave up on still ends later, and TensorStore's
    callbacks then find orbax's event loop closed and print that with a traceback (as an
    uncaught or an unraisable exception). The caller says what failed in one line: those
    reports, and only those, are dropped. It replaces the process's exception hooks, so
    the program's entry point calls it (train.py), never the library."""
    if getattr(sys.excepthook, "drops_closed_loop_reports", False):
        return
    excepthook, unraisablehook = sys.excepthook, sys.unraisablehook

    def on_exception(kind, error, traceback):
        if not _closed_loop_report(error):
            excepthook(kind, error, traceback)

    def on_unraisable(unraisable):
        if not _closed_loop_report(unraisable.exc_value):
            unraisablehook(unraisable)

    on_exception.drops_closed_loop_reports = True
    sys.excepthook, sys.unraisablehook = on_exception, on_unraisable


def quiet_after_failure() -> None:
    """After a failed orbax call, asyncio also logs the tasks whose errors orbax never
    read, and warns of coroutines it never awaited: dropped from then on."""
    logging.getLogger("asyncio").setLevel(logging.CRITICAL)
    warnings.filterwarnings("ignore", r"coroutine .* was never awaited", RuntimeWarning)
