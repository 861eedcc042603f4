"""A single training run on the host: a sweep of one run, through the one host loop
(`mjxher.host.epochs`); what it writes is its own (`RunRecord`).

What survives what (docs/FAULTS.md): every epoch is checkpointed before its metrics
row is written; a stop signal finishes the epoch in flight; a damaged newest
checkpoint falls back to an older one; a resume with other settings is refused
before anything is written; a second process on the same run directory is refused;
a diverged epoch stops the run and is not saved.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax

from mjxher.core.config import TrainConfig
from mjxher.host.checkpoint import Checkpointer
from mjxher.host.epochs import DeferredWrite, FolderRecord, ProgramRecord, RunEpoch, train_programs
from mjxher.host.grid import SweepConfig
from mjxher.host.logger import MetricsWriter
from mjxher.host.options import RunOptions, options_to_json
from mjxher.host.programs import Program
from mjxher.host.provenance import provenance
from mjxher.host.resume import RUN, ProgramOnDisk, check_resume
from mjxher.host.rundir import RunError, check_name, config_to_json, open_directory, write_json
from mjxher.host.signals import StopSignals
from mjxher.host.tables import summarize

__all__ = ["train"]


def default_run_name(config: TrainConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{config.env}-{config.strategy}-k{config.k}-seed{config.seed}-{stamp}"


def train(config: TrainConfig, options: RunOptions | None = None, print_fn=print,
          tensorboard: bool = True) -> dict:  # fmt: skip
    """Run `config` to the end (or resume it), writing everything into its run directory
    (`options`: where it is, how it keeps checkpoints; default `RunOptions()`).

    Returns the summary (also in `summary.json`), whose status is finished, interrupted
    (SIGINT), terminated (SIGTERM) or diverged. Raises `ConfigError` for what it refuses
    before training (a bad name or directory, one in use, a resume with other settings)
    and `RunError` for a fault during the run (a failed save, no readable checkpoint)."""
    options = RunOptions() if options is None else options
    config.validate()
    options.validate()
    name = check_name(options.run_name or default_run_name(config), "--run-name")
    run_dir = Path(options.out_dir) / name
    options = dataclasses.replace(options, run_name=name)
    program = Program.of_run(config)
    program.check_memory()  # before the directory is touched, as a sweep's
    lock = open_directory(run_dir, RUN.flag)
    try:
        with StopSignals() as stop:
            checkpointer = Checkpointer(run_dir / "checkpoints", options.keep_checkpoints,
                                        enabled=options.checkpoint, configs=[config])  # fmt: skip
            on_disk = ProgramOnDisk([0], 0, checkpointer.directory)
            history = check_resume(run_dir, RUN, SweepConfig(base=config, options=options),
                                   [on_disk], [])  # fmt: skip
            record = RunRecord(config, options, run_dir, history, checkpointer, print_fn,
                               tensorboard)  # fmt: skip
            train_programs([(program, checkpointer, record)], record, stop, print_fn)
            return record.summary
    finally:
        lock.release()


class RunRecord(ProgramRecord, FolderRecord):
    """What a single run writes: `config.json`, a row per epoch in `metrics.jsonl`,
    `metrics.csv` and TensorBoard, its progress line, and `summary.json` at the end."""

    def __init__(self, config: TrainConfig, options: RunOptions, run_dir: Path,
                 history: list[dict], checkpointer: Checkpointer, print_fn,
                 tensorboard: bool):  # fmt: skip
        self.config, self.options, self.run_dir, self.history = config, options, run_dir, history
        self.print_fn, self.tensorboard = print_fn, tensorboard
        self.name = str(run_dir)
        self.start_over = (f"delete {checkpointer.directory} and {run_dir / 'metrics.jsonl'} "
                           "to start over")  # fmt: skip
        self.writer: MetricsWriter | None = None  # once restored: a refused resume writes nothing
        self.summary = {"status": "finished", "run_dir": str(run_dir), "compile_seconds": 0.0}
        self.diverged: dict = {}

    def written(self) -> int:
        return len(self.history)

    def resumed(self, done: int) -> None:
        if done:
            del self.history[done:]
            self.print_fn(f"resumed {self.run_dir} at epoch {done}")
        # The settings, and where and how it ran, as every version wrote them.
        settings = {**config_to_json(self.config), **options_to_json(self.options)}
        write_json(self.run_dir / "config.json", settings)
        # Both tables written again: without the rows of epochs no checkpoint holds.
        self.writer = MetricsWriter(self.run_dir, self.tensorboard, rows=self.history)

    def compiling(self) -> None:
        config = self.config
        self.print_fn(f"compiling one epoch of {config.env} ({config.reward}, "
                      f"{config.strategy}, k={config.k}, {config.relabel}) on "
                      f"{jax.devices()[0].platform} ...")  # fmt: skip

    def compiled(self, seconds: float) -> None:
        self.summary["compile_seconds"] = seconds
        self.print_fn(f"compiled in {seconds:.1f} s")

    def epoch(self, epoch: int, runs: list[RunEpoch], seconds: float) -> DeferredWrite:
        (run,) = runs
        config = self.config
        steps_per_epoch = config.cycles * config.episodes * config.steps
        row = {"epoch": epoch, **run.values, "epoch_seconds": seconds,
               "env_steps": epoch * steps_per_epoch,
               "env_steps_per_s": steps_per_epoch / seconds,
               "updates_per_s": config.cycles * config.updates / seconds}  # fmt: skip
        if run.not_finite:  # not saved, not written: the last good epoch stays the newest
            self.diverged = {"epoch": epoch, "quantities": run.not_finite, "row": row}
            return DeferredWrite(write=None, stop="diverged")

        def write():
            self.writer.write(row)
            self.history.append(row)
            self.print_fn(progress_line(row, config.epochs))

        return DeferredWrite(write)

    def end(self, status: str, error: BaseException | None) -> None:
        self.summary["status"] = status
        if error is not None:
            self.summary["error"] = str(error)
        if self.writer is None:  # never restored: nothing of the run's changed
            self.summary.update(summarize(self.history))
            return
        closing = None  # a full disk may fail this too: the run's own failure is told first
        try:
            self.writer.close()
        except OSError as failure:
            closing = failure
        if self.diverged:
            self.summary["diverged"] = self.diverged
        self.summary.update(provenance(), **summarize(self.history))
        try:
            write_json(self.run_dir / "summary.json", self.summary)
        except OSError as failure:
            if status != "failed":  # else the first failure is what to report
                raise RunError(f"cannot write {self.run_dir / 'summary.json'}: "
                               f"{failure.strerror or failure}") from None  # fmt: skip
        if status != "failed":
            if closing is not None:
                raise closing
            _say_how_it_ended(self.summary, self.run_dir, self.print_fn)


def _say_how_it_ended(summary: dict, run_dir: Path, print_fn) -> None:
    done = summary["epochs_done"]
    epochs = {0: "no epoch is", 1: "epoch 1 is"}.get(done, f"epochs 1-{done} are")
    kept = f"{epochs} saved in {run_dir}"
    if summary["status"] == "diverged":
        diverged = summary["diverged"]
        print_fn(f"diverged in epoch {diverged['epoch']}: {', '.join(diverged['quantities'])} "
                 f"not finite (NaN or Inf); stopped: {kept}, epoch {diverged['epoch']} is not. "
                 "Lower --learning-rate (or --alpha) in a new run")  # fmt: skip
    elif summary["status"] == "terminated":
        print_fn(f"terminated (SIGTERM): {kept}")
    elif summary["status"] == "interrupted":
        print_fn(f"interrupted: {kept}")


def progress_line(row: dict, epochs: int) -> str:
    return (
        f"epoch {row['epoch']:3d}/{epochs}  success {row['eval_success_rate']:6.1%}"
        f"  return {row['eval_return']:7.2f}  train success {row['train_success_rate']:6.1%}"
        f"  critic {row['critic_loss']:.4f}  Q {row['q_mean']:7.2f}"
        f"  alpha {row['entropy_coefficient']:.3f}  {row['epoch_seconds']:6.1f} s"
        f"  {row['env_steps_per_s']:,.0f} steps/s"
    )
