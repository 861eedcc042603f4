"""Many runs as one compiled program: a grid of settings × seeds, vmapped and sharded.

The grid (`mjxher.grid`) groups runs by their static settings; each group is one
program, and the sweep says so before it starts. Runs are sharded over the local
devices (or over every host's devices after `jax.distributed.initialize`) along a
mesh axis `runs`. Results go to tidy tables (`mjxher.sweep_tables`). A sweep survives
what a single run survives (`mjxher.run`, docs/FAULTS.md); a run that diverges is
marked in the tables, and the others go on.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjxher.checkpoint import Checkpointer
from mjxher.config import ConfigError, TrainConfig
from mjxher.divergence import PARAMETERS, finite_state_per_run
from mjxher.epochs import Epoch, run_epochs
from mjxher.grid import (
    PROGRAM_KEY,
    TRACED,
    SweepConfig,
    expand,
    group_runs,
    parse_grid,
    run_settings,
    static_key,
)
from mjxher.provenance import provenance
from mjxher.rundir import (
    MAY_CHANGE_ON_RESUME,
    RunError,
    check_name,
    config_to_json,
    open_directory,
    read_json,
    refuse_changed_settings,
    settings_differences,
    write_json,
)
from mjxher.signals import DEFER, NOW, StopSignals
from mjxher.sweep_tables import read_rows, summarize_setups, write_csv
from mjxher.trainer import Trainer, distinct_buffers

# The traced parts of programs built in this process, by what shapes them: a sweep
# that a Python session repeats or resumes skips tracing and compiling.
_PROGRAMS: OrderedDict[tuple, dict] = OrderedDict()
PROGRAMS_KEPT = 4


def _program_key(run: TrainConfig, count: int, devices) -> tuple:
    settings = config_to_json(run)
    for name in (*MAY_CHANGE_ON_RESUME, *TRACED, "seed"):
        settings.pop(name, None)
    return (json.dumps(settings, sort_keys=True), repr(static_key(run)), count,
            tuple(device.id for device in devices))  # fmt: skip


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
        key = _program_key(runs[0], len(padded_runs), self.devices)
        if key in _PROGRAMS:
            _PROGRAMS.move_to_end(key)
        else:
            vmapped_init = jax.vmap(self.trainer.init)
            _PROGRAMS[key] = {
                "init": jax.jit(vmapped_init, out_shardings=self.sharding),
                "state_shape": jax.eval_shape(vmapped_init, self.keys, self.hparams),
                "epoch": jax.jit(
                    jax.vmap(self.trainer.epoch),
                    in_shardings=(self.sharding, self.sharding),
                    out_shardings=(self.sharding, self.sharding),
                    donate_argnums=0,
                ),
                "compiled": None,
            }
            while len(_PROGRAMS) > PROGRAMS_KEPT:
                _PROGRAMS.popitem(last=False)
        self._parts = _PROGRAMS[key]
        self._init = self._parts["init"]
        self.state_shape = self._parts["state_shape"]
        self._epoch = self._parts["epoch"]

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
        if self._parts["compiled"] is None:
            self._parts["compiled"] = self._epoch.lower(state, self.hparams).compile()
        self._compiled = self._parts["compiled"]

    def dispatch(self, state):
        """Start one epoch of every run; its metrics are computed in the background."""
        return self._compiled(state, self.hparams)

    def read(self, metrics) -> dict:
        """An epoch's metrics on the host: one value per run (padding dropped)."""
        return {name: value[: len(self.runs)] for name, value in self._host(metrics).items()}

    def finite(self, state) -> np.ndarray:
        """Per run, whether every float of its networks and optimizers is finite."""
        return self._host(finite_state_per_run(state.sac))[: len(self.runs)]

    def _host(self, tree):
        if jax.process_count() > 1:
            tree = multihost_utils.process_allgather(tree, tiled=True)
        return jax.tree.map(np.asarray, tree)

    def epoch(self, state):
        state, metrics = self.dispatch(state)
        return state, self.read(metrics)


@dataclasses.dataclass
class SweepRecord:
    """What a sweep writes as its programs train: rows (run × epoch) and timings."""

    out: Path
    print_fn: Callable[[str], None]
    previous: list[dict]  # the rows of a stopped earlier run of this sweep, or none
    stop: StopSignals
    axes: list[str] = dataclasses.field(default_factory=list)  # what names a run in messages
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
    with stop.mode(NOW):
        state = program.init()
    done = 0
    with stop.mode(DEFER):
        # The last epoch whose rows every run of the program has (a cut table may lack one).
        written = min(max((r["epoch"] for r in previous if r["run"] == i), default=0) for i in own)
        restored = checkpointer.restore_newest(state, at_most=written)
        if restored is not None:
            if restored.state is None:
                reasons = "; ".join(f"epoch {step}: {why}" for step, why in restored.skipped)
                raise RunError(f"no checkpoint of program {key} can be restored ({reasons}); "
                               f"delete {record.out} to start over")  # fmt: skip
            for step, why in restored.skipped:
                moved = checkpointer.set_aside(step)
                print_fn(f"program {key}: skipped the checkpoint of epoch {step} ({why}); "
                         f"moved it to {moved}")  # fmt: skip
            state, done = restored.state, restored.step
            kept = [row for row in previous if row["epoch"] <= done]
            record.rows.extend(kept)
            record.diverged.update(row["run"] for row in kept if row.get("diverged"))
            print_fn(f"program {key}: resumed at epoch {done}")
    timing = {"program": list(key), "runs": len(indices), "compile_s": 0.0, "train_s": 0.0,
              "epochs_trained": 0, "seconds_per_epoch": None}  # fmt: skip
    record.timings.append(timing)
    if done >= base.epochs:
        return "finished"
    with stop.mode(NOW):
        start = time.perf_counter()
        program.compile(state)
        timing["compile_s"] = time.perf_counter() - start
        print_fn(f"program {key}: {len(indices)} runs (+{program.padded} padding), "
                 f"compiled in {timing['compile_s']:.1f} s")  # fmt: skip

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

    state, done, status = run_epochs(program.dispatch, state, done, base.epochs, checkpointer,
                                     stop, finish, print_fn)  # fmt: skip
    return status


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
    `RunError` for a fault during it, as `mjxher.run.train` does."""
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
    if is_main:
        write_json(out / "sweep.json", {
            "base": config_to_json(base), "grid": list(sweep.grid), "seeds": sweep.seeds,
            "runs": settings, "devices": len(devices), "memory_plan": plans, **provenance(),
        })  # fmt: skip

    axes = [*parse_grid(sweep.grid), *(["seed"] if sweep.seeds > 1 else [])] or ["seed"]
    record = SweepRecord(out, print_fn, previous, stop, axes)
    status = "finished"
    try:
        for number, (key, program, indices) in enumerate(programs):
            checkpointer = Checkpointer(out / "checkpoints" / f"program-{number}",
                                        base.keep_checkpoints, enabled=base.checkpoint,
                                        configs=program.runs)  # fmt: skip
            try:
                status = _train_program(program, key, indices, checkpointer, record)
            finally:
                checkpointer.close()
            if status != "finished":
                break
    except KeyboardInterrupt:  # stopped while compiling or setting up a program
        status = stop.status
    except BaseException:
        status = "failed"
        raise
    finally:
        summary = summarize_setups(record.all_rows())
        if is_main:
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
