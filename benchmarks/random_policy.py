"""How often uniform random actions reach the goal: the floor any learner starts from.

    python benchmarks/random_policy.py --env panda-reach --episodes 1000

Prints the share of episodes that end within the env's success threshold (what the
evaluation counts) and the share that pass within it at some step (the episodes in
which a sparse reward is seen at all, without relabelling).
"""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import tyro

from envs import make_env
from mjxher.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    env: str = "panda-reach"
    """Env name."""
    episodes: int = 1000
    """Episodes, run as one batch."""
    seed: int = 0
    """PRNG seed of the resets and the actions."""


def distances(env, episodes: int, key: jax.Array) -> jax.Array:
    """Goal distance after each step of `episodes` random-action episodes: (steps, episodes)."""
    reset_key, action_key = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(reset_key, episodes))

    def step(state, key):
        action = jax.random.uniform(key, (episodes, env.action_size), minval=-1, maxval=1)
        state = jax.vmap(env.step)(state, action)
        gap = env.achieved_goal(state.obs) - env.desired_goal(state.obs)
        return state, jnp.linalg.norm(gap, axis=-1)

    _, gaps = jax.lax.scan(step, state, jax.random.split(action_key, env.episode_length))
    return gaps


def main(args: Args) -> None:
    env = make_env(args.env)
    gaps = jax.jit(distances, static_argnums=(0, 1))(env, args.episodes,
                                                     jax.random.PRNGKey(args.seed))  # fmt: skip
    within = gaps < env.threshold
    result = {
        **provenance(), "env": args.env, "episodes": args.episodes, "seed": args.seed,
        "threshold": env.threshold,
        "final_step_success": float(within[-1].mean()),
        "episodes_within_threshold_at_some_step": float(within.any(axis=0).mean()),
    }  # fmt: skip
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main(tyro.cli(Args))
