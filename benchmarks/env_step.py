"""Env-only throughput and latency: one batched step, and a scanned rollout, per batch size.

python benchmarks/env_step.py --env reacher --batch-sizes 16 1024 65536 --out results/env
    python benchmarks/env_step.py --env panda-push --brax-peer ant --batch-sizes 16 1024
    python benchmarks/env_step.py --env panda-push --batch-sizes 16 --ls-iterations 5 3
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import tyro
from mujoco import mjx

from benchmarks.common import time_compiled, write_results
from envs import make_env
from mjxher.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    env: str = "reacher"
    """Env name."""
    batch_sizes: tuple[int, ...] = (16, 1024, 8192, 65536)
    """Numbers of envs stepped in lockstep."""
    steps: int = 50
    """Steps of the scanned rollout (one episode)."""
    brax_peer: str | None = None
    """Also time this brax MJX env at the same batch sizes: reacher (ours' peer), or
    ant or humanoid (contacts, the object tasks' peers)."""
    ls_iterations: tuple[int, ...] = ()
    """Also time the env with each of these line-search caps (opt.ls_iterations; MJX
    runs every step of it under vmap), as rows named env-lsN: what a lower cap saves."""
    out: Path = Path("results/env_step")
    """Output path stem (.json and .md are written)."""


def make_rollout(env, batch: int, steps: int):
    def rollout(key):
        state = jax.vmap(env.reset)(jax.random.split(key, batch))

        def step(state, key):
            action = jax.random.uniform(key, (batch, env.action_size), minval=-1, maxval=1)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(step, state, jax.random.split(key, steps))
        return state.obs

    return jax.jit(rollout)


def measure(env, name: str, batch: int, steps: int) -> dict:
    key = jax.random.PRNGKey(0)
    start = time.perf_counter()
    rollout = make_rollout(env, batch, steps).lower(key).compile()
    compile_s = time.perf_counter() - start
    seconds = time_compiled(rollout, key)
    return {
        "env": name,
        "batch": batch,
        "compile_s": compile_s,
        "ms_per_batched_step": 1e3 * seconds / steps,
        "steps_per_s": batch * steps / seconds,
    }


def brax_env(name: str):
    from brax import envs as brax_envs

    return brax_envs.get_environment(name, backend="mjx")


def main(args: Args) -> None:
    rows = []
    envs = [(args.env, make_env(args.env))]
    for cap in args.ls_iterations:
        env = make_env(args.env)
        if not hasattr(env, "mj_model"):
            raise SystemExit(f"error: --ls-iterations: {args.env} has no MuJoCo model")
        if cap < 0:
            raise SystemExit(f"error: --ls-iterations must be >= 0, got {cap}")
        env.mj_model.opt.ls_iterations = cap
        env.model = mjx.put_model(env.mj_model)  # the model the env steps
        envs.append((f"{args.env}-ls{cap}", env))
    if args.brax_peer:
        envs.append((f"brax-{args.brax_peer}", brax_env(args.brax_peer)))
    columns = ["env", "batch", "ms_per_batched_step", "steps_per_s", "compile_s"]
    meta = {**provenance(), "steps": args.steps}
    for name, env in envs:
        for batch in args.batch_sizes:
            rows.append(measure(env, name, batch, args.steps))
            write_results(args.out, rows, columns, meta)  # after each size: none lost if stopped


if __name__ == "__main__":
    main(tyro.cli(Args))
