"""Training batches from the episode buffer, with hindsight goals (see `mjxher.core.her`)."""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from envs import goals
from envs.base import GoalEnv
from mjxher.core import her
from mjxher.core.buffer import EpisodeBuffer, EpisodeBufferState


@flax.struct.dataclass
class Transition:
    """A batch of transitions whose observations carry the (maybe relabelled) goal."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    relabelled: jax.Array  # bool: the goal is a hindsight goal


def hindsight_goals(
    env: GoalEnv,
    state: EpisodeBufferState,
    time_key: jax.Array,
    episode_key: jax.Array,
    strategy: jax.Array,
    episode: jax.Array,
    t: jax.Array,
    T: int,
) -> jax.Array:
    """The achieved goals that `strategy` draws for transitions `(episode, t)`."""
    goal_t = her.goal_time_index(time_key, strategy, t, T)
    goal_episode = her.goal_episode_index(episode_key, strategy, episode, state.num_episodes)
    return env.achieved_goal(state.obs[goal_episode, goal_t])


def insert_goals(
    env: GoalEnv,
    buffer: EpisodeBuffer,
    state: EpisodeBufferState,
    slots: jax.Array,
    key: jax.Array,
    strategy: jax.Array,
) -> jax.Array:
    """`[count, T, copies, goal]` hindsight goals for episodes already stored in `slots`."""
    T, copies = buffer.episode_length, buffer.copies
    shape = (slots.shape[0], T, copies)
    episode = jnp.broadcast_to(slots[:, None, None], shape)
    t = jnp.broadcast_to(jnp.arange(T)[None, :, None], shape)
    time_key, episode_key = jax.random.split(key)
    return hindsight_goals(env, state, time_key, episode_key, strategy, episode, t, T)


def store_episodes(
    env: GoalEnv,
    buffer: EpisodeBuffer,
    state: EpisodeBufferState,
    obs: jax.Array,
    actions: jax.Array,
    key: jax.Array,
    strategy: jax.Array,
) -> EpisodeBufferState:
    """Add episodes; in insert mode (`copies > 0`) draw and store their hindsight goals."""
    slots = buffer.slots(state, actions.shape[0])
    state = buffer.add(state, obs, actions)
    if buffer.copies == 0:
        return state
    goals = insert_goals(env, buffer, state, slots, key, strategy)
    return state.replace(relabel_goals=state.relabel_goals.at[slots].set(goals))


def sample_transitions(
    env: GoalEnv,
    buffer: EpisodeBuffer,
    state: EpisodeBufferState,
    key: jax.Array,
    batch_size: int,
    strategy: jax.Array,
    k: jax.Array,
    threshold: jax.Array,
    dense: jax.Array | bool = False,
) -> Transition:
    """A uniform batch of stored transitions, relabelled and with recomputed rewards."""
    index_key, relabel_key, time_key, episode_key = jax.random.split(key, 4)
    episode, t, copy = buffer.sample_indices(state, index_key, batch_size)
    obs, next_obs = state.obs[episode, t], state.obs[episode, t + 1]
    goal = env.desired_goal(obs)
    if buffer.copies > 0:  # insert mode: copy 0 is the original goal
        relabelled = copy > 0
        stored = state.relabel_goals[episode, t, jnp.maximum(copy - 1, 0)]
        goal = jnp.where(relabelled[:, None], stored, goal)
    else:
        probability = her.relabel_probability(strategy, k)
        relabelled = jax.random.uniform(relabel_key, (batch_size,)) < probability
        hindsight = hindsight_goals(
            env, state, time_key, episode_key, strategy, episode, t, buffer.episode_length
        )
        goal = jnp.where(relabelled[:, None], hindsight, goal)
    reward = goals.reward(env.achieved_goal(next_obs), goal, threshold, dense)
    return Transition(
        obs=env.replace_goal(obs, goal),
        action=state.actions[episode, t],
        reward=reward,
        next_obs=env.replace_goal(next_obs, goal),
        relabelled=relabelled,
    )


def relabelled_episodes(
    env: GoalEnv,
    obs: jax.Array,
    key: jax.Array,
    strategy: jax.Array,
    probability: jax.Array,
) -> jax.Array:
    """Episodes `[n, T + 1, obs]` as training will see their observations `[n, T, obs]`:
    each goal replaced with `probability` by one that `strategy` draws among these episodes."""
    n, T = obs.shape[0], obs.shape[1] - 1
    relabel_key, time_key, episode_key = jax.random.split(key, 3)
    t = jnp.broadcast_to(jnp.arange(T), (n, T))
    episode = jnp.broadcast_to(jnp.arange(n)[:, None], (n, T))
    goal_t = her.goal_time_index(time_key, strategy, t, T)
    goal_episode = her.goal_episode_index(episode_key, strategy, episode, jnp.int32(n))
    hindsight = env.achieved_goal(obs[goal_episode, goal_t])
    relabelled = jax.random.uniform(relabel_key, (n, T)) < probability
    goal = jnp.where(relabelled[..., None], hindsight, env.desired_goal(obs[:, :T]))
    return env.replace_goal(obs[:, :T], goal)
