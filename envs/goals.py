"""A goal task's reward and success: pure functions of the achieved and desired goals and
of the run's settings (threshold, reward type), which training, relabelling, evaluation
and the envs' own steps all call. Every task measures goals by Euclidean distance."""

from __future__ import annotations

from typing import Literal, get_args

import jax
import jax.numpy as jnp

RewardType = Literal["sparse", "dense"]
REWARD_TYPES = get_args(RewardType)


def goal_distance(achieved: jax.Array, desired: jax.Array) -> jax.Array:
    return jnp.linalg.norm(achieved - desired, axis=-1)


def success(achieved: jax.Array, desired: jax.Array, threshold) -> jax.Array:
    """1.0 where the achieved goal lies within `threshold` of the desired one, else 0.0."""
    return (goal_distance(achieved, desired) < threshold).astype(jnp.float32)


def reward(achieved: jax.Array, desired: jax.Array, threshold, dense=False) -> jax.Array:
    """Sparse 0/-1 within `threshold`, or where `dense` (a bool, traced per vmapped run in
    a sweep) -distance."""
    sparse = success(achieved, desired, threshold) - 1.0
    return jnp.where(dense, -goal_distance(achieved, desired), sparse)
