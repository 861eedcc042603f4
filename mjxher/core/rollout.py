"""Batched episodes: every env steps in lockstep, the time loop is one scan."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from envs import goals
from envs.base import GoalEnv

Policy = Callable[[jax.Array, jax.Array], jax.Array]  # (obs [n, obs], key) -> actions [n, act]


def rollout(env: GoalEnv, policy: Policy, key: jax.Array, num_episodes: int, steps: int,
            reset=None):  # fmt: skip
    """Episodes in lockstep: obs `[n, steps + 1, obs]` and actions `[n, steps, act]`.
    `reset` (key -> state) starts each episode; default `env.reset`."""
    reset_key, step_key = jax.random.split(key)
    state = jax.vmap(reset or env.reset)(jax.random.split(reset_key, num_episodes))

    def step(state, key):
        action = policy(state.obs, key)
        state = jax.vmap(env.step)(state, action)
        return state, (state.obs, action)

    first_obs = state.obs
    _, (obs, actions) = jax.lax.scan(step, state, jax.random.split(step_key, steps))
    obs = jnp.concatenate([first_obs[:, None], jnp.swapaxes(obs, 0, 1)], axis=1)
    return obs, jnp.swapaxes(actions, 0, 1)


def training_reset(env: GoalEnv, grasp_start: jax.Array):
    """The reset of training episodes: `env.reset`, or where the env can start with its
    object held (`reset_grasped`), that start in a `grasp_start` share of them (the same
    goal and object position either way)."""
    if not hasattr(env, "reset_grasped"):
        return env.reset

    def reset(key):
        held = jax.random.uniform(jax.random.fold_in(key, 2)) < grasp_start
        grasped, plain = env.reset_grasped(key), env.reset(key)
        return jax.tree.map(lambda a, b: jnp.where(held, a, b), grasped, plain)

    return reset


def episode_metrics(env: GoalEnv, obs: jax.Array, threshold: jax.Array, dense=False) -> dict:
    """Success (final step within the threshold), return and final distance of episodes."""
    achieved, desired = env.achieved_goal(obs[:, 1:]), env.desired_goal(obs[:, 1:])
    rewards = goals.reward(achieved, desired, threshold, dense)
    final_success = goals.success(achieved[:, -1], desired[:, -1], threshold)
    return {
        "success_rate": final_success.mean(),
        "return": rewards.sum(axis=1).mean(),
        "final_distance": goals.goal_distance(achieved[:, -1], desired[:, -1]).mean(),
    }
