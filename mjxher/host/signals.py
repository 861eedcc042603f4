"""Ctrl-C (SIGINT) and SIGTERM during training: stop cleanly, keep what is finished.

While a run sets up or compiles, a signal stops it at once (`Stopped` is raised).
While an epoch is in flight, the first signal asks to stop after it: the epoch is
finished, checkpointed and written, then the run ends; a second signal stops at
once and abandons that epoch. While a checkpoint or a table is being written, a
signal only asks to stop, so that no file is left half-written.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Sequence

import jax

NOW, EPOCH, DEFER = "now", "epoch", "defer"
SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Signals that came before a run took them over (train.py records them from its first
# line, while the imports take seconds): the run stops as soon as it starts.
EARLY: list[int] = []
# Python ignores an exception raised inside a garbage-collector callback (JAX has one),
# printing "Exception ignored in ..."; a signal that lands there is delivered again.
_SWALLOWING = ("_xla_gc_callback",)


class Stopped(KeyboardInterrupt):
    """Raised where a stop signal ends the run at once."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_name(signum: int) -> str:
    return "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name


def _inside(frame, names: tuple[str, ...]) -> bool:
    """Whether `frame` or one of its callers is a function called one of `names`."""
    while frame is not None:
        if frame.f_code.co_name in names:
            return True
        frame = frame.f_back
    return False


def record_early(noted: Sequence[int] = ()) -> None:
    """Until a run takes them over, SIGINT and SIGTERM are only noted in `EARLY`: a
    KeyboardInterrupt raised inside an import or a JAX callback would be a traceback, or
    be swallowed. `noted`: the signals an earlier handler noted (train.py's first line),
    moved into `EARLY` once that handler can note no more."""
    for signum in SIGNALS:
        signal.signal(signum, lambda signum, frame: EARLY.append(signum))
    EARLY[:0] = noted  # after both are replaced: one that came meanwhile is in one list


class StopSignals:
    """Within `with`, SIGINT and SIGTERM ask the run to stop (see the module's doc).

    Outside the main thread (where Python cannot take signals) it installs nothing and
    never asks to stop."""

    def __init__(self):
        self.signum: int | None = None  # the first signal received
        self.count = 0
        self._mode = NOW
        self._previous = {}
        self._announced = False
        self._redelivered = False

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            # While the handlers change, a signal is only noted: raised between two
            # `signal.signal` calls, it would leave ours installed after the run.
            self._mode = DEFER
            for signum in SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
            if EARLY or self.requested:  # asked to stop before the run began
                self.__exit__()
                raise Stopped(EARLY[0] if EARLY else self.signum)
            self._mode = NOW
        return self

    def __exit__(self, *exc) -> None:
        self._mode = DEFER  # the run has ended: a signal now changes nothing
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        if self._redelivered:
            self._redelivered = False
        else:
            self.count += 1
        if self.signum is None:
            self.signum = signum
        if self._mode == NOW or (self._mode == EPOCH and self.count > 1):
            if _inside(frame, _SWALLOWING):
                self._redelivered = True
                threading.Timer(0.01, signal.raise_signal, (signum,)).start()
                return
            raise Stopped(signum)

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def status(self) -> str:
        """A stopped run's status: interrupted (SIGINT) or terminated (SIGTERM)."""
        return "terminated" if self.signum == signal.SIGTERM else "interrupted"

    @property
    def exit_code(self) -> int:
        """The shell's convention for a process ended by a signal: 128 + its number."""
        return 128 + (self.signum or signal.SIGINT)

    @contextlib.contextmanager
    def mode(self, mode: str):
        """Signals in this block: stop `NOW`, finish the `EPOCH` in flight, or `DEFER`."""
        previous = self._mode
        try:  # whatever comes, the mode before is restored
            self._mode = mode
            if mode == NOW and self.requested:
                raise Stopped(self.signum)
            yield
        finally:
            self._mode = previous

    def requested_anywhere(self) -> bool:
        """Whether any process of a multi-host run was asked to stop (all must agree)."""
        if jax.process_count() == 1:
            return self.requested
        import numpy as np
        from jax.experimental import multihost_utils

        flags = multihost_utils.process_allgather(np.array(self.requested))
        return bool(np.asarray(flags).any())

    def wait(self, tree, on_request=None, poll_s: float = 0.002) -> None:
        """Wait for the arrays of `tree` to be computed, taking signals meanwhile (a
        blocking wait would hold them until it returns); `on_request()` is called once,
        as soon as a stop is asked for."""
        leaves = [leaf for leaf in jax.tree.leaves(tree) if hasattr(leaf, "is_ready")]
        while not all(leaf.is_ready() for leaf in leaves):
            self._announce(on_request)
            time.sleep(poll_s)
        self._announce(on_request)

    def _announce(self, on_request) -> None:
        if self.requested and not self._announced:
            self._announced = True
            if on_request is not None:
                on_request()
