"""Shared helpers of the benchmarks: timing, device facts, output files."""

from __future__ import annotations

import json
import time
from pathlib import Path

import envs  # noqa: F401  (first: it keeps MJX's "Failed to import warp" line quiet)

# isort: split
import jax
import numpy as np
from mujoco import mjx

from envs import make_env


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


def rollout_tasks(sample, episodes: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """What `sample(key)` draws (goal, object start) for the first `episodes` of an
    object test's 64-episode rollout of PRNGKey(seed), as float64 `[episodes, ...]`."""
    keys = jax.random.split(jax.random.PRNGKey(seed), 64)[:episodes]
    return tuple(np.asarray(x, np.float64) for x in jax.jit(jax.vmap(sample))(keys))


# The MuJoCo solver options a --solver variant may set, with their types.
SOLVER_OPTIONS = {"iterations": int, "ls_iterations": int, "tolerance": float,
                  "ls_tolerance": float}  # fmt: skip


def parse_solver_variant(text: str) -> dict:
    """A --solver variant, `iterations=4,ls_iterations=3`, as {opt field: typed value};
    SystemExit on bad input."""
    variant = {}
    for part in text.split(","):
        name, sep, value = part.partition("=")
        if not sep or name not in SOLVER_OPTIONS:
            raise SystemExit(f"error: --solver {text!r}: expected NAME=VALUE[,NAME=VALUE] "
                             f"with NAME in {', '.join(SOLVER_OPTIONS)}")  # fmt: skip
        try:
            number = SOLVER_OPTIONS[name](value)
        except ValueError:
            raise SystemExit(f"error: --solver {text!r}: {name} must be a number") from None
        if number < 0:
            raise SystemExit(f"error: --solver {text!r}: {name} must be >= 0")
        variant[name] = number
    return variant


def env_with_solver(name: str, variant: dict):
    """A fresh env `name` whose MuJoCo model (C) and MJX model (the one it steps) have
    these opt values."""
    # The closed-form envs keep the MJX model they were derived from but never step it.
    if name.endswith("-analytic"):
        raise SystemExit(f"error: --solver: {name} is closed-form; it has no MuJoCo solver")
    env = make_env(name)
    for option, value in variant.items():
        setattr(env.mj_model.opt, option, value)
    env.model = mjx.put_model(env.mj_model)
    return env
