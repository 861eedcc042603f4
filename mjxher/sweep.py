"""Many runs as one compiled program: a grid of settings × seeds, vmapped and sharded.

The grid (`mjxher.grid`) groups runs by their static settings; each group is one
program, and the sweep says so before it starts. Runs are sharded over the local
devices (or over every host's devices after `jax.distributed.initialize`) along a
mesh axis `runs`. Results go to tidy tables (`mjxher.sweep_tables`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjxher.checkpoint import Checkpointer
from mjxher.config import ConfigError, TrainConfig
from mjxher.grid import PROGRAM_KEY, SweepConfig, expand, group_runs, run_settings
from mjxher.provenance import provenance
from mjxher.run import config_to_json
from mjxher.sweep_tables import read_rows, summarize_setups, write_csv
from mjxher.trainer import Trainer, distinct_buffers


class SweepProgram:
    """One compiled, vmapped, sharded program for runs that share their static settings."""

    def __init__(self, runs: list[TrainConfig], devices=None):
        self.runs = runs
        self.trainer = Trainer(runs[0])
        self.devices = list(devices if devices is not None else jax.devices())
        # Pad with copies of the last run so that every device gets as many runs.
        self.padded = -len(runs) % len(self.devices)
        padded_runs = runs + [runs[-1]] * self.padded
        self.mesh = Mesh(np.array(self.devices), ("runs",))
        self.sharding = NamedSharding(self.mesh, PartitionSpec("runs"))
        hparams = [run.hparams() for run in padded_runs]
        self.hparams = self._global(jax.tree.map(lambda *x: np.stack(x), *hparams))
        self.keys = self._global(np.stack([jax.random.PRNGKey(run.seed) for run in padded_runs]))
        vmapped_init = jax.vmap(self.trainer.init)
        self._init = jax.jit(vmapped_init, out_shardings=self.sharding)
        self.state_shape = jax.eval_shape(vmapped_init, self.keys, self.hparams)
        self._epoch = jax.jit(
            jax.vmap(self.trainer.epoch),
            in_shardings=(self.sharding, self.sharding),
            out_shardings=(self.sharding, self.sharding),
            donate_argnums=0,
        )

    def _global(self, tree):
        """Host arrays as global arrays sharded over `runs` (each host supplies its part)."""
        return jax.tree.map(
            lambda x: jax.make_array_from_callback(x.shape, self.sharding, lambda i: x[i]), tree
        )

    @property
    def runs_per_device(self) -> int:
        return (len(self.runs) + self.padded) // len(self.devices)

    def bytes_per_run(self) -> dict:
        """Device memory of one run's state: buffer, and networks with optimizer states."""

        def total(tree):
            leaves = jax.tree.leaves(tree)
            return sum(int(np.prod(x.shape)) * x.dtype.itemsize for x in leaves)

        count = len(self.runs) + self.padded
        return {
            "buffer": total(self.state_shape.buffer) // count,
            "networks_and_optimizers": total(self.state_shape.sac) // count,
        }

    def check_memory(self, limit_bytes: float | None) -> dict:
        """Stop with what to shrink when the states of all runs cannot fit a device."""
        per_run = self.bytes_per_run()
        # The epoch keeps one extra transient copy of a run's networks and a batch; the
        # buffer is donated, so it is held once.
        need = self.runs_per_device * (per_run["buffer"] + 3 * per_run["networks_and_optimizers"])
        plan = {"runs_per_device": self.runs_per_device, **per_run, "need_bytes": need}
        if limit_bytes is None:
            stats = self.devices[0].memory_stats() or {}
            limit_bytes = stats.get("bytes_limit")
        if limit_bytes is not None and need > 0.9 * limit_bytes:
            gib = 2**30
            raise ConfigError(
                f"the sweep needs about {need / gib:.1f} GiB per device "
                f"({self.runs_per_device} runs × {per_run['buffer'] / 2**20:.0f} MiB of buffer "
                f"+ networks), more than 90% of the {limit_bytes / gib:.1f} GiB a device has: "
                "run fewer runs per device (more devices, or fewer runs) or lower --buffer-capacity"
            )
        return plan

    def init(self):
        return distinct_buffers(self._init(self.keys, self.hparams))

    def compile(self, state):
        self._compiled = self._epoch.lower(state, self.hparams).compile()

    def epoch(self, state):
        state, metrics = self._compiled(state, self.hparams)
        if jax.process_count() > 1:
            metrics = multihost_utils.process_allgather(metrics, tiled=True)
        metrics = {name: np.asarray(value)[: len(self.runs)] for name, value in metrics.items()}
        return state, metrics


@dataclasses.dataclass
class SweepRecord:
    """What a sweep writes as its programs train: rows (run × epoch) and timings."""

    out: Path
    print_fn: Callable[[str], None]
    previous: list[dict]  # the rows of a stopped earlier run of this sweep, or none
    rows: list[dict] = dataclasses.field(default_factory=list)
    timings: list[dict] = dataclasses.field(default_factory=list)


def _train_program(program, key, indices, checkpointer, record: SweepRecord) -> None:
    """Train one program to the last epoch from its latest checkpoint; append its rows.

    Its entry in `record.timings` is updated after every epoch, so a stopped sweep keeps
    it."""
    base = program.trainer.config
    rows, print_fn = record.rows, record.print_fn
    settings = [run_settings(run) for run in program.runs]  # once, not every epoch
    state = program.init()
    done = checkpointer.latest_step() or 0
    if done:
        state = checkpointer.restore_latest(state)
        own = set(indices)
        rows.extend(r for r in record.previous if r["run"] in own and r["epoch"] <= done)
        print_fn(f"program {key}: resumed at epoch {done}")
    timing = {"program": list(key), "runs": len(indices), "compile_s": 0.0, "train_s": 0.0,
              "epochs_trained": 0, "seconds_per_epoch": None}  # fmt: skip
    record.timings.append(timing)
    if done < base.epochs:
        start = time.perf_counter()
        program.compile(state)
        timing["compile_s"] = time.perf_counter() - start
        print_fn(f"program {key}: {len(indices)} runs (+{program.padded} padding), "
                 f"compiled in {timing['compile_s']:.1f} s")  # fmt: skip
    for epoch in range(done + 1, base.epochs + 1):
        start = time.perf_counter()
        state, metrics = program.epoch(state)
        seconds = time.perf_counter() - start
        timing["train_s"] += seconds
        timing["epochs_trained"] += 1
        timing["seconds_per_epoch"] = timing["train_s"] / timing["epochs_trained"]
        for position, index in enumerate(indices):
            rows.append({
                "run": index, **settings[position], "epoch": epoch,
                **{name: float(value[position]) for name, value in metrics.items()},
                "epoch_seconds": seconds,
            })  # fmt: skip
        success = metrics["eval_success_rate"]
        updates = len(indices) * base.cycles * base.updates / seconds
        print_fn(f"  epoch {epoch:3d}/{base.epochs}  success mean {success.mean():6.1%} "
                 f"min {success.min():6.1%} max {success.max():6.1%}  {seconds:6.1f} s  "
                 f"{updates:,.0f} updates/s summed")  # fmt: skip
        if jax.process_index() == 0:
            write_csv(record.out / "results.csv", rows)
        checkpointer.save(epoch, state)


def _previous_rows(out: Path, settings: list[dict]) -> list[dict]:
    """Rows of an earlier, stopped run of this sweep; refuses a directory of another sweep."""
    if not (out / "checkpoints").exists():
        return []
    saved = out / "sweep.json"
    if not saved.exists() or json.loads(saved.read_text())["runs"] != json.loads(
        json.dumps(settings)
    ):
        raise ConfigError(
            f"{out} holds checkpoints of a different sweep; choose another --name, "
            "or delete that directory to start over"
        )
    if not (out / "results.csv").exists():
        return []
    return read_rows(out / "results.csv")


def run_sweep(sweep: SweepConfig, print_fn=print) -> dict:
    """Train every run of the sweep; write `results.csv` (run × epoch) and `summary.csv`."""
    runs = expand(sweep)
    groups = group_runs(runs)
    devices = jax.devices()[: sweep.devices] if sweep.devices else jax.devices()
    if sweep.devices and sweep.devices > len(jax.devices()):
        raise ConfigError(f"--devices {sweep.devices}: only {len(jax.devices())} are available")
    is_main = jax.process_index() == 0
    out = Path(sweep.base.out_dir) / (sweep.name or time.strftime("sweep-%Y%m%d-%H%M%S"))
    limit = sweep.memory_limit_gb * 2**30 if sweep.memory_limit_gb else None
    programs = [(key, SweepProgram([runs[i] for i in idx], devices), idx)
                for key, idx in groups.items()]  # fmt: skip
    plans = [program.check_memory(limit) for _, program, _ in programs]  # before any compile
    print_fn(f"sweep of {len(runs)} runs in {len(programs)} compiled program(s) on "
             f"{len(devices)} device(s): " + "; ".join(
                 f"{dict(zip(PROGRAM_KEY, key, strict=False))}"
                 f" × {len(idx)} runs" for key, _, idx in programs))  # fmt: skip
    base = sweep.base
    settings = [run_settings(r) for r in runs]
    previous = _previous_rows(out, settings) if base.checkpoint else []
    if is_main:
        out.mkdir(parents=True, exist_ok=True)
        (out / "sweep.json").write_text(json.dumps({
            "base": config_to_json(base), "grid": list(sweep.grid), "seeds": sweep.seeds,
            "runs": settings, "memory_plan": plans, **provenance(),
        }, indent=2) + "\n")  # fmt: skip

    record = SweepRecord(out, print_fn, previous)
    try:
        for number, (key, program, indices) in enumerate(programs):
            checkpointer = Checkpointer(out / "checkpoints" / f"program-{number}",
                                        enabled=base.checkpoint)  # fmt: skip
            try:
                _train_program(program, key, indices, checkpointer, record)
            finally:
                checkpointer.close()
    except KeyboardInterrupt:
        print_fn(f"interrupted: finished epochs are in {out}; rerun the same command to resume"
                 if base.checkpoint else f"interrupted: finished epochs are in {out}")  # fmt: skip
    summary = summarize_setups(record.rows)
    if is_main:
        write_csv(out / "summary.csv", summary)
        (out / "timings.json").write_text(json.dumps(record.timings, indent=2) + "\n")
    return {"dir": str(out), "rows": record.rows, "summary": summary, "timings": record.timings}
