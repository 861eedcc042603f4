"""Hindsight goal strategies: which achieved goal replaces the desired one.

Time indices. An episode stored in the buffer has observations `obs[0..T]`
(`obs[0]` after reset, `obs[t+1]` after action `t`) and actions `a[0..T-1]`.
Transition `t` is `(obs[t], a[t], obs[t+1])`; its reward is computed from the
achieved goal after the step, `ag[t+1] = achieved_goal(obs[t+1])`. A strategy
picks the index `t'` into `ag[0..T]` of the replacement goal:

- `none`: no relabelling (plain SAC).
- `final`: `t' = T`, the episode's final achieved goal.
- `kfinal`: `t' = T` as well; it differs from `final` only in how many
  relabelled copies there are (below).
- `future`: `t'` uniform in `{t+1, ..., T}`, the same episode (the HER paper).
- `episode`: `t'` uniform in `{1, ..., T}`, the same episode.
- `random`: `t'` uniform in `{1, ..., T}` of an episode drawn uniformly from
  the whole buffer.

Relabel modes.

- `sample` (HER paper, Stable-Baselines3): each sampled transition is
  relabelled with probability `1 - 1/(1+k)`, a traced value, so vmapped runs may
  use different `k` and strategies in one program. `final` has no `k` (the
  report): it relabels with probability 1/2, as if one copy were stored;
  `kfinal` uses `1 - 1/(1+k)`.
- `insert` (the report's Algorithm 1): when an episode is stored, each
  transition gets `k` relabelled goals (`k` static) that are sampled with it
  uniformly among its `1 + k` copies; `final` stores one relabelled copy,
  `kfinal` stores `k` copies of the final goal, `none` stores none.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, get_args

import jax
import jax.numpy as jnp

STRATEGIES = ("none", "final", "kfinal", "future", "episode", "random")
NONE, FINAL, KFINAL, FUTURE, EPISODE, RANDOM = range(len(STRATEGIES))
# The k of the strategies that have none: `none` relabels nothing, and `final` relabels
# as `kfinal` with k = 1 (one stored copy, or a hindsight goal for half the samples).
FIXED_K = {"none": 0, "final": 1}
# Strategies whose share of relabelled transitions (or count of copies) is set by k.
STRATEGIES_WITH_K = tuple(name for name in STRATEGIES if name not in FIXED_K)
RelabelMode = Literal["sample", "insert"]
RELABEL_MODES = get_args(RelabelMode)


def strategy_id(name: str) -> int:
    """The integer that stands for a strategy inside traced code."""
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(STRATEGIES)}")
    return STRATEGIES.index(name)


def effective_k(strategy: str, k: int) -> int:
    """The k a strategy relabels with: its own for none and final, else `k`."""
    return FIXED_K.get(strategy, k)


def relabel_probability(strategy: jax.Array, k: jax.Array) -> jax.Array:
    """Share of sampled transitions that get a hindsight goal in `sample` mode:
    1 - 1/(1 + k), with each strategy's own k where it has one."""
    k = jnp.asarray(k, jnp.float32)
    fixed = {STRATEGIES.index(name): 1.0 - 1.0 / (1.0 + value) for name, value in FIXED_K.items()}
    return jnp.select(
        [strategy == index for index in fixed], list(fixed.values()), default=1.0 - 1.0 / (1.0 + k)
    )


@dataclasses.dataclass(frozen=True)
class Relabelling:
    """How a run relabels, resolved once from its settings (`TrainConfig.relabelling`):
    in insert mode the strategy and k are compiled in, in sample mode they are traced
    (read from the run's `HParams`)."""

    mode: RelabelMode
    strategy: str
    k: int

    @property
    def static(self) -> bool:
        """Whether the strategy and k are compiled in (insert mode): the one statement of
        the rule, which `TrainConfig.traced_settings` applies to the settings it flags."""
        return self.mode == "insert"

    @property
    def copies(self) -> int:
        """Relabelled copies stored per transition (0 unless relabelling at insertion)."""
        return effective_k(self.strategy, self.k) if self.static else 0

    def strategy_of(self, hp) -> jax.Array:
        return jnp.int32(strategy_id(self.strategy)) if self.static else hp.strategy

    def k_of(self, hp) -> jax.Array:
        return jnp.float32(self.k) if self.static else hp.k

    def probability(self, hp) -> jax.Array:
        """The share of a batch's transitions that carry a hindsight goal."""
        if self.static:
            return jnp.float32(self.copies / (1 + self.copies))
        return relabel_probability(hp.strategy, hp.k)


def goal_time_index(key: jax.Array, strategy: jax.Array, t: jax.Array, T: int) -> jax.Array:
    """The index `t'` into `ag[0..T]` of the replacement goal of transition `t`."""
    u = jax.random.uniform(key, jnp.shape(t))
    # Draw u in [0, 1) and scale, so that one random draw serves every strategy.
    future = t + 1 + jnp.floor(u * (T - t)).astype(t.dtype)
    anywhere = 1 + jnp.floor(u * T).astype(t.dtype)
    index = jnp.select(
        [strategy == FUTURE, (strategy == EPISODE) | (strategy == RANDOM)],
        [future, anywhere],
        default=jnp.full_like(t, T),
    )
    return jnp.minimum(index, T)  # guards the u -> 1 rounding edge in float32


def goal_episode_index(
    key: jax.Array, strategy: jax.Array, episode: jax.Array, num_episodes: jax.Array
) -> jax.Array:
    """The episode the goal comes from: the transition's own, or any stored one for `random`."""
    other = jax.random.randint(key, jnp.shape(episode), 0, jnp.maximum(num_episodes, 1))
    return jnp.where(strategy == RANDOM, other, episode)
