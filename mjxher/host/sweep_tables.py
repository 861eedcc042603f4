"""A sweep's tidy tables: run × epoch rows in results.csv, and the summary per setup."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path

import numpy as np

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.grid import STATIC, TRACED
from mjxher.host.rundir import summarize, whole_lines

# A table or config written before a setting existed ran that setting at its default.
SETTING_DEFAULTS = {f.name: f.default for f in dataclasses.fields(TrainConfig)
                    if f.name in (*TRACED, *STATIC)}  # fmt: skip


def read_rows(path: Path) -> list[dict]:
    """Every row of a results.csv (or a run's metrics.csv), typed as it was written (a
    stopped sweep's, say); the settings a results.csv predates, at their defaults."""
    kinds = {**TRACED, **STATIC, "run": int, "seed": int, "epoch": int,
             "diverged": lambda text: text == "True"}  # fmt: skip
    rows = []
    reader = csv.DictReader(whole_lines(path))
    header = reader.fieldnames or []
    older = {} if SETTING_DEFAULTS.keys().isdisjoint(header) else {
        name: value for name, value in SETTING_DEFAULTS.items() if name not in header}  # fmt: skip
    for number, row in enumerate(reader, start=2):
        try:
            typed = {name: kinds.get(name, float)(value) for name, value in row.items()}
        except (TypeError, ValueError, AttributeError):  # a short row, a value not its kind
            raise ConfigError(f"{path}, line {number}, is damaged; restore it, or delete its "
                              "folder to start over") from None  # fmt: skip
        rows.append({**typed, **older})
    return rows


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


def write_csv(path: Path, rows: list[dict]) -> None:
    """Write `rows` to `path` whole (a temporary file, then an atomic rename); the columns
    are every row's, in the order they first appear."""
    if not rows:
        return
    columns = list(dict.fromkeys(name for row in rows for name in row))
    temporary = path.with_name(f".{path.name}.tmp")
    with open(temporary, "w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(temporary, path)
