"""The SB3 peer (benchmarks/sb3_peer.py) beside our SAC sparse without HER, epoch by epoch.

    python benchmarks/sb3_peer_compare.py results/cpu-71189af-sb3-peer \
        results/h100-a3ec1f7-experiments/exp1_panda_report-none \
        results/h200-e28069d-exp1-panda/exp1_panda_report-none --figure docs/figures/peer.png

Prints a markdown table of the evaluation success per epoch (mean, min and max over
seeds, in %) of each, and draws them against epoch (mean and min-max band). Ours is read
from each sweep's results.csv (labelled by the folder above it), its rows with reward
sparse and strategy none.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import tyro


@dataclasses.dataclass(frozen=True)
class Args:
    peer: tyro.conf.Positional[Path]
    """The SB3 peer's folder (results.csv)."""
    ours: tyro.conf.Positional[tuple[Path, ...]]
    """Our sweeps' folders (results.csv with reward, strategy, seed, epoch columns)."""
    figure: Path | None = None
    """Where to draw the figure (PNG); none if not given."""
    caption: str = ""
    """A line under the figure's title (device, commit, versions)."""
    epochs: int = 0
    """Show epochs up to this one (0: as many as the peer has)."""


def by_epoch(rows: list[dict]) -> dict[int, np.ndarray]:
    """Success (share) per epoch, one entry per seed, in seed order."""
    table: dict[int, dict[int, float]] = {}
    for row in rows:
        table.setdefault(int(row["epoch"]), {})[int(row["seed"])] = float(row["eval_success_rate"])
    return {e: np.array([s[k] for k in sorted(s)]) for e, s in sorted(table.items())}


def read(path: Path, **select: str) -> list[dict]:
    with (path / "results.csv").open() as f:
        return [r for r in csv.DictReader(f) if all(r[k] == v for k, v in select.items())]


def main(args: Args) -> None:
    systems = {"SB3 SAC, panda-gym PandaReach-v3": by_epoch(read(args.peer))}
    for folder in args.ours:
        name = f"mjxher SAC, MJX panda-reach ({folder.resolve().parent.name})"
        systems[name] = by_epoch(read(folder, reward="sparse", strategy="none"))
    last = args.epochs or max(systems["SB3 SAC, panda-gym PandaReach-v3"])
    seeds = {name: max(len(v) for v in d.values()) for name, d in systems.items()}
    print("| epoch | " + " | ".join(f"{n}, {seeds[n]} seeds" for n in systems) + " |")
    print("| --- " * (len(systems) + 1) + "|")
    for epoch in range(1, last + 1):
        cells = []
        for name, d in systems.items():
            v = d.get(epoch)
            cells.append("-" if v is None else
                         f"{100 * v.mean():.1f} ({100 * v.min():.1f}-{100 * v.max():.1f})"
                         + ("" if len(v) == seeds[name] else f", {len(v)} seeds"))  # fmt: skip
        print(f"| {epoch} | " + " | ".join(cells) + " |")
    if args.figure is None:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, d in systems.items():
        epochs = [e for e in d if e <= last]
        v = [d[e] for e in epochs]
        mean = 100 * np.array([x.mean() for x in v])
        ax.plot(epochs, mean, marker="o", label=f"{name}, {seeds[name]} seeds")
        ax.fill_between(epochs, [100 * x.min() for x in v], [100 * x.max() for x in v], alpha=0.2)
    ax.axhline(
        16.2, color="grey", ls="--", lw=1, label="the report's SAC sparse at its best, 16.2%"
    )
    ax.set_xlabel("epoch (50 cycles of 16 episodes x 50 steps, 40 updates each)")
    ax.set_ylabel("evaluation success (%)")
    ax.set_ylim(-2, 102)
    ax.set_title("SAC without HER, sparse Panda reach: mean and min-max over seeds", fontsize=10)
    if args.caption:
        fig.text(0.5, 0.005, args.caption, ha="center", va="bottom", fontsize=6.5, wrap=True)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120)


if __name__ == "__main__":
    main(tyro.cli(Args))
