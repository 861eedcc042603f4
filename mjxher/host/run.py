"""A single training run on the host: compile once, then one compiled call per epoch.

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

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.checkpoint import Checkpointer
from mjxher.host.divergence import finite_state, nonfinite
from mjxher.host.epochs import Epoch, Owner, restore_program, train_program
from mjxher.host.logger import MetricsWriter, rewrite_metrics
from mjxher.host.programs import RunProgram
from mjxher.host.provenance import provenance
from mjxher.host.rundir import (
    RunError,
    check_name,
    config_to_json,
    open_directory,
    read_history,
    read_json,
    refuse_changed_settings,
    settings_differences,
    summarize,
    write_json,
)
from mjxher.host.signals import DEFER, StopSignals

__all__ = ["train"]


def default_run_name(config: TrainConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{config.env}-{config.strategy}-k{config.k}-seed{config.seed}-{stamp}"


def train(config: TrainConfig, print_fn=print, tensorboard: bool = True) -> dict:
    """Run `config` to the end (or resume it), writing everything into its run directory.

    Returns the summary (also in `summary.json`), whose status is finished, interrupted
    (SIGINT), terminated (SIGTERM) or diverged. Raises `ConfigError` for what it refuses
    before training (a bad name or directory, one in use, a resume with other settings)
    and `RunError` for a fault during the run (a failed save, no readable checkpoint)."""
    config.validate()
    name = check_name(config.run_name or default_run_name(config), "--run-name")
    run_dir = Path(config.out_dir) / name
    config = dataclasses.replace(config, run_name=name)
    program = RunProgram(config)
    program.check_memory()  # before the directory is touched, as a sweep's
    lock = open_directory(run_dir, "--run-name")
    try:
        with StopSignals() as stop:
            return _train(config, program, run_dir, stop, print_fn, tensorboard)
    finally:
        lock.release()


def _train(config: TrainConfig, program: RunProgram, run_dir: Path, stop: StopSignals, print_fn,
           tensorboard) -> dict:  # fmt: skip
    stored = read_json(run_dir / "config.json")
    if stored is not None:
        refuse_changed_settings(run_dir, settings_differences(stored, config), "--run-name")
    history = read_history(run_dir)
    checkpointer = Checkpointer(run_dir / "checkpoints", config.keep_checkpoints,
                                enabled=config.checkpoint, configs=[config])  # fmt: skip
    if history and not checkpointer.all_steps():
        raise ConfigError(
            f"{run_dir} holds {len(history)} finished epochs and no checkpoint to resume them "
            "from (a run with --no-checkpoint, or its checkpoints were deleted); choose "
            f"another --run-name, or delete {run_dir} to start over"
        )

    summary = {"status": "finished", "run_dir": str(run_dir), "compile_seconds": 0.0}

    def resumed(done: int) -> None:
        if done:
            del history[done:]
            print_fn(f"resumed {run_dir} at epoch {done}")
        write_json(run_dir / "config.json", config_to_json(config))
        rewrite_metrics(run_dir, history)  # drops rows of epochs that no checkpoint holds

    def compiling() -> None:
        print_fn(f"compiling one epoch of {config.env} ({config.reward}, "
                 f"{config.strategy}, k={config.k}, {config.relabel}) on "
                 f"{jax.devices()[0].platform} ...")  # fmt: skip

    def compiled(seconds: float) -> None:
        summary["compile_seconds"] = seconds
        print_fn(f"compiled in {seconds:.1f} s")

    owner = Owner(str(run_dir), f"delete {checkpointer.directory} and "
                  f"{run_dir / 'metrics.jsonl'} to start over", "", resumed, compiling,
                  compiled)  # fmt: skip
    state, done = restore_program(program, checkpointer, stop, owner, len(history), print_fn)
    writer = MetricsWriter(run_dir, tensorboard=tensorboard)
    diverged = {}
    steps_per_epoch = config.cycles * config.episodes * config.steps
    updates_per_epoch = config.cycles * config.updates

    def finish(epoch: int, state, metrics, seconds: float) -> Epoch:
        metrics = {name: float(value) for name, value in jax.device_get(metrics).items()}
        row = {"epoch": epoch, **metrics, "epoch_seconds": seconds,
               "env_steps": epoch * steps_per_epoch,
               "env_steps_per_s": steps_per_epoch / seconds,
               "updates_per_s": updates_per_epoch / seconds}  # fmt: skip
        bad = nonfinite(metrics, bool(finite_state(state.sac)))
        if bad:  # not saved, not written: the last good epoch stays the newest
            diverged.update(epoch=epoch, quantities=bad, row=row)
            return Epoch(commit=None, stop="diverged")

        def commit():
            writer.write(row)
            history.append(row)
            print_fn(progress_line(row, config.epochs))

        return Epoch(commit)

    try:
        summary["status"] = train_program(program, state, done, config.epochs, checkpointer,
                                          stop, owner, finish, print_fn)  # fmt: skip
    except KeyboardInterrupt:  # stopped while compiling: a status like any other stop
        summary["status"] = stop.status
    except BaseException as error:
        summary.update(status="failed", error=str(error))
        raise
    finally:
        with stop.mode(DEFER):  # the run has ended: a signal now cuts no file short
            closing = []  # a full disk may fail these too: the run's own failure is told first
            for close in (writer.close, checkpointer.close):  # no save in flight: the loop waited
                try:
                    close()
                except (OSError, RunError) as error:
                    closing.append(error)
            if diverged:
                summary["diverged"] = diverged
            summary.update(provenance(), **summarize(history))
            try:
                write_json(run_dir / "summary.json", summary)
            except OSError as error:
                if summary["status"] != "failed":  # else the first failure is what to report
                    raise RunError(f"cannot write {run_dir / 'summary.json'}: "
                                   f"{error.strerror or error}") from None  # fmt: skip
            if closing and summary["status"] != "failed":
                raise closing[0]
            _say_how_it_ended(summary, run_dir, print_fn)
    return summary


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
