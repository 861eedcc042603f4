"""Figures like the report's (figures 3-5): success rate and return per epoch, one line per
setup, the mean over seeds with a min-max band; or, for an ablation, the success rate at
one epoch against one setting (`--versus k`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import tyro

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.grid import STATIC, TRACED, parse_grid
from mjxher.host.rundir import read_json
from mjxher.host.tables import SETTING_DEFAULTS, check_columns, read_table

SETTINGS = (*TRACED, *STATIC)
# Settings of a folder's base run that no figure tells setups apart by.
UNDRAWN = ("seed", "epochs", "out_dir", "run_name", "checkpoint", "keep_checkpoints")
# The columns a figure reads from each row.
DRAWN = ("epoch", "eval_success_rate", "eval_return")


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
    versus: str | None = None
    """Draw an ablation instead of curves: against this setting (e.g. k), the success rate
    at `--epoch` (left) and its mean over epochs 1 to `--epoch` (right: how soon it was
    learned); one line per other setup, the mean over seeds with its min-max band."""
    epoch: int | None = None
    """The epoch a `--versus` figure reads (default: the last one every run has)."""


def read_epochs(folder: Path) -> list[dict]:
    """Rows (one per run and epoch, with the run's settings) of a run or sweep folder."""
    if (folder / "results.csv").exists():
        rows = check_columns(
            read_table(folder / "results.csv"), ("run", *DRAWN), folder / "results.csv"
        )
        base = _base(read_json(folder / "sweep.json", hint="").get("base", {}))
        return [{**row, "run": f"{folder}:{row['run']}", "base": base} for row in rows]
    if (folder / "metrics.csv").exists() and (folder / "config.json").exists():
        settings = read_json(folder / "config.json", hint="")
        rows = check_columns(read_table(folder / "metrics.csv"), DRAWN, folder / "metrics.csv")
        return [{**{n: settings.get(n, SETTING_DEFAULTS[n]) for n in SETTINGS},
                 "seed": settings.get("seed"), "base": _base(settings),
                 **row, "run": str(folder)} for row in rows]  # fmt: skip
    raise ConfigError(f"{folder} holds no results.csv (a sweep) or metrics.csv (a run)")


def _base(config: dict) -> dict:
    """The settings of a folder's runs that results.csv has no column for (weight_init,
    hidden_sizes, ...): folders that differ in one are different setups."""
    fields = [f for f in dataclasses.fields(TrainConfig) if f.name not in (*SETTINGS, *UNDRAWN)]
    # a folder written before a setting existed ran it at its default
    return {f.name: json.dumps(config.get(f.name, f.default)) for f in fields}


def setups(
    rows: list[dict], label_by: tuple[str, ...], leave_out: tuple[str, ...] = ()
) -> dict[str, dict[str, list[dict]]]:
    """`{legend label: {run: its rows}}`, a setup being the runs that differ only in seed
    (and in the settings of `leave_out`, which the default labels leave out)."""
    names = label_by or tuple(
        name for name in SETTINGS
        if name not in leave_out and len({str(row.get(name)) for row in rows}) > 1
    )  # fmt: skip
    unknown = [name for name in names if name not in SETTINGS]
    if unknown:
        raise ConfigError(f"--label-by {', '.join(unknown)}: not settings; choose from "
                          f"{', '.join(SETTINGS)}")  # fmt: skip
    # Settings that differ between the folders' base runs always name a setup: runs of a
    # sweep with Glorot weights and one without must never be drawn as one.
    bases = [row.get("base", {}) for row in rows]
    others = sorted({k for b in bases for k in b if len({x.get(k) for x in bases}) > 1})
    grouped: dict[str, dict[str, list[dict]]] = {}
    for row in rows:
        named = [f"{name}={row.get(name)}" for name in names]
        named += [f"{name}={row.get('base', {}).get(name, '').strip('"')}" for name in others]
        label = ", ".join(named) or "all runs"
        grouped.setdefault(label, {}).setdefault(row["run"], []).append(row)
    return grouped


def band(runs: dict[str, list[dict]], column: str):
    """Epochs and the mean, min and max over runs of `column`, over the epochs all runs have."""
    series = [{row["epoch"]: row[column] for row in history} for history in runs.values()]
    epochs = sorted(set.intersection(*(set(s) for s in series)))
    values = np.array([[s[e] for e in epochs] for s in series])
    return np.array(epochs), values.mean(0), values.min(0), values.max(0)


def ablation(rows: list[dict], versus: str, label_by: tuple[str, ...], epoch: int | None):
    """`{label: {value of versus: [(success at epoch, mean success over epochs 1..epoch)
    per run]}}` and the epoch read (default: the last one every run has)."""
    if versus not in SETTINGS:
        raise ConfigError(f"--versus {versus}: not a setting; choose from {', '.join(SETTINGS)}")
    if versus in label_by:
        raise ConfigError(f"--versus {versus} is the x axis; leave it out of --label-by")
    grouped = setups(rows, label_by, leave_out=(versus,))
    common = min(len(history) for runs in grouped.values() for history in runs.values())
    epoch = common if epoch is None else epoch
    if not 1 <= epoch <= common:
        raise ConfigError(f"--epoch {epoch}: every run has epochs 1 to {common}")
    points: dict[str, dict] = {}
    for label, runs in grouped.items():
        for history in runs.values():
            by_epoch = sorted(history, key=lambda row: row["epoch"])
            success = [row["eval_success_rate"] for row in by_epoch]
            point = (success[epoch - 1], float(np.mean(success[:epoch])))
            points.setdefault(label, {}).setdefault(history[0].get(versus), []).append(point)
    return points, epoch


def seeds_label(counts: str) -> str:
    """The legend's count: 1 seed, 5 seeds, 4/5 seeds (values of a setup's seed counts)."""
    return f"{counts} seed" if counts == "1" else f"{counts} seeds"


def draw_curves(axes, grouped: dict[str, dict[str, list[dict]]]) -> None:
    """Success rate and return per epoch, one line and band per setup."""
    from matplotlib.ticker import MaxNLocator

    panels = (("eval_success_rate", "success rate", 100.0), ("eval_return", "average return", 1))
    for label, runs in grouped.items():
        for axis, (column, _, scale) in zip(axes, panels, strict=True):
            epochs, mean, low, high = band(runs, column)
            legend = f"{label} ({seeds_label(str(len(runs)))})"
            (line,) = axis.plot(epochs, mean * scale, label=legend)
            axis.fill_between(epochs, low * scale, high * scale, alpha=0.2, color=line.get_color())
    for axis, (_, name, scale) in zip(axes, panels, strict=True):
        axis.set_xlabel("epoch")
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))  # no epoch 2.5
        axis.set_ylabel(name + (" (%)" if scale == 100.0 else ""))
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)


def draw_ablation(axes, points: dict[str, dict], epoch: int, versus: str) -> None:
    """The success rate at `epoch` and its mean over epochs 1..epoch against `versus`, one
    line and band per label; the values evenly spaced (k = 1, 2, 4, 8 or strategies)."""
    values = sorted({value for by_value in points.values() for value in by_value}, key=str)
    if all(isinstance(value, int | float) for value in values):
        values.sort()
    panels = (f"success rate at epoch {epoch} (%)", f"mean success rate, epochs 1-{epoch} (%)")
    for label, by_value in points.items():
        mine = [value for value in values if value in by_value]
        x = [values.index(value) for value in mine]
        per_value = [100 * np.array(by_value[value]) for value in mine]  # (seeds, 2) each
        seeds = "/".join(str(n) for n in sorted({len(runs) for runs in per_value}))
        style = {"marker": "o"}
        if len(mine) == 1 < len(values):  # a setup without this setting (final's k): a level
            x, per_value, style = [0, len(values) - 1], per_value * 2, {"linestyle": "--"}
        for panel, axis in enumerate(axes):
            mean = [runs[:, panel].mean() for runs in per_value]
            (line,) = axis.plot(x, mean, **style, label=f"{label} ({seeds_label(seeds)})")
            low, high = ([f(runs[:, panel]) for runs in per_value] for f in (np.min, np.max))
            axis.fill_between(x, low, high, alpha=0.2, color=line.get_color())
    for axis, name in zip(axes, panels, strict=True):
        axis.set_xticks(range(len(values)), [str(value) for value in values])
        axis.set_xlabel(versus)
        axis.set_ylabel(name)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)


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
    out = Path(config.out)
    if out.parent and not out.parent.exists():
        raise ConfigError(f"--out {out}: folder {out.parent} does not exist")
    if config.epoch is not None and not config.versus:
        raise ConfigError("--epoch picks the epoch of a --versus figure; give --versus too")
    if config.versus:  # checked before a figure is opened
        points = ablation(rows, config.versus, config.label_by, config.epoch)
    else:
        grouped = setups(rows, config.label_by)
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    if config.versus:
        draw_ablation(axes, *points, config.versus)
    else:
        draw_curves(axes, grouped)
    figure.suptitle(config.title or ", ".join(Path(d).name for d in config.dirs), fontsize=10)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
