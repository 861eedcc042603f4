"""The goal interface that every mjxher task exposes to HER and SAC."""

from __future__ import annotations

import abc
from typing import Literal, get_args

import jax
from brax.envs.base import Env

from envs import goals

# How a Panda task reads its action: an ee displacement, or joint-angle increments.
Control = Literal["ee", "joints"]
CONTROLS = get_args(Control)
# Steps per episode of every task: its reference's time limit (Gymnasium Reacher-v5's,
# panda-gym v3's, the report's). The tasks never end early; `TrainConfig.steps` defaults
# to this and may be shorter, never longer.
EPISODE_LENGTH = 50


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
    enough to store, relabel and feed the networks. Subclasses set `goal_size` and
    `default_threshold` (and `episode_length`, where not `EPISODE_LENGTH`) and implement
    the three goal methods; an env is built from static settings only (reward and
    success are `envs.goals`').
    """

    goal_size: int
    episode_length: int = EPISODE_LENGTH  # the most steps an episode of it may run
    default_threshold: float  # the reference task's success threshold, in metres

    @abc.abstractmethod
    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        """The goal that the state behind `obs` achieves, `[..., goal_size]`."""

    @abc.abstractmethod
    def desired_goal(self, obs: jax.Array) -> jax.Array:
        """The goal written in `obs`, `[..., goal_size]`."""

    @abc.abstractmethod
    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        """`obs` as it would read had the episode's goal been `goal`."""

    def task_reward(self, achieved: jax.Array, desired: jax.Array) -> jax.Array:
        """The reference task's own reward (sparse, at its threshold): what a brax `State`
        of this env carries. Training computes its own from the run's settings
        (`envs.goals`)."""
        return goals.reward(achieved, desired, self.default_threshold)

    def observation_layout(self, steps: int, threshold: float) -> dict:
        """What each slice of the observation is, how the goals are read from it, what an
        action does and which reference task it matches, for episodes of `steps` steps
        and success within `threshold` (`mjxher.trained.export` writes it beside an
        exported policy)."""
        raise NotImplementedError(f"{type(self).__name__} describes no observation layout")

    @property
    def backend(self) -> str:
        return "mjx"
