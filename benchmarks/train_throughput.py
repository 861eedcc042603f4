"""Training throughput against the number of vmapped runs R: one sweep program per R.

    python -m benchmarks.train_throughput --runs 1 8 32 128 --epochs 1 --out runs/benchmarks/train

Prints and writes (JSON + Markdown) compile seconds, seconds per epoch, summed
updates/s and env steps/s, the projected seconds of a 40-epoch report run, and the
peak device memory. Settings are the report's unless overridden with `--base.*`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import time
from pathlib import Path

import jax
import tyro

from benchmarks.common import peak_memory_bytes, write_results
from mjxher.core.config import TrainConfig
from mjxher.host.grid import SweepConfig, expand
from mjxher.host.options import CLI_HELP
from mjxher.host.programs import Program
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    base: TrainConfig = TrainConfig()
    """The run that is replicated R times (seeds 0..R-1)."""
    runs: tuple[int, ...] = (1, 8, 32, 128, 512)
    """Numbers of vmapped runs."""
    epochs: int = 2
    """Timed epochs per R (after one untimed warm-up epoch)."""
    compile_threads: int = 1
    """Programs compiled side by side (all of them compile before the first is timed);
    above 1, each compile time includes waiting for the others."""
    out: Path = Path("runs/benchmarks/train_throughput")
    """Output path stem (.json and .md are written)."""


def compile_all(programs: list[Program], threads: int) -> tuple[list[float], float]:
    """Compile every program from its state's shapes, `threads` at a time.

    XLA compiles with the GIL released, so on a many-core host the programs of all R
    compile side by side; each one's seconds then include waiting for the others."""

    def one(program):
        start = time.perf_counter()
        program.compile(program.state_shape)
        return time.perf_counter() - start

    start = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        seconds = list(pool.map(one, programs))
    return seconds, time.perf_counter() - start


def measure(base: TrainConfig, program: Program, plan: dict, epochs: int) -> dict:
    runs = len(program.runs)
    state = program.init()
    state, _ = program.epoch(state)  # warm-up
    start = time.perf_counter()
    for _ in range(epochs):
        state, metrics = program.epoch(state)
    jax.block_until_ready(state)
    seconds = (time.perf_counter() - start) / epochs
    return {
        "runs": runs,
        "seconds_per_epoch": seconds,
        "updates_per_s": runs * base.cycles * base.updates / seconds,
        "env_steps_per_s": runs * base.cycles * base.episodes * base.steps / seconds,
        "report_run_s": seconds * 40,
        "state_mib_per_device": plan["need_bytes"] / 2**20,
        "peak_mib": (peak_memory_bytes() or 0) / 2**20,
        "success_mean": float(metrics["eval_success_rate"].mean()),
    }


def main(args: Args) -> None:
    programs = [Program(expand(SweepConfig(base=args.base, seeds=r))) for r in args.runs]
    plans = [program.check_memory(None) for program in programs]  # stops before any compile
    compile_seconds, compile_wall = compile_all(programs, args.compile_threads)
    print(f"compiled {len(programs)} programs in {compile_wall:.1f} s "
          f"({args.compile_threads} at a time)", flush=True)  # fmt: skip
    rows = []
    columns = ["runs", "seconds_per_epoch", "updates_per_s", "env_steps_per_s", "report_run_s",
               "compile_s", "state_mib_per_device", "peak_mib"]  # fmt: skip
    meta = {**provenance(), "base": {k: str(v) for k, v in dataclasses.asdict(args.base).items()},
            "compile_threads": args.compile_threads, "compile_wall_s": compile_wall}  # fmt: skip
    for program, plan, compile_s in zip(programs, plans, compile_seconds, strict=True):
        rows.append({**measure(args.base, program, plan, args.epochs), "compile_s": compile_s})
        print(rows[-1], flush=True)
        write_results(args.out, rows, columns, meta)  # after each R: a stopped run keeps its rows


if __name__ == "__main__":
    main(tyro.cli(Args, registry=CLI_HELP))
