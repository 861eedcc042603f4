"""Markdown tables of a finished (or stopped) sweep, for docs/, from the files it wrote.

    python -m benchmarks.sweep_markdown runs/kablation
    python -m benchmarks.sweep_markdown runs/exp2_reacher_report-*   # one experiment's parts

Prints three tables: each setup's summary over seeds (final and best success, first
epoch at 90%), the mean success rate of each setup per epoch, and each compiled
program's compile time and seconds per epoch (`--per-seed`: also every seed's success
rate per setup and epoch). Only the settings that differ between
setups are shown as columns. The summary is computed from results.csv as the sweep
computes summary.csv, so a sweep killed before writing its summary still has one.
Several folders (one experiment run as several sweeps) are read as one sweep.
"""

from __future__ import annotations

import dataclasses
import json
from collections import defaultdict
from pathlib import Path

import tyro

from mjxher.host.tables import read_table, summarize_setups

SUMMARY_METRICS = ["seeds", "final_success_mean", "final_success_min", "final_success_max",
                   "best_success_mean", "first_epoch_90_mean", "seeds_reaching_90"]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Args:
    sweep_dirs: tyro.conf.Positional[tuple[Path, ...]]
    """Sweep directories (each holds results.csv and, once it ended, timings.json)."""
    per_seed: bool = False
    """Also print every seed's success rate per setup and epoch, with the epoch's seconds."""


def varying_settings(summary: list[dict]) -> list[str]:
    """The setting columns (those before `seeds`) that take more than one value."""
    columns = list(summary[0])
    settings = columns[: columns.index("seeds")]
    return [c for c in settings if len({row[c] for row in summary}) > 1]


def markdown(columns: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(value) for value in row) + " |" for row in rows]
    return "\n".join(lines)


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:g}"


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{value:.1%}"


def summary_table(summary: list[dict], setting_columns: list[str]) -> str:
    columns = setting_columns + SUMMARY_METRICS
    rows = [
        [row[c] for c in setting_columns]
        + [(_percent if "_success_" in c else _number)(row[c]) for c in SUMMARY_METRICS]
        for row in summary
    ]
    return markdown(columns, rows)


def by_setup_and_epoch(results: list[dict], setting_columns: list[str]) -> dict:
    """{(setup, epoch): rows in seed order}; a setup is named by its varying settings.
    `results` as `read_table` types them."""
    groups = defaultdict(list)
    for row in sorted(results, key=lambda row: row["seed"]):
        setup = " ".join(f"{c}={row[c]}" for c in setting_columns) or "all"
        groups[(setup, row["epoch"])].append(row)
    return groups


def per_epoch_table(results: list[dict], setting_columns: list[str]) -> str:
    """Rows: epochs; columns: setups; cells: mean evaluation success rate over seeds."""
    groups = by_setup_and_epoch(results, setting_columns)
    setups = list(dict.fromkeys(setup for setup, _ in groups))
    epochs = sorted({epoch for _, epoch in groups})
    rows = [[epoch] + [_mean([r["eval_success_rate"] for r in groups.get((setup, epoch), [])])
                       for setup in setups] for epoch in epochs]  # fmt: skip
    return markdown(["epoch"] + setups, rows)


def per_seed_table(results: list[dict], setting_columns: list[str]) -> str:
    """Rows: setup × epoch; cells: each seed's evaluation success rate, in seed order,
    and the seconds of that epoch (of the program the setup ran in)."""
    groups = by_setup_and_epoch(results, setting_columns)
    seeds = sorted({row["seed"] for row in results})
    rows = [
        [setup, epoch, *(_percent(r["eval_success_rate"]) for r in group)]
        + [f"{group[0]['epoch_seconds']:.2f}"]
        for (setup, epoch), group in groups.items()
    ]
    return markdown(["setup", "epoch"] + [f"seed {seed}" for seed in seeds] + ["s"], rows)


def _mean(values: list[float] | None) -> str:
    return f"{sum(values) / len(values):.1%}" if values else "-"


def timings_table(timings: list[dict]) -> str:
    columns = ["program", "runs", "compile_s", "epochs_trained", "seconds_per_epoch", "train_s"]
    # an insert-mode program's key ends with its strategy and k (an int)
    rows = [[" ".join(map(str, t["program"]))] + [_round(t[c]) for c in columns[1:]]
            for t in timings]  # fmt: skip
    return markdown(columns, rows)


def _round(value) -> str:
    return "-" if value is None else f"{value:.2f}" if isinstance(value, float) else str(value)


def read_sweeps(folders: tuple[Path, ...]) -> tuple[list[dict], list[dict]]:
    """The rows and program timings of one or more sweep folders, run ids kept distinct."""
    results, timings = [], []
    for folder in folders:
        path = folder / "results.csv"
        if not path.exists():
            raise SystemExit(f"{path} not found: no epoch of this sweep has finished")
        results += [{**row, "run": f"{folder.name}:{row['run']}"} for row in read_table(path)]
        if (folder / "timings.json").exists():
            timings += json.loads((folder / "timings.json").read_text())
        else:
            print(f"(no timings.json in {folder}: the sweep was killed before writing it)")
    return results, timings


def main(args: Args) -> None:
    results, timings = read_sweeps(args.sweep_dirs)
    summary = summarize_setups(results)
    settings = varying_settings(summary)
    print(summary_table(summary, settings), end="\n\n")
    print(per_epoch_table(results, settings), end="\n\n")
    if args.per_seed:
        print(per_seed_table(results, settings), end="\n\n")
    if timings:
        print(timings_table(timings))


if __name__ == "__main__":
    main(tyro.cli(Args))
