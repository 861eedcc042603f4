"""The one host loop of a run and of a sweep: programs restored, compiled and trained epoch
by epoch (`train_programs`, `train_program`), and the order of what each epoch writes
(`run_epochs`).

A run is a sweep of one: both hand the loop their programs (`mjxher.host.programs`), and
what differs (which files a run or a sweep writes, what it prints, what a diverged run
does) goes through one small interface, `ProgramRecord` and `FolderRecord`.

An epoch's checkpoint is committed before its rows are written, so every row has a
saved state behind it; the save runs in the background while the next epoch
computes. A stop signal finishes the epoch in flight (`mjxher.host.signals`); a diverged
epoch is not saved, and stops the loop where the record says so.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from mjxher.host.checkpoint import Checkpointer
from mjxher.host.divergence import nonfinite
from mjxher.host.rundir import RunError
from mjxher.host.signals import DEFER, EPOCH, NOW, Stopped, StopSignals, signal_name


@dataclasses.dataclass
class DeferredWrite:
    """What one computed epoch writes once its checkpoint is saved (`write()`), or the
    status (`stop`: "diverged") that ends the loop before it is saved and written."""

    write: Callable[[], None] | None
    stop: str | None = None


def run_epochs(
    step: Callable,
    state,
    done: int,
    epochs: int,
    checkpointer: Checkpointer,
    stop: StopSignals,
    finish: Callable[[int, object, dict, float], DeferredWrite],
    print_fn: Callable[[str], None] = print,
):
    """Epochs `done + 1` to `epochs`: `step(state) -> (state, metrics)` dispatches one,
    `finish(epoch, state, metrics, seconds)` reads it on the host. Returns the state,
    the last epoch saved and written, and the status: finished, diverged, interrupted
    (SIGINT) or terminated (SIGTERM)."""
    pending: DeferredWrite | None = None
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
                        pending.write()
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
                pending.write()
    return state, done, status


@dataclasses.dataclass(frozen=True)
class RunEpoch:
    """One run's metrics of one epoch on the host, and those of its quantities that are
    not finite (metric names, and `parameters`)."""

    values: dict[str, float]
    not_finite: list[str]


class ProgramRecord:
    """What a run, or one program of a sweep, makes of its program's epochs: the rows and
    lines it writes. The loop calls these in order: `written`, `resumed`, `compiling`,
    `compiled`, then `epoch` once per epoch."""

    name: str  # what cannot be restored, in an error: the run's folder, or its program
    start_over: str  # what to delete to start over, in that error
    prefix: str = ""  # before the loop's own lines ("program (...): " in a sweep)

    def written(self) -> int:
        """The last epoch whose rows every run of the program has kept."""
        raise NotImplementedError

    def resumed(self, done: int) -> None:
        """Restored at epoch `done` (0: a new start): keep what it has, say so."""

    def compiling(self) -> None:
        """Before the program compiles."""

    def compiled(self, seconds: float) -> None:
        """After it compiled, with the seconds it took."""

    def epoch(self, epoch: int, runs: list[RunEpoch], seconds: float) -> DeferredWrite:
        """Epoch `epoch` of each run, read on the host: its rows, written once saved."""
        raise NotImplementedError


class FolderRecord:
    """What a run or a sweep writes once its programs have ended, however they ended."""

    def end(self, status: str, error: BaseException | None) -> None:
        """Write the folder's summaries (where a program was restored) and say how it
        ended; raise a failure to write only where `status` is not already failed."""


def restore_program(program, checkpointer: Checkpointer, stop: StopSignals,
                    record: ProgramRecord, print_fn: Callable[[str], None] = print):  # fmt: skip
    """A program's initial state, restored from the newest whole checkpoint (at most the
    epoch `record.written()`, the last whose rows are kept). Returns it and its epoch."""
    with stop.mode(NOW):
        state = program.init()
    done = 0
    with stop.mode(DEFER):  # restoring and rewriting files: a signal waits until they are done
        restored = checkpointer.restore_newest(state, at_most=record.written())
        if restored is not None:
            if restored.state is None:
                reasons = "; ".join(f"epoch {step}: {why}" for step, why in restored.skipped)
                raise RunError(f"no checkpoint of {record.name} can be restored ({reasons}); "
                               f"{record.start_over}")  # fmt: skip
            for step, why in restored.skipped:
                moved = checkpointer.set_aside(step)
                print_fn(f"{record.prefix}skipped the checkpoint of epoch {step} ({why}); "
                         f"moved it to {moved}")  # fmt: skip
            state, done = restored.state, restored.step
        record.resumed(done)
    return state, done


def read_epoch(program, state, metrics) -> list[RunEpoch]:
    """An epoch's metrics on the host, per run, with what of each run is not finite."""
    values, finite = program.read(metrics), program.finite(state)
    runs = []
    for position in range(len(program.runs)):
        run = {name: float(value[position]) for name, value in values.items()}
        runs.append(RunEpoch(run, nonfinite(run, bool(finite[position]))))
    return runs


def train_program(program, checkpointer: Checkpointer, record: ProgramRecord,
                  stop: StopSignals, print_fn: Callable[[str], None] = print) -> str:  # fmt: skip
    """One program restored (`restore_program`), compiled once, then trained to its last
    epoch (`run_epochs`). Returns the status."""
    state, done = restore_program(program, checkpointer, stop, record, print_fn)
    epochs = program.runs[0].epochs
    if done >= epochs:
        return "finished"
    with stop.mode(NOW):
        record.compiling()
        start = time.perf_counter()
        program.compile(state)
        record.compiled(time.perf_counter() - start)

    def finish(epoch: int, state, metrics, seconds: float) -> DeferredWrite:
        return record.epoch(epoch, read_epoch(program, state, metrics), seconds)

    _, _, status = run_epochs(program.dispatch, state, done, epochs, checkpointer, stop, finish,
                              print_fn)  # fmt: skip
    return status


def train_programs(
    programs: list[tuple[object, Checkpointer, ProgramRecord]],
    folder: FolderRecord,
    stop: StopSignals,
    print_fn: Callable[[str], None] = print,
) -> str:
    """The host loop of a run (one program) or a sweep: each program trained in turn
    (`train_program`) until one does not finish; then `folder.end`. A stop while
    setting up or compiling is a status like any other. Returns the status."""
    status, error, closing = "finished", None, []
    try:
        for program, checkpointer, record in programs:
            try:
                status = train_program(program, checkpointer, record, stop, print_fn)
            finally:
                with stop.mode(DEFER):  # no save in flight (the loop waited): a signal waits
                    try:
                        checkpointer.close()
                    except (OSError, RunError) as failure:  # a full disk: told after the run's own
                        closing.append(failure)
            if status != "finished":
                break
    except KeyboardInterrupt:  # stopped while setting up or compiling a program
        status = stop.status
    except BaseException as failure:
        status, error = "failed", failure
        raise
    finally:
        with stop.mode(DEFER):  # the run has ended: a signal now cuts no file short
            folder.end(status, error)
            if closing and status != "failed":
                raise closing[0]
    return status
