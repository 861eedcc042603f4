"""Interval estimates of a (merged) sweep's setups: the interquartile mean (IQM) over seeds
and its 95% bootstrap confidence interval, by rliable (`pip install -e ".[study]" -c
constraints.txt`), instead of a mean and a min-max band.

    python -m benchmarks.intervals runs/kstudy-push          # the markdown table
    python -m benchmarks.intervals runs/kstudy-push --curves curves.png --versus-k k.png

Per setup (the settings that differ between setups, e.g. strategy and k), of each run:
(a) its mean success rate over epochs 1 to E and (b) the first epoch at which its success
rate reaches 90% (`--target`). E is the last epoch every run has (a study merged from
parts cut short reads the epochs all of them trained; the table's first line says E).
A run that never reaches the target within E epochs counts as reaching it at E + 1 (a
censored value: the IQM is then a lower bound on the true epoch), and the table also
gives the share of runs that reach it. The CI is rliable's stratified percentile
bootstrap over runs (`get_interval_estimates`) of `metrics.aggregate_iqm` (scipy's 25%
trimmed mean: with fewer than 4 seeds it trims nothing and is the mean, and with 3 seeds
its bootstrap takes at most 10 distinct values: wide, coarse intervals). Several folders
are read as one sweep, as by sweep_markdown.py.

`--curves` draws success against epoch per setup (IQM line, CI band); `--versus-k` the two
aggregates against k, one line per strategy with its CI as error bars (a strategy
without k, none or final, as a dashed level with its band across the axis).
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import tyro

from benchmarks.sweep_markdown import markdown, varying_settings
from mjxher.host.grid import STATIC, TRACED
from mjxher.host.tables import read_table, summarize_setups

PIP_LINE = "pip install -e '.[study]' -c constraints.txt"


@dataclasses.dataclass(frozen=True)
class Args:
    sweep_dirs: tyro.conf.Positional[tuple[Path, ...]]
    """Sweep folders (a merged study, or its parts read as one sweep)."""
    target: float = 0.9
    """The success rate whose first epoch is measured."""
    reps: int = 10_000
    """Bootstrap resamples per estimate."""
    seed: int = 0
    """The bootstrap's random seed (the same seed, the same intervals)."""
    curves: Path | None = None
    """Also write this PNG: success rate against epoch per setup, IQM and 95% CI band."""
    versus_k: Path | None = None
    """Also write this PNG: both aggregates against k per strategy, IQM and 95% CI."""


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError:
        message = f"error: interval estimates need rliable (the study extra): {PIP_LINE}"
        raise SystemExit(message) from None
    return library, metrics


@dataclasses.dataclass
class Setup:
    label: str  # its varying settings, e.g. "strategy=future k=4"
    settings: dict  # every setting but the seed
    success: np.ndarray  # (runs, E): each run's success rate in epochs 1..E

    def mean_success(self) -> np.ndarray:  # (runs,)
        return self.success.mean(axis=1)

    def first_epoch(self, target: float) -> np.ndarray:  # (runs,), E + 1 where never
        reached = self.success >= target
        return np.where(reached.any(axis=1), reached.argmax(axis=1) + 1, reached.shape[1] + 1)


def setups_of(results: list[dict]) -> tuple[list[Setup], int, list[str]]:
    """The setups (in the order they first appear), the epochs E every run has, and the
    varying settings that name the setups."""
    settings_names = (*TRACED, *STATIC)
    names = varying_settings(summarize_setups(results))
    by_run: dict = {}
    for row in results:
        by_run.setdefault(row["run"], {})[row["epoch"]] = row["eval_success_rate"]
    epochs = min(max(history) for history in by_run.values())
    missing = [run for run, history in by_run.items() if set(range(1, epochs + 1)) - set(history)]
    if missing:
        raise SystemExit(f"error: runs {missing} lack some of epochs 1 to {epochs}")
    grouped: dict[tuple, list] = {}
    seen: set = set()
    for row in results:
        if row["run"] in seen:
            continue
        seen.add(row["run"])
        settings = {name: row[name] for name in settings_names if name in row}
        series = [by_run[row["run"]][epoch] for epoch in range(1, epochs + 1)]
        grouped.setdefault(tuple(settings.items()), []).append(series)
    setups = [Setup(" ".join(f"{n}={dict(key)[n]}" for n in names) or "all", dict(key),
                    np.array(series, dtype=float)) for key, series in grouped.items()]  # fmt: skip
    return setups, epochs, names


def _bootstrap(scores: dict[str, np.ndarray], func, reps: int, seed: int):
    """rliable's point estimates and 95% percentile CIs of `func` over runs, by label."""
    library, _ = _rliable()
    # rliable 1.2.0's StratifiedBootstrap draws its resamples from NumPy's global generator
    # (np.random.choice), whatever random_state says: seed that one, and put it back after.
    before = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            # rliable passes random_state on to arch's bootstrap, which arch 7 deprecates
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            return library.get_interval_estimates(
                scores, func, reps=reps, random_state=np.random.RandomState(seed)
            )
    finally:
        np.random.set_state(before)  # noqa: NPY002


def interval_estimates(setups: list[Setup], target: float, reps: int, seed: int) -> list[dict]:
    """Per setup: runs, the IQM and 95% CI of the mean success over epochs and of the first
    epoch reaching `target`, and how many runs reach it."""
    _, metrics = _rliable()

    def iqm(scores):
        return np.array([metrics.aggregate_iqm(scores)])

    mean = _bootstrap({s.label: s.mean_success()[:, None] for s in setups}, iqm, reps, seed)
    first = _bootstrap({s.label: s.first_epoch(target)[:, None] for s in setups}, iqm, reps, seed)
    rows = []
    for setup in setups:
        label = setup.label
        rows.append({
            "setup": label, **setup.settings, "runs": len(setup.success),
            "mean_success_iqm": float(mean[0][label][0]),
            "mean_success_low": float(mean[1][label][0, 0]),
            "mean_success_high": float(mean[1][label][1, 0]),
            "first_epoch_iqm": float(first[0][label][0]),
            "first_epoch_low": float(first[1][label][0, 0]),
            "first_epoch_high": float(first[1][label][1, 0]),
            "reaching": int((setup.success >= target).any(axis=1).sum()),
        })  # fmt: skip
    return rows


def curve_estimates(setups: list[Setup], reps: int, seed: int) -> dict[str, tuple]:
    """Per setup: the IQM over runs of each epoch's success rate, and its 95% CI (2, E)."""
    from scipy.stats import trim_mean  # rliable's dependency

    def per_epoch(scores):  # (runs, E) -> (E,): aggregate_iqm of each epoch, in one call
        return trim_mean(scores, proportiontocut=0.25, axis=0)

    points, intervals = _bootstrap({s.label: s.success for s in setups}, per_epoch, reps, seed)
    return {label: (points[label], intervals[label]) for label in points}


def table(rows: list[dict], names: list[str], epochs: int, target: float) -> str:
    percent = int(target * 100)
    head = (f"IQM over runs [95% bootstrap CI], epochs 1-{epochs}; a run that never reaches "
            f"{percent}% counts as epoch {epochs + 1}")  # fmt: skip
    columns = [*names, "runs", f"mean success, epochs 1-{epochs}", f"first epoch at {percent}%",
               f"runs reaching {percent}%"]  # fmt: skip
    cells = [
        [*(row[n] for n in names), row["runs"],
         f"{row['mean_success_iqm']:.1%} [{row['mean_success_low']:.1%}, "
         f"{row['mean_success_high']:.1%}]",
         f"{row['first_epoch_iqm']:.1f} [{row['first_epoch_low']:.1f}, "
         f"{row['first_epoch_high']:.1f}]",
         f"{row['reaching']}/{row['runs']}"]
        for row in rows
    ]  # fmt: skip
    return head + "\n\n" + markdown(columns, cells)


def draw_curves(path: Path, setups: list[Setup], curves: dict[str, tuple], names: list[str],
                title: str) -> None:  # fmt: skip
    """One panel per strategy where strategies differ (else one), a line per setup."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    by_panel: dict[str, list[Setup]] = {}
    for setup in setups:
        panel = f"strategy={setup.settings['strategy']}" if "strategy" in names else title
        by_panel.setdefault(panel, []).append(setup)
    columns = min(3, len(by_panel))
    rows = -(-len(by_panel) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.5 * columns, 3.4 * rows),
                                sharex=True, sharey=True, constrained_layout=True,
                                squeeze=False)  # fmt: skip
    for axis, (panel, mine) in zip(axes.flat, by_panel.items(), strict=False):
        for setup in mine:
            points, (low, high) = curves[setup.label]
            epochs = np.arange(1, len(points) + 1)
            rest = " ".join(f"{n}={setup.settings[n]}" for n in names if n != "strategy")
            (line,) = axis.plot(epochs, 100 * points, label=f"{rest or 'all'} "
                                f"({len(setup.success)} runs)")  # fmt: skip
            axis.fill_between(epochs, 100 * low, 100 * high, alpha=0.15, color=line.get_color())
        axis.set_title(panel, fontsize=9)
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    for axis in axes.flat[len(by_panel) :]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("epoch")
    for axis in axes[:, 0]:
        axis.set_ylabel("success rate (%)")
    figure.suptitle(f"{title}: IQM over runs, 95% bootstrap CI", fontsize=10)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def draw_versus_k(path: Path, rows: list[dict], epochs: int, target: float, title: str) -> None:
    """The two aggregates against k (evenly spaced), one line per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ks = sorted({row["k"] for row in rows if row["strategy"] not in ("none", "final")})
    strategies = list(dict.fromkeys(row["strategy"] for row in rows))
    panels = (("mean_success", f"mean success rate, epochs 1-{epochs} (%)", 100),
              ("first_epoch", f"first epoch at {int(target * 100)}% "
                              f"({epochs + 1}: never)", 1))  # fmt: skip
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for strategy in strategies:
        mine = [row for row in rows if row["strategy"] == strategy]
        level = strategy in ("none", "final") or len(ks) < 2  # no k: a level across the axis
        for axis, (name, _, scale) in zip(axes, panels, strict=True):
            values = scale * np.array([row[f"{name}_iqm"] for row in mine])
            low = scale * np.array([row[f"{name}_low"] for row in mine])
            high = scale * np.array([row[f"{name}_high"] for row in mine])
            if level:
                x = [0, max(len(ks) - 1, 1)]
                (line,) = axis.plot(x, [values[0]] * 2, linestyle="--", label=strategy)
                axis.fill_between(x, low[0], high[0], alpha=0.12, color=line.get_color())
                continue
            x = [ks.index(row["k"]) for row in mine]
            axis.errorbar(x, values, yerr=[values - low, high - values], marker="o", capsize=3,
                          label=strategy)  # fmt: skip
    for axis, (_, label, _) in zip(axes, panels, strict=True):
        axis.set_xticks(range(len(ks)), [str(k) for k in ks])
        axis.set_xlabel("k")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.suptitle(f"{title}: IQM over runs, 95% bootstrap CI", fontsize=10)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def read_results(folders: tuple[Path, ...]) -> list[dict]:
    """The results.csv rows of one or more sweep folders, run ids kept distinct."""
    results = []
    for folder in folders:
        path = folder / "results.csv"
        if not path.exists():
            raise SystemExit(f"error: {path} not found: no epoch of this sweep has finished")
        results += [{**row, "run": f"{folder}:{row['run']}"} for row in read_table(path)]
    return results


def main(args: Args) -> None:
    _rliable()  # before any reading: the one line that says how to install it
    results = read_results(args.sweep_dirs)
    setups, epochs, names = setups_of(results)
    rows = interval_estimates(setups, args.target, args.reps, args.seed)
    print(table(rows, names, epochs, args.target))
    title = ", ".join(folder.name for folder in args.sweep_dirs)
    if args.curves:
        curves = curve_estimates(setups, args.reps, args.seed)
        draw_curves(args.curves, setups, curves, names, title)
        print(f"wrote {args.curves}")
    if args.versus_k:
        if "k" not in names or "strategy" not in names:
            raise SystemExit("error: --versus-k needs setups that differ in strategy and k")
        draw_versus_k(args.versus_k, rows, epochs, args.target, title)
        print(f"wrote {args.versus_k}")


if __name__ == "__main__":
    main(tyro.cli(Args))
