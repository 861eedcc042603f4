"""A replay buffer of whole episodes on the device, as pure functions over a state."""

from __future__ import annotations

import dataclasses

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class EpisodeBufferState:
    """Stored episodes; slots `[0, num_episodes)` hold data, `insert_index` is the oldest."""

    obs: jax.Array  # [episodes, T + 1, obs_size]
    actions: jax.Array  # [episodes, T, action_size]
    relabel_goals: jax.Array | None  # [episodes, T, copies, goal_size]; None in sample mode
    insert_index: jax.Array
    num_episodes: jax.Array


@dataclasses.dataclass(frozen=True)
class EpisodeBuffer:
    """FIFO buffer of fixed-length episodes; capacity counted in transitions.

    A stored transition is one (episode, t, copy) triple, so an episode takes
    `T * (1 + copies)` of the capacity: with insert-time relabelling the `k`
    hindsight copies count, as in the report's Algorithm 1.
    """

    max_episodes: int
    episode_length: int
    obs_size: int
    action_size: int
    goal_size: int
    copies: int = 0

    @classmethod
    def from_capacity(cls, capacity: int, episode_length: int, **sizes) -> EpisodeBuffer:
        copies = sizes.get("copies", 0)
        max_episodes = capacity // (episode_length * (1 + copies))
        if max_episodes < 1:
            raise ValueError(
                f"a buffer of {capacity} transitions cannot hold one episode of "
                f"{episode_length} steps with {copies} relabelled copies"
            )
        return cls(max_episodes, episode_length, **sizes)

    @property
    def capacity(self) -> int:
        return self.max_episodes * self.episode_length * (1 + self.copies)

    def init(self) -> EpisodeBufferState:
        T = self.episode_length
        return EpisodeBufferState(
            obs=jnp.zeros((self.max_episodes, T + 1, self.obs_size)),
            actions=jnp.zeros((self.max_episodes, T, self.action_size)),
            relabel_goals=(
                jnp.zeros((self.max_episodes, T, self.copies, self.goal_size))
                if self.copies
                else None
            ),
            insert_index=jnp.zeros((), jnp.int32),
            num_episodes=jnp.zeros((), jnp.int32),
        )

    def slots(self, state: EpisodeBufferState, count: int) -> jax.Array:
        """The slots that the next `count` episodes go to (oldest first when full)."""
        return (state.insert_index + jnp.arange(count)) % self.max_episodes

    def add(
        self, state: EpisodeBufferState, obs: jax.Array, actions: jax.Array
    ) -> EpisodeBufferState:
        """Store a batch of episodes `[count, T + 1, obs]`, `[count, T, act]`.

        In insert mode their hindsight goals are stored next (`mjxher.core.relabel`), as they
        are drawn from what the buffer holds with these episodes in it."""
        count, T = actions.shape[:2]
        if obs.shape != (count, T + 1, self.obs_size) or self.episode_length != T:
            raise ValueError(f"episodes of shape {obs.shape}, {actions.shape} do not fit {self}")
        if count > self.max_episodes:
            raise ValueError(f"{count} episodes at once exceed the buffer's {self.max_episodes}")
        slots = self.slots(state, count)
        return state.replace(
            obs=state.obs.at[slots].set(obs),
            actions=state.actions.at[slots].set(actions),
            insert_index=(state.insert_index + count) % self.max_episodes,
            num_episodes=jnp.minimum(state.num_episodes + count, self.max_episodes),
        )

    def sample_indices(self, state: EpisodeBufferState, key: jax.Array, batch_size: int):
        """Uniform (episode, t, copy) over the stored transitions; copy 0 is the original."""
        episode_key, time_key, copy_key = jax.random.split(key, 3)
        episode = jax.random.randint(episode_key, (batch_size,), 0, state.num_episodes)
        t = jax.random.randint(time_key, (batch_size,), 0, self.episode_length)
        copy = jax.random.randint(copy_key, (batch_size,), 0, 1 + self.copies)
        return episode, t, copy
