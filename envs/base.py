"""The goal interface that every mjxher task exposes to HER and SAC."""

from __future__ import annotations

import abc
from typing import Literal, get_args

import jax
import jax.numpy as jnp
from brax.envs.base import Env

RewardType = Literal["sparse", "dense"]
REWARD_TYPES = get_args(RewardType)
# How a Panda task reads its action: an ee displacement, or joint-angle increments.
Control = Literal["ee", "joints"]
CONTROLS = get_args(Control)


def layout_slices(parts) -> list[dict]:
    """Named, contiguous slices of an observation from its parts `(name, width, meaning)`."""
    slices, start = [], 0
    for name, width, meaning in parts:
        slices.append({"name": name, "slice": [start, start + width], "meaning": meaning})
        start += width
    return slices


class GoalEnv(Env, abc.ABC):
    """A brax `Env` over MJX with a goal that HER can read and rewrite.

    The observation always carries the desired goal, so one array per step is
    enough to store, relabel and feed the networks. Subclasses set
    `goal_size`, `episode_length` and `default_threshold` and implement the
    four goal methods; `reward` and `success` are shared.
    """

    goal_size: int
    episode_length: int
    default_threshold: float

    def __init__(self, reward_type: str = "sparse", threshold: float | None = None):
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")
        self.reward_type = reward_type
        self.threshold = self.default_threshold if threshold is None else float(threshold)

    @abc.abstractmethod
    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        """The goal that the state behind `obs` achieves, `[..., goal_size]`."""

    @abc.abstractmethod
    def desired_goal(self, obs: jax.Array) -> jax.Array:
        """The goal written in `obs`, `[..., goal_size]`."""

    @abc.abstractmethod
    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        """`obs` as it would read had the episode's goal been `goal`."""

    def goal_distance(self, achieved: jax.Array, desired: jax.Array) -> jax.Array:
        return jnp.linalg.norm(achieved - desired, axis=-1)

    def success(self, achieved, desired, threshold=None) -> jax.Array:
        """1.0 where the achieved goal lies within the threshold, else 0.0."""
        threshold = self.threshold if threshold is None else threshold
        return (self.goal_distance(achieved, desired) < threshold).astype(jnp.float32)

    def reward(self, achieved, desired, threshold=None, dense=None) -> jax.Array:
        """Vectorized goal reward: sparse 0/-1 with the threshold, or dense -distance.

        `dense` (a traced bool, one per vmapped run) overrides the env's reward type,
        so that sparse and dense runs can share one compiled program.
        """
        dense = self.reward_type == "dense" if dense is None else dense
        sparse = self.success(achieved, desired, threshold) - 1.0
        return jnp.where(dense, -self.goal_distance(achieved, desired), sparse)

    def observation_layout(self, steps: int) -> dict:
        """What each slice of the observation is, how the goals are read from it, what an
        action does and which reference task it matches, for episodes of `steps` steps
        (`mjxher.trained.export` writes it beside an exported policy)."""
        raise NotImplementedError(f"{type(self).__name__} describes no observation layout")

    @property
    def backend(self) -> str:
        return "mjx"
