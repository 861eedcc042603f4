"""Many runs as one compiled program: a grid of settings × seeds, vmapped and sharded.

The grid (`mjxher.host.grid`) groups runs by their static settings; each group is one
program, and the sweep says so before it starts. Runs are sharded over the local
devices (or over every host's devices after `jax.distributed.initialize`) along a
mesh axis `runs`. Results go to tidy tables (`mjxher.host.sweep_tables`). A sweep survives
what a single run survives (`mjxher.host.run`, docs/FAULTS.md); a run that diverges is
marked in the tables, and the others go on.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from mjxher.core.config import ConfigError
from mjxher.host.checkpoint import Checkpointer
from mjxher.host.divergence import PARAMETERS
from mjxher.host.epochs import Epoch, Owner, restore_program, train_program
from mjxher.host.grid import (
    PROGRAM_KEY,
    SweepConfig,
    expand,
    group_runs,
    parse_grid,
    run_settings,
)
from mjxher.host.programs import SweepProgram
from mjxher.host.provenance import provenance
from mjxher.host.rundir import (
    check_name,
    config_to_json,
    open_directory,
    read_json,
    refuse_changed_settings,
    settings_differences,
    write_json,
)
from mjxher.host.signals import DEFER, StopSignals
from mjxher.host.sweep_tables import read_rows, summarize_setups, write_csv


@dataclasses.dataclass
class SweepRecord:
    """What a sweep writes as its programs train: rows (run × epoch) and timings."""

    out: Path
    print_fn: Callable[[str], None]
    previous: list[dict]  # the rows of a stopped earlier run of this sweep, or none
    stop: StopSignals
    axes: list[str] = dataclasses.field(default_factory=list)  # what names a run in messages
    begin: Callable[[], None] = lambda: None  # writes sweep.json, once a program is restored
    rows: list[dict] = dataclasses.field(default_factory=list)
    timings: list[dict] = dataclasses.field(default_factory=list)
    diverged: set[int] = dataclasses.field(default_factory=set)  # runs, by index
    started: set[int] = dataclasses.field(default_factory=set)  # runs whose program started

    def all_rows(self) -> list[dict]:
        """The rows so far, and the earlier rows of programs not started yet (kept as
        they were until their program restores its checkpoint)."""
        return self.rows + [row for row in self.previous if row["run"] not in self.started]


def _train_program(program, key, indices, checkpointer, record: SweepRecord) -> str:
    """Train one program to the last epoch from its newest whole checkpoint; append its
    rows. Returns its status (finished, interrupted or terminated).

    Its entry in `record.timings` is updated after every epoch, so a stopped sweep keeps
    it."""
    base = program.trainer.config
    print_fn, stop = record.print_fn, record.stop
    settings = [run_settings(run) for run in program.runs]  # once, not every epoch
    own = set(indices)
    previous = [row for row in record.previous if row["run"] in own]
    record.started.update(own)
    timing = {"program": list(key), "runs": len(indices), "compile_s": 0.0, "train_s": 0.0,
              "epochs_trained": 0, "seconds_per_epoch": None}  # fmt: skip

    def resumed(done: int) -> None:
        if not record.timings:  # the first program restored: the sweep's files may change
            record.begin()
        if done:
            kept = [row for row in previous if row["epoch"] <= done]
            record.rows.extend(kept)
            record.diverged.update(row["run"] for row in kept if row.get("diverged"))
            print_fn(f"program {key}: resumed at epoch {done}")
        record.timings.append(timing)

    def compiled(seconds: float) -> None:
        timing["compile_s"] = seconds
        print_fn(f"program {key}: {len(indices)} runs (+{program.padded} padding), "
                 f"compiled in {seconds:.1f} s")  # fmt: skip

    owner = Owner(f"program {key}", f"delete {record.out} to start over", f"program {key}: ",
                  resumed, lambda: None, compiled)  # fmt: skip
    # The last epoch whose rows every run of the program has (a cut table may lack one).
    written = min(max((r["epoch"] for r in previous if r["run"] == i), default=0) for i in own)
    state, done = restore_program(program, checkpointer, stop, owner, written, print_fn)

    def finish(epoch: int, state, metrics, seconds: float) -> Epoch:
        metrics = program.read(metrics)
        finite = program.finite(state)
        timing["train_s"] += seconds
        timing["epochs_trained"] += 1
        timing["seconds_per_epoch"] = timing["train_s"] / timing["epochs_trained"]
        rows = []
        for position, index in enumerate(indices):
            values = {name: float(value[position]) for name, value in metrics.items()}
            bad = [name for name, value in values.items() if not np.isfinite(value)]
            bad += [] if finite[position] else [PARAMETERS]
            if bad and index not in record.diverged:
                record.diverged.add(index)
                described = ", ".join(f"{axis}={settings[position][axis]}" for axis in record.axes)
                print_fn(f"  run {index} ({described}) diverged in epoch "
                         f"{epoch}: {', '.join(bad)} not finite (NaN or Inf); it is marked "
                         "diverged, the other runs go on")  # fmt: skip
            rows.append({"run": index, **settings[position], "epoch": epoch, **values,
                         "epoch_seconds": seconds,
                         "diverged": index in record.diverged})  # fmt: skip
        success = metrics["eval_success_rate"]
        updates = len(indices) * base.cycles * base.updates / seconds
        diverged = sum(index in record.diverged for index in indices)
        line = (f"  epoch {epoch:3d}/{base.epochs}  success mean {success.mean():6.1%} "
                f"min {success.min():6.1%} max {success.max():6.1%}  {seconds:6.1f} s  "
                f"{updates:,.0f} updates/s summed"
                + (f"  ({diverged} diverged)" if diverged else ""))  # fmt: skip

        def commit():
            record.rows.extend(rows)
            if jax.process_index() == 0:
                write_csv(record.out / "results.csv", record.all_rows())
            print_fn(line)

        return Epoch(commit)

    return train_program(program, state, done, base.epochs, checkpointer, stop, owner, finish,
                         print_fn)  # fmt: skip


def _check_stored(out: Path, sweep: SweepConfig, settings: list[dict], programs) -> list[dict]:
    """Rows of an earlier, stopped run of this sweep. Refuses a directory that holds
    another sweep, or this sweep with other settings, or results it cannot resume."""
    stored = read_json(out / "sweep.json")
    if stored is None:
        if (out / "checkpoints").exists():
            raise ConfigError(f"{out} holds checkpoints but no sweep.json; choose another "
                              "--name, or delete that directory to start over")  # fmt: skip
        return []
    swept = tuple(parse_grid(sweep.grid)) + tuple(parse_grid(tuple(stored.get("grid", ()))))
    differences = settings_differences(stored["base"], sweep.base, swept)
    refuse_changed_settings(out, differences, "--name", what="sweep")
    if stored["runs"] != json.loads(json.dumps(settings)):
        raise ConfigError(
            f"{out} holds a different sweep (--grid {' '.join(stored.get('grid', [])) or '-'}, "
            f"--seeds {stored.get('seeds')}: {len(stored['runs'])} runs; this one "
            f"{' '.join(sweep.grid) or '-'}, --seeds {sweep.seeds}: {len(settings)} runs); "
            "choose another --name, or delete that directory to start over"
        )
    rows = read_rows(out / "results.csv") if (out / "results.csv").exists() else []
    before = stored.get("devices")
    for number, (_, program, indices) in enumerate(programs):
        if before and -len(indices) % before != program.padded:
            raise ConfigError(
                f"{out} was checkpointed with its runs padded for {before} devices; resume it "
                f"with --devices {before}"
            )
        own = set(indices)
        steps = Checkpointer(out / "checkpoints" / f"program-{number}").all_steps()
        if not steps and any(row["run"] in own for row in rows):
            raise ConfigError(
                f"{out} holds results and no checkpoint to resume them from (a sweep with "
                "--no-checkpoint, or its checkpoints were deleted); choose another --name, or "
                "delete that directory to start over"
            )
    return rows


def run_sweep(sweep: SweepConfig, print_fn=print) -> dict:
    """Train every run of the sweep; write `results.csv` (run × epoch) and `summary.csv`.

    Returns the directory, rows, summary, timings and status (finished, interrupted or
    terminated). Raises `ConfigError` for what it refuses before training and
    `RunError` for a fault during it, as `mjxher.host.run.train` does."""
    runs = expand(sweep)
    groups = group_runs(runs)
    devices = jax.devices()[: sweep.devices] if sweep.devices else jax.devices()
    if sweep.devices and sweep.devices > len(jax.devices()):
        raise ConfigError(f"--devices {sweep.devices}: only {len(jax.devices())} are available")
    is_main = jax.process_index() == 0
    name = check_name(sweep.name or time.strftime("sweep-%Y%m%d-%H%M%S"), "--name")
    out = Path(sweep.base.out_dir) / name
    limit = sweep.memory_limit_gb * 2**30 if sweep.memory_limit_gb else None
    programs = [(key, SweepProgram([runs[i] for i in idx], devices), idx)
                for key, idx in groups.items()]  # fmt: skip
    plans = [program.check_memory(limit) for _, program, _ in programs]  # before any compile
    lock = open_directory(out, "--name") if is_main else None
    try:
        with StopSignals() as stop:
            return _run_sweep(sweep, runs, programs, plans, devices, out, stop, print_fn)
    finally:
        if lock is not None:
            lock.release()


def _run_sweep(sweep, runs, programs, plans, devices, out, stop, print_fn) -> dict:
    is_main = jax.process_index() == 0
    base = sweep.base
    settings = [run_settings(r) for r in runs]
    previous = _check_stored(out, sweep, settings, programs)
    print_fn(f"sweep of {len(runs)} runs in {len(programs)} compiled program(s) on "
             f"{len(devices)} device(s): " + "; ".join(
                 f"{dict(zip(PROGRAM_KEY, key, strict=False))}"
                 f" × {len(idx)} runs" for key, _, idx in programs))  # fmt: skip

    def begin() -> None:  # not before: a resume refused or unrestorable changes no file
        if is_main:
            write_json(out / "sweep.json", {
                "base": config_to_json(base), "grid": list(sweep.grid), "seeds": sweep.seeds,
                "runs": settings, "devices": len(devices), "memory_plan": plans, **provenance(),
            })  # fmt: skip

    axes = [*parse_grid(sweep.grid), *(["seed"] if sweep.seeds > 1 else [])] or ["seed"]
    record = SweepRecord(out, print_fn, previous, stop, axes, begin=begin)
    status = "finished"
    try:
        for number, (key, program, indices) in enumerate(programs):
            checkpointer = Checkpointer(out / "checkpoints" / f"program-{number}",
                                        base.keep_checkpoints, enabled=base.checkpoint,
                                        configs=program.runs)  # fmt: skip
            try:
                status = _train_program(program, key, indices, checkpointer, record)
            finally:
                with stop.mode(DEFER):  # a signal now cuts no file short
                    checkpointer.close()
            if status != "finished":
                break
    except KeyboardInterrupt:  # stopped while compiling or setting up a program
        status = stop.status
    except BaseException:
        status = "failed"
        raise
    finally:
        with stop.mode(DEFER):
            summary = summarize_setups(record.all_rows())
            if is_main and record.timings:  # else no program was restored: nothing changed
                try:
                    write_csv(out / "summary.csv", summary)
                    write_json(out / "timings.json", record.timings)
                except OSError:
                    if status != "failed":  # else the first failure is the one to report
                        raise
    if status != "finished":
        how = "terminated (SIGTERM)" if status == "terminated" else "interrupted"
        print_fn(f"{how}: the finished epochs are saved in {out}")
    return {"dir": str(out), "rows": record.all_rows(), "summary": summary,
            "timings": record.timings, "status": status,
            "diverged": sorted(record.diverged)}  # fmt: skip
