"""Many runs as one compiled program: a grid of settings × seeds, vmapped and sharded.

The grid (`mjxher.host.grid`) groups runs by their static settings; each group is one
program, and the sweep says so before it starts. Runs are sharded over the local
devices (or over every host's devices after `jax.distributed.initialize`) along a
mesh axis `runs`. The programs train through the host loop a single run uses
(`mjxher.host.epochs`); results go to tidy tables (`mjxher.host.tables`). A sweep
survives what a single run survives (docs/FAULTS.md); a run that diverges is marked in
the tables, and the others go on.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import jax

from mjxher.core.config import ConfigError
from mjxher.host.checkpoint import Checkpointer
from mjxher.host.epochs import DeferredWrite, FolderRecord, ProgramRecord, RunEpoch, train_programs
from mjxher.host.grid import (
    PROGRAM_LABEL,
    SweepConfig,
    expand,
    group_runs,
    parse_grid,
    program_entries,
    run_settings,
)
from mjxher.host.options import options_to_json
from mjxher.host.programs import Program
from mjxher.host.provenance import provenance
from mjxher.host.resume import SWEEP, ProgramOnDisk, check_resume
from mjxher.host.rundir import check_name, config_to_json, open_directory, write_json
from mjxher.host.signals import StopSignals
from mjxher.host.tables import summarize_setups, write_table


@dataclasses.dataclass
class SweepRecord(FolderRecord):
    """What a sweep writes as its programs train: rows (run × epoch) in results.csv,
    timings, and at the end summary.csv and timings.json."""

    out: Path
    print_fn: Callable[[str], None]
    previous: list[dict]  # the rows of a stopped earlier run of this sweep, or none
    axes: list[str] = dataclasses.field(default_factory=list)  # what names a run in messages
    begin: Callable[[], None] = lambda: None  # writes sweep.json, once a program is restored
    rows: list[dict] = dataclasses.field(default_factory=list)
    timings: list[dict] = dataclasses.field(default_factory=list)
    diverged: set[int] = dataclasses.field(default_factory=set)  # runs, by index
    started: set[int] = dataclasses.field(default_factory=set)  # runs whose program started
    summary: list[dict] = dataclasses.field(default_factory=list)

    def all_rows(self) -> list[dict]:
        """The rows so far, and the earlier rows of programs not started yet (kept as
        they were until their program restores its checkpoint)."""
        return self.rows + [row for row in self.previous if row["run"] not in self.started]

    def end(self, status: str, error: BaseException | None) -> None:
        self.summary = summarize_setups(self.all_rows())
        if jax.process_index() == 0 and self.timings:  # else no program restored: no change
            try:
                write_table(self.out / "summary.csv", self.summary)
                write_json(self.out / "timings.json", self.timings)
            except OSError:
                if status != "failed":  # else the first failure is the one to report
                    raise
        if status not in ("finished", "failed"):
            how = "terminated (SIGTERM)" if status == "terminated" else "interrupted"
            self.print_fn(f"{how}: the finished epochs are saved in {self.out}")


class SweepProgramRecord(ProgramRecord):
    """What one program of a sweep writes: its runs' rows into the sweep's results.csv,
    a line per epoch, its timing."""

    def __init__(self, sweep: SweepRecord, key: tuple, program: Program, indices: list[int]):
        self.sweep, self.key, self.indices = sweep, key, indices
        self.base = program.runs[0]
        self.padded = program.padded
        self.settings = [run_settings(run) for run in program.runs]  # once, not every epoch
        self.previous = [row for row in sweep.previous if row["run"] in set(indices)]
        self.name = f"program {key}"
        self.start_over = f"delete {sweep.out} to start over"
        self.prefix = f"program {key}: "
        self.timing = {"program": list(key), "runs": len(indices), "compile_s": 0.0,
                       "train_s": 0.0, "epochs_trained": 0, "seconds_per_epoch": None}  # fmt: skip

    def written(self) -> int:
        # The last epoch whose rows every run of the program has (a cut table may lack one).
        return min(max((row["epoch"] for row in self.previous if row["run"] == index),
                       default=0) for index in self.indices)  # fmt: skip

    def resumed(self, done: int) -> None:
        sweep = self.sweep
        sweep.started.update(self.indices)
        if not sweep.timings:  # the first program restored: the sweep's files may change
            sweep.begin()
        if done:
            kept = [row for row in self.previous if row["epoch"] <= done]
            sweep.rows.extend(kept)
            sweep.diverged.update(row["run"] for row in kept if row.get("diverged"))
            sweep.print_fn(f"program {self.key}: resumed at epoch {done}")
        sweep.timings.append(self.timing)

    def compiled(self, seconds: float) -> None:
        self.timing["compile_s"] = seconds
        self.sweep.print_fn(f"program {self.key}: {len(self.indices)} runs (+{self.padded} "
                            f"padding), compiled in {seconds:.1f} s")  # fmt: skip

    def epoch(self, epoch: int, runs: list[RunEpoch], seconds: float) -> DeferredWrite:
        sweep, timing = self.sweep, self.timing
        timing["train_s"] += seconds
        timing["epochs_trained"] += 1
        timing["seconds_per_epoch"] = timing["train_s"] / timing["epochs_trained"]
        rows = []
        for position, (index, run) in enumerate(zip(self.indices, runs, strict=True)):
            if run.not_finite and index not in sweep.diverged:
                sweep.diverged.add(index)
                described = ", ".join(f"{axis}={self.settings[position][axis]}"
                                      for axis in sweep.axes)  # fmt: skip
                sweep.print_fn(f"  run {index} ({described}) diverged in epoch {epoch}: "
                               f"{', '.join(run.not_finite)} not finite (NaN or Inf); it is "
                               "marked diverged, the other runs go on")  # fmt: skip
            rows.append({"run": index, **self.settings[position], "epoch": epoch, **run.values,
                         "epoch_seconds": seconds,
                         "diverged": index in sweep.diverged})  # fmt: skip
        line = self._progress_line(epoch, runs, seconds)

        def write():
            sweep.rows.extend(rows)
            if jax.process_index() == 0:
                write_table(sweep.out / "results.csv", sweep.all_rows())
            sweep.print_fn(line)

        return DeferredWrite(write)

    def _progress_line(self, epoch: int, runs: list[RunEpoch], seconds: float) -> str:
        success = [run.values["eval_success_rate"] for run in runs]
        mean = sum(success) / len(success)
        updates = len(self.indices) * self.base.cycles * self.base.updates / seconds
        diverged = sum(index in self.sweep.diverged for index in self.indices)
        return (f"  epoch {epoch:3d}/{self.base.epochs}  success mean {mean:6.1%} "
                f"min {min(success):6.1%} max {max(success):6.1%}  {seconds:6.1f} s  "
                f"{updates:,.0f} updates/s summed"
                + (f"  ({diverged} diverged)" if diverged else ""))  # fmt: skip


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
    name = check_name(sweep.name or time.strftime("sweep-%Y%m%d-%H%M%S"), SWEEP.flag)
    out = Path(sweep.options.out_dir) / name
    limit = sweep.memory_limit_gb * 2**30 if sweep.memory_limit_gb else None
    programs = [(key, Program([runs[i] for i in idx], devices), idx)
                for key, idx in groups.items()]  # fmt: skip
    plans = [program.check_memory(limit) for _, program, _ in programs]  # before any compile
    lock = open_directory(out, SWEEP.flag) if is_main else None
    try:
        with StopSignals() as stop:
            return _run_sweep(sweep, runs, programs, plans, devices, out, stop, print_fn)
    finally:
        if lock is not None:
            lock.release()


def _run_sweep(sweep, runs, programs, plans, devices, out, stop, print_fn) -> dict:
    base, options = sweep.base, sweep.options
    settings = [run_settings(r) for r in runs]
    entries = program_entries({key: indices for key, _, indices in programs})
    checkpointers = [Checkpointer(out / entry["checkpoints"], options.keep_checkpoints,
                                  enabled=options.checkpoint, configs=program.runs)
                     for entry, (_, program, _) in zip(entries, programs,
                                                       strict=True)]  # fmt: skip
    on_disk = [ProgramOnDisk(indices, program.padded, checkpointer.directory)
               for (_, program, indices), checkpointer in zip(programs, checkpointers,
                                                              strict=True)]  # fmt: skip
    previous = check_resume(out, SWEEP, sweep, on_disk, settings)
    print_fn(f"sweep of {len(runs)} runs in {len(programs)} compiled program(s) on "
             f"{len(devices)} device(s): " + "; ".join(
                 f"{dict(zip(PROGRAM_LABEL, key, strict=False))}"
                 f" × {len(idx)} runs" for key, _, idx in programs))  # fmt: skip

    def begin() -> None:  # not before: a resume refused or unrestorable changes no file
        if jax.process_index() == 0:
            write_json(out / "sweep.json", {
                "base": {**config_to_json(base), **options_to_json(options)},
                "grid": list(sweep.grid), "seeds": sweep.seeds,
                "runs": settings, "programs": entries, "devices": len(devices),
                "memory_plan": plans, **provenance(),
            })  # fmt: skip

    axes = [*parse_grid(sweep.grid), *(["seed"] if sweep.seeds > 1 else [])] or ["seed"]
    record = SweepRecord(out, print_fn, previous, axes, begin=begin)
    trained = [(program, checkpointer, SweepProgramRecord(record, key, program, indices))
               for (key, program, indices), checkpointer in zip(programs, checkpointers,
                                                                strict=True)]  # fmt: skip
    status = train_programs(trained, record, stop, print_fn)
    return {"dir": str(out), "rows": record.all_rows(), "summary": record.summary,
            "timings": record.timings, "status": status,
            "diverged": sorted(record.diverged)}  # fmt: skip
