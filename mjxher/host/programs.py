"""Compiled programs: one run's (unvmapped) or many runs' (vmapped, sharded over devices),
kept per process by what they compile in.

A program is keyed by the settings it compiles in (`program_key`, from
`mjxher.host.grid.compiled_in`), so that a run or sweep that a Python session repeats or
resumes (a seed's second call, a test's resume) skips tracing and compiling.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Callable

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.core.trainer import Trainer, distinct_buffers
from mjxher.host.divergence import finite_state_per_run
from mjxher.host.grid import compiled_in
from mjxher.host.rundir import config_to_json

# A few programs are kept; each holds its compiled code.
_PROGRAMS: OrderedDict[tuple, dict] = OrderedDict()
PROGRAMS_KEPT = 4


def program_key(run: TrainConfig) -> str:
    """Runs with equal keys can share one compiled program: the settings it compiles in
    (`compiled_in`; their traced settings and seeds may differ)."""
    settings = config_to_json(run)
    return json.dumps({name: settings[name] for name in compiled_in(run)}, sort_keys=True)


def cached(key: tuple, build: Callable[[], dict]) -> dict:
    """The parts of the program `key` (built on first use), most recent kept last."""
    if key in _PROGRAMS:
        _PROGRAMS.move_to_end(key)
    else:
        _PROGRAMS[key] = {**build(), "compiled": None}
        while len(_PROGRAMS) > PROGRAMS_KEPT:
            _PROGRAMS.popitem(last=False)
    return _PROGRAMS[key]


class _Program:
    """What every program has: its parts (`cached`), its hparams, compile and dispatch."""

    _parts: dict
    hparams: object

    def compile(self, state):
        if self._parts["compiled"] is None:
            self._parts["compiled"] = self._parts["epoch"].lower(state, self.hparams).compile()

    def dispatch(self, state):
        """Start one epoch (of every run); its metrics are computed in the background."""
        return self._parts["compiled"](state, self.hparams)


class RunProgram(_Program):
    """One run's compiled epoch, unvmapped."""

    def __init__(self, config: TrainConfig):
        self.config = config
        self.hparams = config.hparams()

        def build():
            trainer = Trainer(config)
            return {"trainer": trainer, "init": jax.jit(trainer.init),
                    "epoch": jax.jit(trainer.epoch, donate_argnums=0)}  # fmt: skip

        self._parts = cached(("run", program_key(config)), build)
        self.trainer = self._parts["trainer"]

    def init(self):
        return distinct_buffers(self._parts["init"](jax.random.PRNGKey(self.config.seed),
                                                    self.hparams))  # fmt: skip


class SweepProgram(_Program):
    """One compiled, vmapped, sharded program for runs that share their static settings."""

    def __init__(self, runs: list[TrainConfig], devices=None):
        self.runs = runs
        self.devices = list(devices if devices is not None else jax.devices())
        # Pad with copies of the last run so that every device gets as many runs.
        self.padded = -len(runs) % len(self.devices)
        padded_runs = runs + [runs[-1]] * self.padded
        self.mesh = Mesh(np.array(self.devices), ("runs",))
        self.sharding = NamedSharding(self.mesh, PartitionSpec("runs"))
        hparams = [run.hparams() for run in padded_runs]
        self.hparams = self._global(jax.tree.map(lambda *x: np.stack(x), *hparams))
        self.keys = self._global(np.stack([jax.random.PRNGKey(run.seed) for run in padded_runs]))

        def build():
            trainer = Trainer(runs[0])
            vmapped_init = jax.vmap(trainer.init)
            return {
                "trainer": trainer,
                "init": jax.jit(vmapped_init, out_shardings=self.sharding),
                "state_shape": jax.eval_shape(vmapped_init, self.keys, self.hparams),
                "epoch": jax.jit(
                    jax.vmap(trainer.epoch),
                    in_shardings=(self.sharding, self.sharding),
                    out_shardings=(self.sharding, self.sharding),
                    donate_argnums=0,
                ),
            }

        key = ("sweep", program_key(runs[0]), len(padded_runs),
               tuple(device.id for device in self.devices))  # fmt: skip
        self._parts = cached(key, build)
        self.trainer = self._parts["trainer"]
        self.state_shape = self._parts["state_shape"]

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
        return distinct_buffers(self._parts["init"](self.keys, self.hparams))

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
