"""Compiled programs: the epoch of one or many runs, vmapped over a `runs` axis and sharded
over devices, kept per process by what they compile in.

A single run is a program of one run on one device (PureJaxRL's run as a vmap of one), so
a run and a sweep share one program type, one host loop (`mjxher.host.epochs`) and one
checkpoint layout (every state has a leading axis of runs).

A program's functions are keyed by the settings they compile in (`program_key`, from
`mjxher.host.grid.compiled_in`), so that a run or sweep that a Python session repeats or
resumes (a seed's second call, a test's resume) skips tracing and compiling.
"""

from __future__ import annotations

import dataclasses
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


@dataclasses.dataclass
class ProgramFunctions:
    """The trainer of one program key and its jitted, vmapped init and epoch; the epoch's
    executable once compiled."""

    trainer: Trainer
    init: Callable
    state_shape: object
    epoch: Callable
    executable: Callable | None = None


# A few programs' functions are kept; each holds its compiled code.
_PROGRAMS: OrderedDict[tuple, ProgramFunctions] = OrderedDict()
PROGRAMS_KEPT = 4


def program_key(run: TrainConfig) -> str:
    """Runs with equal keys can share one compiled program: the settings it compiles in
    (`compiled_in`; their traced settings and seeds may differ)."""
    settings = config_to_json(run)
    return json.dumps({name: settings[name] for name in compiled_in(run)}, sort_keys=True)


def cached(key: tuple, build: Callable[[], ProgramFunctions]) -> ProgramFunctions:
    """The functions of the program `key` (built on first use), most recent kept last."""
    if key in _PROGRAMS:
        _PROGRAMS.move_to_end(key)
    else:
        _PROGRAMS[key] = build()
        while len(_PROGRAMS) > PROGRAMS_KEPT:
            _PROGRAMS.popitem(last=False)
    return _PROGRAMS[key]


class Program:
    """One compiled, vmapped, sharded program for runs that share their compiled-in
    settings. `what` names it in messages ("the sweep", or "the run": `of_run`)."""

    def __init__(self, runs: list[TrainConfig], devices=None, what: str = "the sweep"):
        self.runs = runs
        self.what = what
        self.devices = list(devices if devices is not None else jax.devices())
        # Pad with copies of the last run so that every device gets as many runs.
        self.padded = -len(runs) % len(self.devices)
        padded_runs = runs + [runs[-1]] * self.padded
        self.mesh = Mesh(np.array(self.devices), ("runs",))
        self.sharding = NamedSharding(self.mesh, PartitionSpec("runs"))
        hparams = [run.hparams() for run in padded_runs]
        self.hparams = self._global(jax.tree.map(lambda *x: np.stack(x), *hparams))
        self.keys = self._global(np.stack([jax.random.PRNGKey(run.seed) for run in padded_runs]))

        def build() -> ProgramFunctions:
            trainer = Trainer(runs[0])
            vmapped_init = jax.vmap(trainer.init)
            epoch = jax.jit(jax.vmap(trainer.epoch), in_shardings=(self.sharding, self.sharding),
                            out_shardings=(self.sharding, self.sharding),
                            donate_argnums=0)  # fmt: skip
            return ProgramFunctions(
                trainer=trainer,
                init=jax.jit(vmapped_init, out_shardings=self.sharding),
                state_shape=jax.eval_shape(vmapped_init, self.keys, self.hparams),
                epoch=epoch,
            )

        key = (program_key(runs[0]), len(padded_runs), tuple(device.id for device in self.devices))
        self.functions = cached(key, build)
        self.trainer = self.functions.trainer
        self.state_shape = self.functions.state_shape

    @classmethod
    def of_run(cls, config: TrainConfig) -> Program:
        """A single run: a program of one run on the first device."""
        return cls([config], jax.devices()[:1], what="the run")

    def _global(self, tree):
        """Host arrays as global arrays sharded over `runs` (each host supplies its part)."""
        return jax.tree.map(
            lambda x: jax.make_array_from_callback(x.shape, self.sharding, lambda i: x[i]), tree
        )

    @property
    def runs_per_device(self) -> int:
        return (len(self.runs) + self.padded) // len(self.devices)

    def check_memory(self, limit_bytes: float | None = None) -> dict:
        """Stop with what to shrink when the states of all runs cannot fit a device."""
        plan = memory.plan(self.state_shape, len(self.runs) + self.padded, self.runs_per_device,
                           self.runs[0])  # fmt: skip
        limit = memory.device_limit(self.devices[0]) if limit_bytes is None else limit_bytes
        return memory.check(plan, limit, self.what)

    def init(self):
        return distinct_buffers(self.functions.init(self.keys, self.hparams))

    def compile(self, state):
        if self.functions.executable is None:
            self.functions.executable = self.functions.epoch.lower(state, self.hparams).compile()

    def dispatch(self, state):
        """Start one epoch of every run; its metrics are computed in the background."""
        return self.functions.executable(state, self.hparams)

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
