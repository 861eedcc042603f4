"""The throughput targets, met or not, read from the files that `reproduce.sh targets` wrote.

    python -m benchmarks.targets OUT_DIR
    python -m benchmarks.targets OUT_DIR --sweep other/precision-bfloat16.json

Prints one Markdown row per target: the figure, and whether it meets the target. A
target whose file is missing (a step that was cut off) is "not measured", never a guess.
The files' own device and commit head the table: the targets name an H100.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import tyro

from mjxher.core.config import TrainConfig
from mjxher.host.tables import read_history, summarize

REPORT_RUN_S = 60.0  # training seconds of one report-protocol run ...
REPORT_EPOCHS = TrainConfig().epochs  # ... of the report's 40 epochs
STEP_MS = 0.4  # one batched env step ...
STEP_BATCHES = (16, 8192)  # ... of this many envs, both ends included
SWEEP_RUNS = 512
SWEEP_UPDATES_PER_S = 50_000.0  # summed over the sweep's runs
LARGEST_STEPS_PER_S = 10e6  # env steps/s at the largest batch
PEER = "brax-reacher"


@dataclasses.dataclass(frozen=True)
class Args:
    out_dir: tyro.conf.Positional[Path]
    """The OUT_DIR that `bash benchmarks/reproduce.sh targets OUT_DIR` wrote."""
    report: Path = Path("target-report")
    """The report run's directory (metrics.jsonl, summary.json), relative to OUT_DIR."""
    envstep: Path = Path("target-envstep.json")
    """env_step.py's JSON with the brax peer, relative to OUT_DIR."""
    sweep: Path = Path("target-512-bfloat16.json")
    """train_throughput.py's JSON of the 512 runs, relative to OUT_DIR (or absolute)."""


def _verdict(met: bool | None) -> str:
    return {True: "met", False: "not met", None: "not measured"}[met]


def report_target(run_dir: Path) -> tuple[str, bool | None]:
    """Training seconds of one report run: the sum of its epochs' seconds."""
    epochs = read_history(run_dir)
    if not epochs:
        return f"no finished epoch in {run_dir}", None
    train_s = sum(e["epoch_seconds"] for e in epochs)
    summary = run_dir / "summary.json"
    compile_s = json.loads(summary.read_text())["compile_seconds"] if summary.exists() else None
    compiled = f"{compile_s:.1f} s compiling" if compile_s is not None else "compile not kept"
    success = summarize(epochs)["final_success_rate"]
    figure = (f"{train_s:.1f} s of training for {len(epochs)} epochs, {compiled}, "
              f"{success:.1%} final success")  # fmt: skip
    # a run stopped early is not the report's protocol
    return figure, train_s <= REPORT_RUN_S if len(epochs) == REPORT_EPOCHS else None


def step_targets(rows: list[dict]) -> list[tuple[str, str, bool | None]]:
    """The env step's latency, its speed against the peer at each batch, and its speed at
    the largest batch."""
    ours = {r["batch"]: r for r in rows if r["env"] != PEER}
    peer = {r["batch"]: r for r in rows if r["env"] == PEER}
    if not ours:
        return [(t, "no rows of ours", None) for t in ("step", "peer", "largest")]
    env = next(iter(ours.values()))["env"]
    in_range = [b for b in sorted(ours) if STEP_BATCHES[0] <= b <= STEP_BATCHES[1]]
    if in_range:
        slowest = max(ours[b]["ms_per_batched_step"] for b in in_range)
        step = (f"{env}: at most {slowest:.4g} ms over batches {in_range}", slowest <= STEP_MS)
    else:
        step = (f"{env}: no batch in {STEP_BATCHES}", None)
    both = sorted(set(ours) & set(peer))
    ratios = [ours[b]["steps_per_s"] / peer[b]["steps_per_s"] for b in both]
    if ratios:
        # slower anywhere fails; faster where measured passes only if measured everywhere
        peer_met = False if min(ratios) < 1.0 else (True if both == sorted(ours) else None)
        peer_figure = (f"{min(ratios):.3g} to {max(ratios):.3g} times {PEER}'s steps/s "
                       f"over batches {both}")  # fmt: skip
    else:
        peer_met, peer_figure = None, f"no {PEER} rows"
    largest = max(ours)
    largest_s = ours[largest]["steps_per_s"]
    return [
        ("step", *step),
        ("peer", peer_figure, peer_met),
        ("largest", f"{largest_s:,.0f} steps/s at {largest:,} envs",
         largest_s >= LARGEST_STEPS_PER_S),
    ]  # fmt: skip


def sweep_target(path: Path) -> tuple[str, bool | None]:
    """Summed updates/s of the sweep's row with 512 runs."""
    if not path.exists():
        return f"no {path}", None
    rows = [r for r in json.loads(path.read_text())["rows"] if r["runs"] == SWEEP_RUNS]
    if not rows:
        return f"no row with {SWEEP_RUNS} runs in {path}", None
    row = rows[0]
    figure = f"{row['updates_per_s']:,.0f} updates/s summed, {row['success_mean']:.1%} mean success"
    return figure, row["updates_per_s"] >= SWEEP_UPDATES_PER_S


def _provenance(*paths: Path) -> str:
    """Device, jax and commit of each file that has them (a benchmark's `meta`, a run's
    summary.json)."""
    seen = []
    for path in paths:
        if path.exists():
            data = json.loads(path.read_text())
            meta = data.get("meta", data)
            seen.append(f"{meta['device']}, jax {meta['jax']}, commit {meta['commit']} ({path})")
    return "; ".join(seen) or "no files with device facts"


def main(args: Args) -> None:
    if not args.out_dir.is_dir():
        raise SystemExit(f"error: {args.out_dir} is not a directory (give reproduce.sh's OUT_DIR)")
    envstep = args.out_dir / args.envstep
    sweep = args.out_dir / args.sweep
    rows = json.loads(envstep.read_text())["rows"] if envstep.exists() else []
    steps = {name: (figure, met) for name, figure, met in step_targets(rows)}
    targets = [
        (f"one report run in at most {REPORT_RUN_S:.0f} s of training",
         *report_target(args.out_dir / args.report)),
        (f"a batched step of {STEP_BATCHES[0]}-{STEP_BATCHES[1]:,} envs in at most "
         f"{STEP_MS} ms", *steps["step"]),
        (f"{SWEEP_RUNS} runs at {SWEEP_UPDATES_PER_S:,.0f} updates/s or more, summed",
         *sweep_target(sweep)),
        (f"at least {PEER}'s steps/s at every batch", *steps["peer"]),
        (f"{LARGEST_STEPS_PER_S / 1e6:.0f} M steps/s or more at the largest batch",
         *steps["largest"]),
    ]  # fmt: skip
    print(_provenance(args.out_dir / args.report / "summary.json", envstep, sweep))
    print()
    print("| target | figure | verdict |")
    print("|---|---|---|")
    for target, figure, met in targets:
        print(f"| {target} | {figure} | {_verdict(met)} |")


if __name__ == "__main__":
    main(tyro.cli(Args))
