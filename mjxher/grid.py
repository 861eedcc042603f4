"""A sweep's grid: which settings it may name, its runs, and which runs share a program.

Traced settings (see `mjxher.config`) vary inside one program; a grid over a
static setting (env, control, relabel mode, hidden dtype; strategy and k in insert mode) runs
one program per value.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Annotated

import tyro

from mjxher.config import ConfigError, TrainConfig

# Settings a grid may name, with their types; the first group is traced.
TRACED = {"strategy": str, "k": int, "alpha": float, "learning_rate": float, "gamma": float,
          "tau": float, "threshold": float, "reward": str}  # fmt: skip
STATIC = {"env": str, "relabel": str, "control": str, "hidden_dtype": str}


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A grid of runs trained together; every other option is the base run's."""

    base: Annotated[TrainConfig, tyro.conf.arg(name="")] = TrainConfig()
    """The settings every run starts from."""
    grid: tuple[str, ...] = ()
    """Axes as name=v1,v2,...: strategy, k, alpha, learning_rate, gamma, tau, threshold, reward,
    env, relabel, control, hidden_dtype. Their cartesian product, times the seeds, is the set
    of runs."""
    seeds: int = 1
    """Seeds per setting: base seed, base seed + 1, ..."""
    devices: int | None = None
    """Devices to shard the runs over (default: every device of every host)."""
    memory_limit_gb: float | None = None
    """Device memory to plan with, per device (default: what the device reports)."""
    name: str | None = None
    """Sweep directory name under the base out-dir (default: sweep and a timestamp)."""
    distributed: bool = False
    """Call jax.distributed.initialize() first (one process per host); on a cluster JAX
    detects (SLURM, Open MPI, ...) the next three may stay unset."""
    coordinator_address: str | None = None
    """host:port of process 0, for jax.distributed.initialize."""
    num_processes: int | None = None
    """Number of processes (hosts), for jax.distributed.initialize."""
    process_id: int | None = None
    """This process's id in [0, num_processes), for jax.distributed.initialize."""


def parse_grid(grid: tuple[str, ...]) -> dict[str, list]:
    """`("k=1,2", "strategy=final,future")` -> `{"k": [1, 2], "strategy": [...]}`."""
    axes = {}
    kinds = {**TRACED, **STATIC}
    for item in grid:
        name, sep, values = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise ConfigError(f"--grid item {item!r} is not of the form name=v1,v2,...")
        if name not in kinds:
            raise ConfigError(f"--grid cannot sweep {name!r}; it sweeps {', '.join(kinds)}")
        try:
            axes[name] = [kinds[name](value.strip()) for value in values.split(",")]
        except ValueError:
            raise ConfigError(
                f"--grid {name}: {values!r} are not {kinds[name].__name__}s"
            ) from None
    return axes


def expand(sweep: SweepConfig) -> list[TrainConfig]:
    """Every run of the sweep: the grid's cartesian product, then the seeds; all validated."""
    if sweep.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {sweep.seeds}")
    axes = parse_grid(sweep.grid)
    runs = []
    for values in itertools.product(*axes.values()):
        for offset in range(sweep.seeds):
            settings = dict(zip(axes, values, strict=True), seed=sweep.base.seed + offset)
            run = dataclasses.replace(sweep.base, **settings)
            try:
                run.validate()
            except ConfigError as error:
                raise ConfigError(f"sweep run {settings}: {error}") from None
            runs.append(run)
    return runs


PROGRAM_KEY = ("env", "relabel", "control", "hidden_dtype", "strategy", "k")


def static_key(run: TrainConfig) -> tuple:
    """Runs with equal keys share one compiled program."""
    key = (run.env, run.relabel, run.control, run.hidden_dtype)
    return key + ((run.strategy, run.k) if run.relabel == "insert" else ())


def group_runs(runs: list[TrainConfig]) -> dict[tuple, list[int]]:
    groups: dict[tuple, list[int]] = {}
    for index, run in enumerate(runs):
        groups.setdefault(static_key(run), []).append(index)
    return groups


def run_settings(run: TrainConfig) -> dict:
    """The swept settings of a run, with the threshold resolved to the env's default."""
    names = [*TRACED, *STATIC, "seed"]
    return {**{name: getattr(run, name) for name in names}, "threshold": run.resolved_threshold}
