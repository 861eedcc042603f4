"""How often uniform random actions reach the goal: the floor any learner starts from.

    python -m benchmarks.random_policy --env panda-reach --episodes 1000

Prints the share of episodes that end within the env's success threshold (what the
evaluation counts) and the share that pass within it at some step (the episodes in
which a sparse reward is seen at all, without relabelling).
"""

from __future__ import annotations

import dataclasses
import json

import jax
import tyro

from envs import goals, make_env
from mjxher.core.rollout import episode_metrics, rollout
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    env: str = "panda-reach"
    """Env name."""
    episodes: int = 1000
    """Episodes, run as one batch."""
    seed: int = 0
    """PRNG seed of the resets and the actions."""


def random_actions(env):
    """The uniform policy on [-1, 1]^action_size, as `rollout` takes a policy."""
    return lambda obs, key: jax.random.uniform(
        key, (obs.shape[0], env.action_size), minval=-1, maxval=1
    )


def success_rates(env, episodes: int, key: jax.Array) -> dict:
    """Share of random-action episodes ending within the threshold, and passing within it."""
    obs, _ = rollout(env, random_actions(env), key, episodes, env.episode_length)
    within = goals.success(
        env.achieved_goal(obs[:, 1:]), env.desired_goal(obs[:, 1:]), env.default_threshold
    )
    return {
        "final_step_success": episode_metrics(env, obs, env.default_threshold)["success_rate"],
        "episodes_within_threshold_at_some_step": within.max(axis=1).mean(),
    }


def main(args: Args) -> None:
    env = make_env(args.env)
    measure = jax.jit(success_rates, static_argnums=(0, 1))
    rates = measure(env, args.episodes, jax.random.PRNGKey(args.seed))
    result = {
        **provenance(), "env": args.env, "episodes": args.episodes, "seed": args.seed,
        "threshold": env.default_threshold, **{name: float(rate) for name, rate in rates.items()},
    }  # fmt: skip
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main(tyro.cli(Args))
