"""The host loop of a run or a sweep: epochs of a compiled program, and the order of
what each one writes.

An epoch's checkpoint is committed before its rows are written, so every row has a
saved state behind it; the save runs in the background while the next epoch
computes. A stop signal finishes the epoch in flight (`mjxher.signals`); a diverged
epoch is not saved, and stops the loop where the caller says so.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from mjxher.checkpoint import Checkpointer
from mjxher.signals import DEFER, EPOCH, Stopped, StopSignals, signal_name


@dataclasses.dataclass
class Epoch:
    """The host's view of one computed epoch: `commit()` writes its rows once its
    checkpoint is saved; `stop` (a status, "diverged") ends the loop without saving it."""

    commit: Callable[[], None] | None
    stop: str | None = None


def run_epochs(
    step: Callable,
    state,
    done: int,
    epochs: int,
    checkpointer: Checkpointer,
    stop: StopSignals,
    finish: Callable[[int, object, dict, float], Epoch],
    print_fn: Callable[[str], None] = print,
):
    """Epochs `done + 1` to `epochs`: `step(state) -> (state, metrics)` dispatches one,
    `finish(epoch, state, metrics, seconds)` reads it on the host. Returns the state,
    the last epoch saved and written, and the status: finished, diverged, interrupted
    (SIGINT) or terminated (SIGTERM)."""
    pending: Epoch | None = None
    status = "finished"

    def announce():
        print_fn(f"{signal_name(stop.signum)}: stopping once epoch {done + 1}, in flight, is "
                 "saved (again to stop now and lose it)")  # fmt: skip

    try:
        while done < epochs:
            if stop.requested_anywhere():
                status = stop.status
                break
            with stop.mode(EPOCH):
                start = time.perf_counter()
                state, metrics = step(state)  # dispatched; computes while the last save ends
            if pending is not None:
                with stop.mode(DEFER):
                    checkpointer.wait()
                    pending.commit()
                    pending = None
            with stop.mode(EPOCH):
                stop.wait(metrics, announce)
            seconds = time.perf_counter() - start
            with stop.mode(DEFER):
                epoch = finish(done + 1, state, metrics, seconds)
                if epoch.stop is not None:
                    status = epoch.stop
                    break
                done += 1
                checkpointer.save(done, state, wait=False)
                pending = epoch
    except Stopped:
        status = stop.status  # a second signal: the epoch in flight is abandoned
    if pending is not None:
        with stop.mode(DEFER):
            checkpointer.wait()
            pending.commit()
    return state, done, status
