"""Markdown tables of a finished (or stopped) sweep, for docs/, from the files it wrote.

    python benchmarks/sweep_markdown.py runs/kablation

Prints three tables: each setup's summary over seeds (final and best success, first
epoch at 90%), the mean success rate of each setup per epoch, and each compiled
program's compile time and seconds per epoch. Only the settings that differ between
setups are shown as columns.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from collections import defaultdict
from pathlib import Path

import tyro

from mjxher.sweep_tables import read_rows

SUMMARY_METRICS = ["seeds", "final_success_mean", "final_success_min", "final_success_max",
                   "best_success_mean", "first_epoch_90_mean", "seeds_reaching_90"]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Args:
    sweep_dir: tyro.conf.Positional[Path]
    """A sweep's directory (holds summary.csv, results.csv and timings.json)."""


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def varying_settings(summary: list[dict]) -> list[str]:
    """The setting columns (those before `seeds`) that take more than one value."""
    columns = list(summary[0])
    settings = columns[: columns.index("seeds")]
    return [c for c in settings if len({row[c] for row in summary}) > 1]


def markdown(columns: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(value) for value in row) + " |" for row in rows]
    return "\n".join(lines)


def _number(value: str) -> str:
    return f"{float(value):g}" if value else "-"


def _percent(value: str) -> str:
    return f"{float(value):.1%}" if value else "-"


def summary_table(summary: list[dict], setting_columns: list[str]) -> str:
    columns = setting_columns + SUMMARY_METRICS
    rows = [
        [row[c] for c in setting_columns]
        + [(_percent if "_success_" in c else _number)(row[c]) for c in SUMMARY_METRICS]
        for row in summary
    ]
    return markdown(columns, rows)


def per_epoch_table(results: list[dict], setting_columns: list[str]) -> str:
    """Rows: epochs; columns: setups; cells: mean evaluation success rate over seeds.
    `results` as `read_rows` types them."""
    success = defaultdict(list)
    for row in results:
        setup = " ".join(f"{c}={row[c]}" for c in setting_columns) or "all"
        success[(setup, row["epoch"])].append(row["eval_success_rate"])
    setups = list(dict.fromkeys(setup for setup, _ in success))
    epochs = sorted({epoch for _, epoch in success})
    rows = [[epoch] + [_mean(success.get((setup, epoch))) for setup in setups] for epoch in epochs]
    return markdown(["epoch"] + setups, rows)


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


def main(args: Args) -> None:
    summary = read_csv(args.sweep_dir / "summary.csv")
    results = read_rows(args.sweep_dir / "results.csv")
    timings = json.loads((args.sweep_dir / "timings.json").read_text())
    settings = varying_settings(summary)
    print(summary_table(summary, settings), end="\n\n")
    print(per_epoch_table(results, settings), end="\n\n")
    print(timings_table(timings))


if __name__ == "__main__":
    main(tyro.cli(Args))
