"""The one resume check of a run's folder (`config.json`) and of a sweep's (`sweep.json`).

A run is a sweep of one: both are checked by `check_resume`, before anything is compiled
or written. It refuses a resume with other settings, a folder that holds another sweep
or was padded for other devices, and rows that no checkpoint can resume. A settings file
deleted or edited is no way around it: each checkpoint records the settings it was
trained with (`Checkpointer`), and a restore refuses other ones.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

from mjxher.core.config import ConfigError
from mjxher.host.checkpoint import Checkpointer
from mjxher.host.grid import SweepConfig, parse_grid
from mjxher.host.rundir import read_json, refuse_changed_settings, settings_differences
from mjxher.host.tables import history_table, read_table


def _results(directory: Path) -> tuple[Path, list[dict]]:
    return directory / "results.csv", read_table(directory / "results.csv")


@dataclasses.dataclass(frozen=True)
class FolderKind:
    """A run's folder or a sweep's: the word for it, the option that names it, its settings
    file, how its rows are read (the file and its rows) and the columns every version
    wrote in them, which a resume reads (a run's rows have no `run` column: run 0's)."""

    what: str
    flag: str
    settings_file: str
    read_table: Callable[[Path], tuple[Path, list[dict]]]
    columns: tuple[str, ...]


RUN = FolderKind("run", "--run-name", "config.json", history_table,
                 ("epoch", "eval_success_rate"))  # fmt: skip
SWEEP = FolderKind("sweep", "--name", "sweep.json", _results,
                   ("run", "epoch", "eval_success_rate"))  # fmt: skip


@dataclasses.dataclass(frozen=True)
class ProgramOnDisk:
    """A program as its folder holds it: its runs (by index), its padding, its checkpoints."""

    indices: list[int]
    padded: int
    checkpoints: Path


def check_resume(directory: Path, kind: FolderKind, sweep: SweepConfig,
                 programs: list[ProgramOnDisk], settings: list[dict]) -> list[dict]:  # fmt: skip
    """The rows of an earlier, stopped run of this run or sweep (none for a new one).
    `sweep`: the sweep, or a single run as a sweep of one; `settings`: its runs'."""
    stored = read_json(directory / kind.settings_file)
    if stored is not None:
        _refuse_other_settings(directory, kind, stored, sweep, settings)
    table, rows = kind.read_table(directory)
    lacking = [column for column in kind.columns if any(column not in row for row in rows)]
    if lacking:  # another program's table, or one edited: no epoch of it can be resumed
        raise ConfigError(
            f"{table} is not mjxher's: its rows lack {', '.join(lacking)}; restore it, "
            f"choose another {kind.flag}, or delete {directory} to start over"
        )
    devices = stored.get("devices") if kind is SWEEP and stored is not None else None
    for program in programs:
        if devices and -len(program.indices) % devices != program.padded:
            raise ConfigError(
                f"{directory} was checkpointed with its runs padded for {devices} devices; "
                f"resume it with --devices {devices}"
            )
        own = [row for row in rows if row.get("run", 0) in set(program.indices)]
        if own and not Checkpointer(program.checkpoints).all_steps():
            raise ConfigError(
                f"{directory} holds {max(row['epoch'] for row in own)} finished epochs and no "
                f"checkpoint to resume them from (a {kind.what} with --no-checkpoint, or its "
                f"checkpoints were deleted); choose another {kind.flag}, or delete {directory} "
                "to start over"
            )
    return rows


def _refuse_other_settings(directory: Path, kind: FolderKind, stored: dict, sweep: SweepConfig,
                           settings: list[dict]) -> None:  # fmt: skip
    """A `ConfigError` where the stored settings are not the ones given now: the base
    run's (a swept setting may differ from it), and a sweep's grid and seeds."""
    base, grid = (stored["base"], stored.get("grid", ())) if kind is SWEEP else (stored, ())
    swept = (*parse_grid(sweep.grid), *parse_grid(tuple(grid)))
    differences = settings_differences(base, sweep.base, swept)
    refuse_changed_settings(directory, differences, kind.flag, what=kind.what)
    if kind is SWEEP and stored["runs"] != json.loads(json.dumps(settings)):
        raise ConfigError(
            f"{directory} holds a different sweep (--grid {' '.join(grid) or '-'}, --seeds "
            f"{stored.get('seeds')}: {len(stored['runs'])} runs; this one "
            f"{' '.join(sweep.grid) or '-'}, --seeds {sweep.seeds}: {len(settings)} runs); "
            "choose another --name, or delete that directory to start over"
        )
