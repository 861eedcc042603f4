"""Env-only throughput and latency: one batched step, and a scanned rollout, per batch size.

    python -m benchmarks.env_step --env reacher --batch-sizes 16 1024 65536 \
        --out runs/benchmarks/env
    python -m benchmarks.env_step --env panda-push --brax-peer ant --batch-sizes 16 1024
    python -m benchmarks.env_step --env panda-push panda-slide panda-pick-and-place \
        --brax-peer ant --batch-sizes 16 1024 8192
    python -m benchmarks.env_step --env panda-push --batch-sizes 16 \
        --solver ls_iterations=5 iterations=4,ls_iterations=3 --compile-threads 3
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import time
from pathlib import Path

import jax
import tyro

from benchmarks.common import (
    env_with_solver,
    parse_solver_variant,
    time_compiled,
    write_results,
)
from envs import make_env
from mjxher.core.rollout import rollout_from
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    env: tuple[str, ...] = ("reacher",)
    """Env names, each timed at every batch size in this one process (so that their
    ratios to --brax-peer share the host's load)."""
    batch_sizes: tuple[int, ...] = (16, 1024, 8192, 65536)
    """Numbers of envs stepped in lockstep."""
    steps: int = 50
    """Steps of the scanned rollout (one episode)."""
    repeats: int = 5
    """Timed rollouts after the warm-up one (the median is reported)."""
    brax_peer: str | None = None
    """Also time this brax MJX env at the same batch sizes: reacher (ours' peer), or
    ant or humanoid (contacts, the object tasks' peers)."""
    solver: tuple[str, ...] = ()
    """Also time the env with each of these solver variants, NAME=VALUE[,NAME=VALUE]
    over the model's opt (iterations, ls_iterations, tolerance, ls_tolerance), as rows
    named env[variant]: what a lower cap saves (under vmap MJX runs every line-search
    step, and Newton iterations until the slowest env is done)."""
    compile_threads: int = 1
    """Compile this many programs side by side (XLA compiles with the GIL released).
    Above 1, all compile before any is timed, so that no timing shares the host with a
    compile."""
    out: Path = Path("runs/benchmarks/env_step")
    """Output path stem (.json and .md are written)."""


def make_rollout(env, batch: int, steps: int):
    """The timed program: `steps` uniform random actions from `batch` resets, nothing
    recorded (the final observations returned, so that no step is left out)."""

    def random_actions(obs, key):
        return jax.random.uniform(key, (batch, env.action_size), minval=-1, maxval=1)

    def rollout(key):
        state = jax.vmap(env.reset)(jax.random.split(key, batch))
        keys = jax.random.split(key, steps)
        return rollout_from(env, random_actions, state, keys, record=lambda state: ())[0].obs

    return jax.jit(rollout)


def compile_rollout(env, batch: int, steps: int):
    start = time.perf_counter()
    compiled = make_rollout(env, batch, steps).lower(jax.random.PRNGKey(0)).compile()
    return compiled, time.perf_counter() - start


def compiled(jobs: list, args: Args):
    """(rollout, compile seconds) per job: one at a time as the loop asks for them, or,
    with several threads, all of them first."""
    if args.compile_threads == 1:
        return (compile_rollout(env, batch, args.steps) for _, env, batch in jobs)
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.compile_threads) as pool:
        return list(pool.map(lambda job: compile_rollout(job[1], job[2], args.steps), jobs))


def brax_env(name: str):
    from brax import envs as brax_envs

    return brax_envs.get_environment(name, backend="mjx")


def main(args: Args) -> None:
    if args.compile_threads < 1:
        raise SystemExit(f"error: --compile-threads must be >= 1, got {args.compile_threads}")
    envs = []
    for name in args.env:
        envs.append((name, make_env(name)))
        envs += [(f"{name}[{text}]", env_with_solver(name, parse_solver_variant(text)))
                 for text in args.solver]  # fmt: skip
    if args.brax_peer:  # first: a run cut short still has its yardstick
        envs.insert(0, (f"brax-{args.brax_peer}", brax_env(args.brax_peer)))
    jobs = [(name, env, batch) for name, env in envs for batch in args.batch_sizes]
    columns = ["env", "batch", "ms_per_batched_step", "steps_per_s", "compile_s"]
    meta = {**provenance(), "steps": args.steps, "repeats": args.repeats,
            "compile_threads": args.compile_threads}  # fmt: skip
    rows = []
    for (name, _, batch), (rollout, compile_s) in zip(jobs, compiled(jobs, args), strict=True):
        seconds = time_compiled(rollout, jax.random.PRNGKey(0), repeats=args.repeats)
        rows.append({"env": name, "batch": batch, "compile_s": compile_s,
                     "ms_per_batched_step": 1e3 * seconds / args.steps,
                     "steps_per_s": batch * args.steps / seconds})  # fmt: skip
        print(f"{name} x {batch}: {rows[-1]['ms_per_batched_step']:.2f} ms", flush=True)
        write_results(args.out, rows, columns, meta)  # after each: none lost if stopped


if __name__ == "__main__":
    main(tyro.cli(Args))
