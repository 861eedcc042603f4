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

from mjxher.core.config import TrainConfig
from mjxher.core.trainer import Trainer, distinct_buffers
from mjxher.host import memory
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
        self.key = jax.random.PRNGKey(config.seed)

    def check_memory(self, limit_bytes: float | None = None) -> dict:
        """Stop with what to shrink when the run's state cannot fit its device."""
        shape = jax.eval_shape(self._parts["init"], self.key, self.hparams)
        limit = memory.device_limit(jax.devices()[0]) if limit_bytes is None else limit_bytes
        return memory.check(memory.plan(shape, 1, 1, self.config), limit, "the run")

    def init(self):
        return distinct_buffers(self._parts["init"](self.key, self.hparams))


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

    def check_memory(self, limit_bytes: float | None) -> dict:
        """Stop with what to shrink when the states of all runs cannot fit a device."""
        plan = memory.plan(self.state_shape, len(self.runs) + self.padded, self.runs_per_device,
                           self.runs[0])  # fmt: skip
        limit = memory.device_limit(self.devices[0]) if limit_bytes is None else limit_bytes
        return memory.check(plan, limit, "the sweep")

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
