"""Figures like the report's (figures 3-5): success rate and return per epoch, one line per
setup, the mean over seeds with a min-max band."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import tyro

from mjxher.config import ConfigError
from mjxher.grid import STATIC, TRACED, parse_grid
from mjxher.sweep_tables import read_rows

SETTINGS = (*TRACED, *STATIC)


@dataclasses.dataclass(frozen=True)
class PlotConfig:
    """Plot the epochs of run folders (metrics.csv) and sweep folders (results.csv)."""

    dirs: tyro.conf.Positional[tuple[Path, ...]]
    """Run or sweep folders; their setups are drawn together."""
    out: Path = Path("figure.png")
    """The PNG file to write."""
    title: str | None = None
    """Figure title (default: the folders' names)."""
    label_by: tuple[str, ...] = ()
    """Settings that name a setup in the legend (default: those that differ between setups)."""
    select: tuple[str, ...] = ()
    """Only the runs with these settings, as name=v1,v2,... (a sweep grid's syntax)."""


def read_epochs(folder: Path) -> list[dict]:
    """Rows (one per run and epoch, with the run's settings) of a run or sweep folder."""
    if (folder / "results.csv").exists():
        return [
            {**row, "run": f"{folder}:{row['run']}"} for row in read_rows(folder / "results.csv")
        ]
    if (folder / "metrics.csv").exists() and (folder / "config.json").exists():
        settings = json.loads((folder / "config.json").read_text())
        rows = read_rows(folder / "metrics.csv")
        return [{**{n: settings.get(n) for n in SETTINGS}, "seed": settings.get("seed"),
                 **row, "run": str(folder)} for row in rows]  # fmt: skip
    raise ConfigError(f"{folder} holds no results.csv (a sweep) or metrics.csv (a run)")


def setups(rows: list[dict], label_by: tuple[str, ...]) -> dict[str, dict[str, list[dict]]]:
    """`{legend label: {run: its rows}}`, a setup being the runs that differ only in seed."""
    names = label_by or tuple(
        name for name in SETTINGS if len({str(row.get(name)) for row in rows}) > 1
    )
    unknown = [name for name in names if name not in SETTINGS]
    if unknown:
        raise ConfigError(f"--label-by {', '.join(unknown)}: not settings; choose from "
                          f"{', '.join(SETTINGS)}")  # fmt: skip
    grouped: dict[str, dict[str, list[dict]]] = {}
    for row in rows:
        label = ", ".join(f"{name}={row.get(name)}" for name in names) or "all runs"
        grouped.setdefault(label, {}).setdefault(row["run"], []).append(row)
    return grouped


def band(runs: dict[str, list[dict]], column: str):
    """Epochs and the mean, min and max over runs of `column`, over the epochs all runs have."""
    series = [{row["epoch"]: row[column] for row in history} for history in runs.values()]
    epochs = sorted(set.intersection(*(set(s) for s in series)))
    values = np.array([[s[e] for e in epochs] for s in series])
    return np.array(epochs), values.mean(0), values.min(0), values.max(0)


def plot(config: PlotConfig) -> Path:
    """Write the figure; returns its path."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    if not config.dirs:
        raise ConfigError("give at least one run or sweep folder")
    rows = [row for folder in config.dirs for row in read_epochs(Path(folder))]
    for name, values in parse_grid(config.select).items():
        rows = [row for row in rows if row.get(name) in values]
    if not rows:
        raise ConfigError(f"{', '.join(map(str, config.dirs))}: no finished epochs to plot")
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    panels = (("eval_success_rate", "success rate", 100.0), ("eval_return", "average return", 1))
    for label, runs in setups(rows, config.label_by).items():
        for axis, (column, _, scale) in zip(axes, panels, strict=True):
            epochs, mean, low, high = band(runs, column)
            (line,) = axis.plot(epochs, mean * scale, label=f"{label} ({len(runs)} seeds)")
            axis.fill_between(epochs, low * scale, high * scale, alpha=0.2, color=line.get_color())
    for axis, (_, name, scale) in zip(axes, panels, strict=True):
        axis.set_xlabel("epoch")
        axis.set_ylabel(name + (" (%)" if scale == 100.0 else ""))
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.suptitle(config.title or ", ".join(Path(d).name for d in config.dirs), fontsize=10)
    out = Path(config.out)
    if out.parent and not out.parent.exists():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
