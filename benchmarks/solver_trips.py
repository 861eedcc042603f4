"""MJX's Newton iterations per MuJoCo step on panda-push, per env and per vmapped solve.

Vmapped, MJX's solver loop runs until the batch's slowest env is done, so a GPU step
pays for the maximum over the batch (BENCHMARKS.md). The scripted pusher on 16 envs
(PRNGKey(0)), float32, with the MJCF's solver options or a --solver variant:

    python -m benchmarks.solver_trips --steps 25 [--solver tolerance=1e-6]
"""

from __future__ import annotations

import argparse
import unittest.mock

import jax
import numpy as np

from benchmarks.common import env_with_solver, parse_solver_variant
from tools.object_tasks.push import scripted_action


def count_solver_iterations(batch: int, steps: int, variant: dict) -> np.ndarray:
    """Newton iterations of every env in every substep's solve: `[solves, batch]`."""
    counts = []
    while_loop = jax.lax.while_loop

    def counted_while_loop(cond, body, init):
        out = while_loop(cond, body, init)
        if hasattr(out, "solver_niter"):  # the Newton loop's context; MJX drops the count
            jax.debug.callback(lambda n: counts.append(int(n)), out.solver_niter)
        return out

    env = env_with_solver("panda-push", variant)
    policy = jax.jit(scripted_action)
    # MJX's solver looks jax.lax.while_loop up when traced: only this step's trace counts.
    with unittest.mock.patch.object(jax.lax, "while_loop", counted_while_loop):
        step = jax.jit(jax.vmap(env.step))
        state = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), batch))
        for _ in range(steps):
            state = step(state, policy(state.obs))
        jax.block_until_ready(state.obs)
    # Under vmap the callback runs once per env, the batch's envs one after another.
    return np.array(counts).reshape(-1, batch)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=25, help="env steps of 20 substeps")
    parser.add_argument("--batch", type=int, default=16, help="envs stepped in lockstep")
    parser.add_argument("--solver", default=None, metavar="NAME=VALUE[,NAME=VALUE]",
                        help="opt fields to run with (default: the MJCF's)")  # fmt: skip
    args = parser.parse_args()
    if args.steps < 1 or args.batch < 1:
        parser.error("--steps and --batch must be >= 1")
    variant = parse_solver_variant(args.solver) if args.solver else {}
    counts = count_solver_iterations(args.batch, args.steps, variant)
    trips = counts.max(axis=1)
    print(f"{args.solver or 'the MJCF options'}: {counts.size} env solves; Newton iterations "
          f"per env mean {counts.mean():.2f}, max {counts.max()}; per vmapped solve (max "
          f"over {args.batch} envs) mean {trips.mean():.2f}, max {trips.max()}")  # fmt: skip


if __name__ == "__main__":
    main()
