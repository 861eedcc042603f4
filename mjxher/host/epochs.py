"""The host loop of a run or a sweep: a program restored, compiled and trained epoch by
epoch (`train_program`), and the order of what each epoch writes (`run_epochs`).

An epoch's checkpoint is committed before its rows are written, so every row has a
saved state behind it; the save runs in the background while the next epoch
computes. A stop signal finishes the epoch in flight (`mjxher.host.signals`); a diverged
epoch is not saved, and stops the loop where the caller says so.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from mjxher.host.checkpoint import Checkpointer
from mjxher.host.rundir import RunError
from mjxher.host.signals import DEFER, EPOCH, NOW, Stopped, StopSignals, signal_name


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

    # One block for the whole loop: between its inner blocks the mode is EPOCH, never the
    # caller's NOW, where one signal would abandon the epoch in flight.
    with stop.mode(EPOCH):
        try:
            while done < epochs:
                if stop.requested_anywhere():
                    status = stop.status
                    break
                start = time.perf_counter()
                state, metrics = step(state)  # dispatched; computes while the last save ends
                if pending is not None:
                    with stop.mode(DEFER):
                        checkpointer.wait()
                        pending.commit()
                        pending = None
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
        with stop.mode(DEFER):
            if pending is not None:
                checkpointer.wait()
                pending.commit()
    return state, done, status


@dataclasses.dataclass
class Owner:
    """What a program's loop tells the single run or the sweep that owns it."""

    name: str  # what cannot be restored, in an error: the run's folder, or its program
    start_over: str  # what to delete to start over, in that error
    prefix: str  # before the loop's own lines ("" for a run, "program (...): " in a sweep)
    resumed: Callable[[int], None]  # restored at this epoch: keep what it has, say so
    compiling: Callable[[], None]  # before a program compiles
    compiled: Callable[[float], None]  # after, with the seconds it took


def restore_program(
    program,
    checkpointer: Checkpointer,
    stop: StopSignals,
    owner: Owner,
    written: int,
    print_fn: Callable[[str], None] = print,
):
    """A program's initial state, restored from the newest whole checkpoint (at most the
    epoch `written`, the last whose rows are kept). Returns the state and its epoch."""
    with stop.mode(NOW):
        state = program.init()
    done = 0
    with stop.mode(DEFER):  # restoring and rewriting files: a signal waits until they are done
        restored = checkpointer.restore_newest(state, at_most=written)
        if restored is not None:
            if restored.state is None:
                reasons = "; ".join(f"epoch {step}: {why}" for step, why in restored.skipped)
                raise RunError(f"no checkpoint of {owner.name} can be restored ({reasons}); "
                               f"{owner.start_over}")  # fmt: skip
            for step, why in restored.skipped:
                moved = checkpointer.set_aside(step)
                print_fn(f"{owner.prefix}skipped the checkpoint of epoch {step} ({why}); "
                         f"moved it to {moved}")  # fmt: skip
            state, done = restored.state, restored.step
        owner.resumed(done)
    return state, done


def train_program(
    program,
    state,
    done: int,
    epochs: int,
    checkpointer: Checkpointer,
    stop: StopSignals,
    owner: Owner,
    finish: Callable[[int, object, dict, float], Epoch],
    print_fn: Callable[[str], None] = print,
):
    """The host loop of one run or of a sweep's program, from `restore_program`'s state:
    compiled once, then epochs `done + 1` to `epochs` (`run_epochs`). Returns the status."""
    if done >= epochs:
        return "finished"
    with stop.mode(NOW):
        owner.compiling()
        start = time.perf_counter()
        program.compile(state)
        owner.compiled(time.perf_counter() - start)
    _, _, status = run_epochs(program.dispatch, state, done, epochs, checkpointer, stop, finish,
                              print_fn)  # fmt: skip
    return status
