"""Batched episodes: every env steps in lockstep, the time loop is one scan."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from envs import goals
from envs.base import GoalEnv

# (obs [n, obs], the step's input: its key, index or action) -> actions [n, act]
Policy = Callable[[jax.Array, Any], jax.Array]
# A batched state -> what is kept of it, a pytree of `[n, ...]` arrays (or none).
Record = Callable[[Any], Any]


def observations(state) -> jax.Array:
    """The default record: the observations `[n, obs]`."""
    return state.obs


def rollout_from(env: GoalEnv, policy: Policy, state, inputs, record: Record = observations):
    """The one episode loop (a scan over `env.step`, every env in lockstep): from the
    batched `state`, at step `i` `action = policy(state.obs, inputs[i])` (`inputs`: a
    pytree with a leading steps axis, e.g. keys or `jnp.arange(steps)`; or an int, the
    steps, the policy then getting None). The final state; `record` of the first state
    and of the state after each step, `[n, steps + 1, ...]` (index 0 the first); the
    actions `[n, steps, act]`. A record of nothing (`lambda state: ()`) adds no output:
    what a jitted caller does not return is left out of its program."""
    xs, length = (None, inputs) if isinstance(inputs, int) else (inputs, None)

    def step(state, x):
        action = policy(state.obs, x)
        state = jax.vmap(env.step)(state, action)
        return state, (record(state), action)

    first = record(state)
    state, (later, actions) = jax.lax.scan(step, state, xs, length)
    recorded = jax.tree.map(lambda a, b: jnp.concatenate([a[:, None], jnp.swapaxes(b, 0, 1)], 1),
                            first, later)  # fmt: skip
    return state, recorded, jnp.swapaxes(actions, 0, 1)


def rollout(env: GoalEnv, policy: Policy, key: jax.Array, num_episodes: int, steps: int,
            reset=None, record: Record = observations):  # fmt: skip
    """Episodes in lockstep from resets, `policy(obs, key)` getting a key per step: the
    record (default obs `[n, steps + 1, obs]`) and actions `[n, steps, act]`. `reset`
    (key -> state) starts each episode; default `env.reset`. The trainer's collection
    and evaluation; `rollout_from` from states given."""
    reset_key, step_key = jax.random.split(key)
    state = jax.vmap(reset or env.reset)(jax.random.split(reset_key, num_episodes))
    step_keys = jax.random.split(step_key, steps)
    _, recorded, actions = rollout_from(env, policy, state, step_keys, record)
    return recorded, actions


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
