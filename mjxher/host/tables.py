"""A run's and a sweep's tables: one reader and one writer for metrics.csv and results.csv.

A run writes a row per epoch (metrics.csv, and metrics.jsonl beside it); a sweep a row
per run and epoch, with the run's settings (results.csv); at the end, a summary
(summary.json; a sweep's summary.csv, one row per setup). Every table is written whole
or not at all (`write_table`), and read back as the values it was written from
(`read_table`), whichever program and version wrote it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from pathlib import Path

import numpy as np

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.grid import STATIC, TRACED
from mjxher.host.rundir import write_text

# A table or config written before a setting existed ran that setting at its default.
SETTING_DEFAULTS = {f.name: f.default for f in dataclasses.fields(TrainConfig)
                    if f.name in (*TRACED, *STATIC)}  # fmt: skip
# The columns whose values are not numbers or flags, or are numbers of one kind.
KINDS = {**TRACED, **STATIC, "run": int, "seed": int, "epoch": int}


def write_table(path: Path, rows: list[dict]) -> None:
    """Write `rows` to `path` whole (`rundir.write_text`); the columns are every row's,
    in the order they first appear, a row's missing ones left empty. No rows, no file."""
    if not rows:
        path.unlink(missing_ok=True)
        return
    table = io.StringIO(newline="")
    writer = csv.DictWriter(table, list(dict.fromkeys(name for row in rows for name in row)))
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, table.getvalue())


def read_table(path: Path) -> list[dict]:
    """Every row of a table that `write_table` (or any version of mjxher) wrote, each value
    as it was written: a setting's of its kind, any other a number or a flag; an empty
    cell is a value the row did not have. The settings a results.csv predates are at
    their defaults. A last line cut short (by a killed process) is no row; a row before
    it with too few or many values, or one not of its kind, is a `ConfigError` naming its
    line. No file, no rows.

    A table without an epoch column is none of mjxher's: its rows are read as they are,
    for the caller to refuse in one line by the columns they lack (`check_columns`)."""
    if not path.exists():
        return []
    reader = csv.reader(whole_lines(path))
    header = next(reader, [])
    if "epoch" not in header:
        return [dict(zip(header, map(_number, values), strict=False)) for values in reader]
    # A sweep's table (its runs' settings beside each row) written before a setting
    # existed; a run's has no settings (an old one's `alpha` was the entropy coefficient).
    older = {} if "run" not in header or SETTING_DEFAULTS.keys().isdisjoint(header) else {
        name: value for name, value in SETTING_DEFAULTS.items() if name not in header}  # fmt: skip
    rows = []
    for number, values in enumerate(reader, start=2):
        try:
            row = {name: KINDS.get(name, _number)(value)
                   for name, value in zip(header, values, strict=True) if value != ""}  # fmt: skip
            if any(isinstance(value, str) for name, value in row.items() if name not in KINDS):
                raise ValueError("not a number")
        except ValueError:  # a short row, a value not its kind
            raise ConfigError(f"{path}, line {number}, is damaged; restore it, or delete its "
                              "folder to start over") from None  # fmt: skip
        rows.append({**row, **older})
    return rows


def whole_lines(path: Path) -> list[str]:
    """The lines of a table that a killed process may have cut mid-row: a last line
    without its newline is left out (its last number may be cut short too)."""
    text = path.read_text(errors="replace")
    lines = text.splitlines()
    return lines if text.endswith("\n") else lines[:-1]


def _number(text: str):
    """A cell as the number or flag it was written from (str() of an int, float or bool);
    other text as it is."""
    if text in ("True", "False"):
        return text == "True"
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return text


def check_columns(rows: list[dict], columns: tuple[str, ...], source) -> list[dict]:
    """`rows` as read from `source`, refused in one line where one lacks a column that
    mjxher's metrics.csv or results.csv has."""
    if any(column not in row for row in rows for column in columns):
        raise ConfigError(f"{source} is not mjxher's: its rows lack {', '.join(columns)}")
    return rows


def read_history(run_dir: Path) -> list[dict]:
    """A run's rows, one per finished epoch: metrics.jsonl's (a last line cut short by a
    killed process is not one), or metrics.csv's where that file holds more, as when
    metrics.jsonl was deleted or damaged (both are written together, row by row)."""
    return history_table(run_dir)[1]


def history_table(run_dir: Path) -> tuple[Path, list[dict]]:
    """The file `read_history` reads a run's rows from, and those rows."""
    rows = _jsonl_rows(run_dir / "metrics.jsonl")
    try:
        table = read_table(run_dir / "metrics.csv")
    except ConfigError:  # damaged: metrics.jsonl's rows, where it has any
        if not rows:
            raise
        table = []
    if len(table) > len(rows):
        return run_dir / "metrics.csv", table
    return run_dir / "metrics.jsonl", rows


def _jsonl_rows(path: Path) -> list[dict]:
    rows = []
    if path.exists():
        for line in path.read_text(errors="replace").splitlines():
            try:
                rows.append(json.loads(line))
            except ValueError:
                break
    return rows


def summarize(history: list[dict], target: float = 0.9) -> dict:
    """Final and best success, and the first epoch (1-based) reaching `target`."""
    success = [row["eval_success_rate"] for row in history]
    reached = [row["epoch"] for row in history if row["eval_success_rate"] >= target]
    return {
        "epochs_done": len(history),
        "final_success_rate": success[-1] if success else None,
        "best_success_rate": max(success) if success else None,
        f"first_epoch_success_{int(target * 100)}": reached[0] if reached else None,
    }


def summarize_setups(rows: list[dict], target: float = 0.9) -> list[dict]:
    """Per setup (all settings but the seed): final and best success over seeds, and how
    many of its runs diverged (NaN or Inf; their success counts as measured)."""
    by_run: dict[int, list[dict]] = {}
    for row in rows:
        by_run.setdefault(row["run"], []).append(row)
    setups: dict[tuple, list[list[dict]]] = {}
    for history in by_run.values():
        settings = {k: v for k, v in history[0].items() if k in (*TRACED, *STATIC)}
        setups.setdefault(tuple(settings.items()), []).append(history)
    summary = []
    first_key = f"first_epoch_success_{int(target * 100)}"
    for settings, histories in setups.items():
        runs = [summarize(history, target) for history in histories]
        final = [run["final_success_rate"] for run in runs]
        best = [run["best_success_rate"] for run in runs]
        reached = [run[first_key] for run in runs if run[first_key] is not None]
        summary.append({
            **dict(settings),
            "seeds": len(histories),
            "final_success_mean": float(np.mean(final)),
            "final_success_min": float(np.min(final)),
            "final_success_max": float(np.max(final)),
            "best_success_mean": float(np.mean(best)),
            "best_success_min": float(np.min(best)),
            "best_success_max": float(np.max(best)),
            f"first_epoch_{int(target * 100)}_mean": float(np.mean(reached)) if reached else None,
            f"seeds_reaching_{int(target * 100)}": len(reached),
            "diverged": sum(bool(history[-1].get("diverged")) for history in histories),
        })  # fmt: skip
    return summary
