"""Shared helpers of the benchmarks: timing, device facts, output files."""

from __future__ import annotations

import json
import time
from pathlib import Path

import jax


def time_compiled(fn, *args, repeats: int = 5) -> float:
    """Median wall seconds of `fn(*args)` after one warm-up call, waiting for the device."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def peak_memory_bytes() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def write_results(path: Path, rows: list[dict], columns: list[str], meta: dict) -> None:
    """JSON with every row and the device facts, and a Markdown table beside it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.with_suffix(".json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    lines = [
        f"{meta['device']} ({meta['platform']}), jax {meta['jax']}, commit {meta['commit']}, "
        f"{meta['date']}",
        "",
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
    ]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row.get(c)) for c in columns) + " |")
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:,.4g}" if abs(value) < 1000 else f"{value:,.0f}"
    return str(value)
