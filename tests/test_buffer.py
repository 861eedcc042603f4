"""Episode buffer: shapes, FIFO order after wrap-around, capacity, uniform sampling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxher.core.buffer import EpisodeBuffer


def episodes(first_id, count, T=4):
    obs = jnp.broadcast_to(jnp.arange(first_id, first_id + count)[:, None, None], (count, T + 1, 3))
    return obs.astype(jnp.float32), jnp.zeros((count, T, 1))


def test_fifo_keeps_the_newest_episodes_after_wrap():
    buffer = EpisodeBuffer(max_episodes=5, episode_length=4, obs_size=3, action_size=1, goal_size=2)
    state = buffer.init()
    for first in range(0, 12, 3):
        state = buffer.add(state, *episodes(first, 3))
    assert int(state.num_episodes) == 5
    assert sorted(np.asarray(state.obs[:, 0, 0]).astype(int)) == [7, 8, 9, 10, 11]
    assert int(state.insert_index) == 12 % 5


def test_capacity_is_counted_in_transitions():
    buffer = EpisodeBuffer.from_capacity(1_000_000, 50, obs_size=10, action_size=2, goal_size=2)
    assert buffer.max_episodes == 20_000 and buffer.capacity == 1_000_000
    with pytest.raises(ValueError, match="cannot hold one episode"):
        EpisodeBuffer.from_capacity(10, 50, obs_size=10, action_size=2, goal_size=2)


def test_add_rejects_wrong_shapes():
    buffer = EpisodeBuffer(5, 4, 3, 1, 2)
    with pytest.raises(ValueError, match="do not fit"):
        buffer.add(buffer.init(), jnp.zeros((2, 4, 3)), jnp.zeros((2, 4, 1)))


def test_sampling_is_uniform_over_stored_transitions():
    buffer = EpisodeBuffer(10, 4, 3, 1, 2)
    state = buffer.add(buffer.init(), *episodes(0, 6))
    episode, t, copy = buffer.sample_indices(state, jax.random.PRNGKey(0), 60_000)
    counts = np.bincount(np.asarray(episode) * 4 + np.asarray(t), minlength=24)
    assert counts.shape == (24,) and (np.asarray(episode) < 6).all()
    expected = 60_000 / 24
    assert np.abs(counts - expected).max() < 4 * np.sqrt(expected)
    assert (np.asarray(copy) == 0).all()


def test_add_and_sample_run_under_jit_without_host_round_trips():
    buffer = EpisodeBuffer(8, 4, 3, 1, 2)

    @jax.jit
    def add_then_sample(state, obs, actions, key):
        state = buffer.add(state, obs, actions)
        return state, buffer.sample_indices(state, key, 16)

    state, (episode, _, _) = add_then_sample(buffer.init(), *episodes(0, 3), jax.random.PRNGKey(1))
    assert int(state.num_episodes) == 3 and (np.asarray(episode) < 3).all()
