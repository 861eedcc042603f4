"""A sweep's grid: which settings it may name, its runs, and which runs share a program.

Traced settings (see `mjxher.core.config`) vary inside one program; a grid over a
setting that a run compiles in (`compiled_in`) runs one program per value.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import typing
from typing import Annotated, Literal

import tyro

from mjxher.core import her
from mjxher.core.config import (
    PROGRAM,
    ConfigError,
    TrainConfig,
    settings_of_role,
    static_in_insert_mode,
)
from mjxher.core.config import TRACED as TRACED_ROLE
from mjxher.host.memory import cuda_plugin_installed, host_bytes
from mjxher.host.options import RunOptions
from mjxher.host.rundir import MAY_CHANGE_ON_RESUME, config_from_json


def parse_bool(text: str) -> bool:
    """`true`/`false` (any case), as a grid writes a flag's values."""
    if text.lower() not in ("true", "false"):
        raise ValueError(text)
    return text.lower() == "true"


parse_bool.__name__ = "true/false value"  # the grid's error message names the type


def _parser(name: str):
    """The function that parses a grid value of setting `name` (`float | None` -> float)."""
    hint = typing.get_type_hints(TrainConfig)[name]
    if typing.get_origin(hint) is Literal:
        return str
    options = [arg for arg in typing.get_args(hint) if arg is not type(None)]
    hint = options[0] if options else hint
    return parse_bool if hint is bool else hint


# Settings a grid may name, with their parsers, as `TrainConfig` declares their roles.
TRACED = {name: _parser(name) for name in settings_of_role(TRACED_ROLE)}
STATIC = {name: _parser(name) for name in settings_of_role(PROGRAM)}


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A grid of runs trained together; every other option is the base run's."""

    base: Annotated[TrainConfig, tyro.conf.arg(name="")] = TrainConfig()
    """The settings every run starts from."""
    options: Annotated[RunOptions, tyro.conf.arg(name="")] = RunOptions()
    """Where the sweep's directory is (under --out-dir; --name names it), how it keeps
    checkpoints."""
    grid: tuple[str, ...] = ()
    """Axes as name=v1,v2,...: strategy, k, alpha, learning_rate, gamma, tau, threshold, reward
    (traced: one program), env, control, relabel, hidden_dtype, normalize_observations
    (true/false; one program per value). Their cartesian product, times the seeds, is the set
    of runs; strategies none and final have no k and run once, at k 0 and 1."""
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


def check_options(sweep: SweepConfig) -> None:
    """Raise `ConfigError` for a sweep's own option that cannot work (the runs' settings
    are TrainConfig.validate's)."""
    sweep.options.validate()
    if sweep.options.run_name is not None:  # accepted by the shared options, used by no sweep
        raise ConfigError("--run-name names a single run's directory; a sweep's is --name")
    if sweep.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {sweep.seeds}")
    if sweep.devices is not None and sweep.devices < 1:
        raise ConfigError(f"--devices must be >= 1, got {sweep.devices}")
    limit = sweep.memory_limit_gb
    if limit is not None and not limit > 0:  # nan too; inf: no limit
        raise ConfigError(f"--memory-limit-gb must be > 0, got {limit}")
    if sweep.name is not None and not sweep.name.strip():
        raise ConfigError("--name is empty; give a name, or leave it out for the default")
    if sweep.num_processes is not None and sweep.num_processes < 1:
        raise ConfigError(f"--num-processes must be >= 1, got {sweep.num_processes}")
    if sweep.process_id is not None and not (
        0 <= sweep.process_id < (sweep.num_processes or sweep.process_id + 1)
    ):
        raise ConfigError(f"--process-id must be in [0, --num-processes), got {sweep.process_id}")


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
        if name in axes:
            raise ConfigError(
                f"--grid names {name} twice; give all its values in one item: {name}=v1,v2,..."
            )
        try:
            parsed = [kinds[name](value.strip()) for value in values.split(",")]
        except ValueError:
            raise ConfigError(
                f"--grid {name}: {values!r} are not {kinds[name].__name__}s"
            ) from None
        if len(set(parsed)) < len(parsed):
            raise ConfigError(f"--grid {name}: {values!r} repeats a value")
        axes[name] = parsed
    return axes


# A sweep's runs live in one process: refuse before building them past this many.
MAX_RUNS = 20_000


def check_size(sweep: SweepConfig, axes: dict[str, list]) -> int:
    """The number of runs, refused (before any is built) when too many or, on a CPU,
    when their buffers cannot fit the host's memory."""
    count = math.prod(len(values) for values in axes.values()) * sweep.seeds
    if count > MAX_RUNS:
        raise ConfigError(
            f"the sweep has {count:,} runs (grid × seeds), more than the {MAX_RUNS:,} one "
            "process can track; split it into several sweeps"
        )
    if not cuda_plugin_installed():  # the devices are this host's CPUs: buffers use its RAM
        need = count * base_buffer_bytes(sweep.base)
        have = host_bytes()
        if need > 0.8 * have:
            raise ConfigError(
                f"the sweep's {count:,} replay buffers need up to {need / 2**30:.1f} GiB, more "
                f"than 80% of this machine's {have / 2**30:.1f} GiB: run fewer runs (seeds, "
                "grid values) or lower --buffer-capacity"
            )
    return count


# float32 values stored per transition (observation, action, a relabelled goal), at most,
# over every registered env; a test checks each env against it. A bound, so that the
# size check needs no env built (building one would start a JAX backend).
MAX_FLOATS_PER_TRANSITION = 32


def base_buffer_bytes(base: TrainConfig) -> int:
    """An upper bound on the bytes of one run's replay buffer."""
    return 4 * MAX_FLOATS_PER_TRANSITION * base.buffer_capacity


def expand(sweep: SweepConfig) -> list[TrainConfig]:
    """Every run of the sweep: the grid's cartesian product, then the seeds; all validated.
    Where the grid sweeps k, the strategies without one (none, final) run once per setting."""
    check_options(sweep)
    axes = parse_grid(sweep.grid)
    check_size(sweep, axes)
    runs, settings_without_k = [], set()
    for values in itertools.product(*axes.values()):
        setting = dict(zip(axes, values, strict=True))
        strategy = setting.get("strategy", sweep.base.strategy)
        if "k" in axes and strategy not in her.STRATEGIES_WITH_K:
            # none and final have no k (final relabels as kfinal with k = 1): each runs
            # once, at the k that describes it, not once per k with the same result.
            setting["k"] = her.effective_k(strategy, setting["k"])
            if tuple(setting.items()) in settings_without_k:
                continue
            settings_without_k.add(tuple(setting.items()))
        for offset in range(sweep.seeds):
            settings = dict(setting, seed=sweep.base.seed + offset)
            run = dataclasses.replace(sweep.base, **settings)
            try:
                run.validate()
            except ConfigError as error:
                raise ConfigError(f"sweep run {settings}: {error}") from None
            runs.append(run)
    return runs


def compiled_in(run: TrainConfig) -> tuple[str, ...]:
    """The settings that `run`'s program compiles in: every one but those it takes as
    arguments (its traced settings and seed) and those a resume may change. Runs whose
    values of these are equal share one compiled program (`programs.program_key`)."""
    arguments = {*run.traced_settings(), "seed", *MAY_CHANGE_ON_RESUME}
    return tuple(f.name for f in dataclasses.fields(run) if f.name not in arguments)


# The names in a program's label (`program_label`), in order: the settings a grid may
# sweep that a run can compile in. Those some runs trace come last, so that a label without
# them still reads from the start (`dict(zip(PROGRAM_LABEL, label))`).
PROGRAM_LABEL = (*STATIC, *static_in_insert_mode())


def program_label(run: TrainConfig) -> tuple:
    """What a sweep names `run`'s program by (its log, timings.json): the values of the
    swept settings it compiles in. Which runs share a program is `programs.program_key`'s."""
    compiled = compiled_in(run)
    return tuple(getattr(run, name) for name in PROGRAM_LABEL if name in compiled)


def group_runs(runs: list[TrainConfig]) -> dict[tuple, list[int]]:
    """The runs of each program (equal `program_key`s), by the program's label."""
    from mjxher.host.programs import program_key

    by_key: dict[str, list[int]] = {}
    for index, run in enumerate(runs):
        by_key.setdefault(program_key(run), []).append(index)
    groups = {program_label(runs[indices[0]]): indices for indices in by_key.values()}
    assert len(groups) == len(by_key), "two programs of one sweep with one label"
    return groups


def program_entries(groups: dict[tuple, list[int]]) -> list[dict]:
    """What sweep.json lists of each program of `groups` (`group_runs`), numbered in its
    order: its label, its runs (by index) and its checkpoint folder, relative to the
    sweep's."""
    return [{"label": list(label), "runs": list(indices),
             "checkpoints": f"checkpoints/program-{number}"}
            for number, (label, indices) in enumerate(groups.items())]  # fmt: skip


def stored_programs(saved: dict, source: str = "sweep.json") -> list[dict]:
    """The programs a sweep.json (`saved`, as `rundir.read_json` read it) lists. One
    written before sweep.json listed them is migrated here, and only here: its runs
    grouped as `mjxher.host.sweep` grouped and numbered them when it wrote it."""
    if "programs" in saved:
        return saved["programs"]
    base = config_from_json(saved["base"], source)
    return program_entries(group_runs([dataclasses.replace(base, **run) for run in saved["runs"]]))


def run_settings(run: TrainConfig) -> dict:
    """The swept settings of a run, with the threshold resolved to the env's default."""
    names = [*TRACED, *STATIC, "seed"]
    return {**{name: getattr(run, name) for name in names}, "threshold": run.resolved_threshold}
