"""HER goal strategies over the episode buffer: indices, shares and rewards."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxher.core import her
from mjxher.core.buffer import EpisodeBuffer
from mjxher.core.relabel import sample_transitions, store_episodes

T = 5
THRESHOLD = 0.015


def encoded_episodes(env, first_id: int, count: int):
    """Reacher-shaped episodes whose achieved goal at step t reads (episode id, t).

    The achieved goal is target + (fingertip - target) = obs[4:6] + obs[8:10], so
    every goal and transition that a batch holds names where it came from.
    """
    ids = np.arange(first_id, first_id + count, dtype=np.float32)
    obs = np.zeros((count, T + 1, env.observation_size), np.float32)
    obs[..., 4:6] = 0.001  # the desired goal, far from every encoded achieved goal
    obs[..., 8] = ids[:, None] - 0.001
    obs[..., 9] = np.arange(T + 1)[None, :] - 0.001
    actions = np.zeros((count, T, env.action_size), np.float32)
    return jnp.asarray(obs), jnp.asarray(actions)


def filled_buffer(env, episodes_added: int, max_episodes: int, strategy=0, copies=0, k=4):
    buffer = EpisodeBuffer(max_episodes, T, env.observation_size, env.action_size, 2, copies)
    state = buffer.init()
    key = jax.random.PRNGKey(0)
    for first in range(0, episodes_added, 3):  # adds of 3 episodes: wraps mid-add
        count = min(3, episodes_added - first)
        obs, actions = encoded_episodes(env, first, count)
        key, store_key = jax.random.split(key)
        state = store_episodes(env, buffer, state, obs, actions, store_key, jnp.int32(strategy))
    return buffer, state


def sample(env, buffer, state, strategy, k, batch=4096, seed=1):
    return sample_transitions(
        env, buffer, state, jax.random.PRNGKey(seed), batch,
        jnp.int32(her.strategy_id(strategy)), jnp.float32(k), jnp.float32(THRESHOLD),
    )  # fmt: skip


def decode(env, batch):
    """(episode, t) of each transition, and (episode, t') of its goal."""
    source = np.asarray(env.achieved_goal(batch.obs))
    goal = np.asarray(env.desired_goal(batch.obs))
    return np.rint(source).astype(int), np.rint(goal).astype(int), np.asarray(batch.relabelled)


@pytest.mark.parametrize("strategy", her.STRATEGIES)
@pytest.mark.parametrize("added", [7, 23])  # 23 > 10 slots: the buffer has wrapped
def test_goal_index_obeys_strategy(reacher, strategy, added):
    buffer, state = filled_buffer(reacher, added, max_episodes=10)
    stored_ids = set(range(max(0, added - 10), added))
    batch = sample(reacher, buffer, state, strategy, k=4)
    source, goal, relabelled = decode(reacher, batch)
    (episode, t), (goal_episode, goal_t) = source.T, goal.T
    assert set(episode) <= stored_ids and set(t) <= set(range(T))
    if strategy == "none":
        assert not relabelled.any()
        return
    assert relabelled.any()
    e, s, ge, gt = episode[relabelled], t[relabelled], goal_episode[relabelled], goal_t[relabelled]
    if strategy == "random":
        assert set(ge) <= stored_ids and len(set(ge)) > 1
    else:
        np.testing.assert_array_equal(ge, e)
    if strategy in ("final", "kfinal"):
        assert (gt == T).all()
    elif strategy == "future":
        assert (gt > s).all() and (gt <= T).all()
        assert set(gt - s) == set(range(1, T + 1))  # every offset occurs
    else:  # episode, random: any step of the episode
        assert set(gt) == set(range(1, T + 1))
    # Unrelabelled transitions keep the episode's own goal.
    np.testing.assert_allclose(
        np.asarray(reacher.desired_goal(batch.obs))[~relabelled], 0.001, atol=1e-6
    )


@pytest.mark.parametrize("strategy", ["future", "kfinal", "final", "episode", "random", "none"])
@pytest.mark.parametrize("k", [1, 2, 4, 8])
def test_relabelled_share_sample_mode(reacher, strategy, k):
    buffer, state = filled_buffer(reacher, 12, max_episodes=10)
    n = 20_000
    share = float(sample(reacher, buffer, state, strategy, k, batch=n).relabelled.mean())
    p = {"none": 0.0, "final": 0.5}.get(strategy, 1 - 1 / (1 + k))
    assert abs(share - p) <= 3 * np.sqrt(p * (1 - p) / n) + 1e-9


@pytest.mark.parametrize("strategy", ["future", "kfinal", "final", "episode", "random"])
@pytest.mark.parametrize("k", [1, 4])
def test_insert_mode_copies_and_share(reacher, strategy, k):
    copies = her.effective_k(strategy, k)
    sid = her.strategy_id(strategy)
    buffer, state = filled_buffer(reacher, 23, max_episodes=10, strategy=sid, copies=copies)
    n = 20_000
    batch = sample(reacher, buffer, state, strategy, k, batch=n)
    source, goal, relabelled = decode(reacher, batch)
    (episode, t), (goal_episode, goal_t) = source.T, goal.T
    p = copies / (1 + copies)
    assert abs(relabelled.mean() - p) <= 3 * np.sqrt(p * (1 - p) / n)
    e, s, ge, gt = episode[relabelled], t[relabelled], goal_episode[relabelled], goal_t[relabelled]
    if strategy == "random":  # drawn from what the buffer held when the episode was stored
        assert (ge >= e - 12).all() and (ge <= e + 2).all() and len(set(ge)) > 1
    else:
        np.testing.assert_array_equal(ge, e)
    if strategy == "future":
        assert (gt > s).all() and (gt <= T).all()
    elif strategy in ("final", "kfinal"):
        assert (gt == T).all()
    else:
        assert (gt >= 1).all() and (gt <= T).all()


def test_insert_mode_capacity_counts_copies(reacher):
    buffer = EpisodeBuffer.from_capacity(
        1_000, T, obs_size=10, action_size=2, goal_size=2, copies=4
    )
    assert buffer.max_episodes == 1_000 // (T * 5)
    assert buffer.capacity <= 1_000


def indexed_episodes(count: int, seed: int = 0):
    """Reacher-shaped episodes of near misses and hits whose free entries (obs[0], obs[1],
    which no goal reads) hold the buffer slot and the time index."""
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-0.02, 0.02, (count, T + 1, 10)).astype(np.float32)
    obs[..., 0] = np.arange(count)[:, None]
    obs[..., 1] = np.arange(T + 1)[None, :]
    return jnp.asarray(obs), jnp.zeros((count, T, 2))


@pytest.mark.parametrize(
    "strategy, relabel", [("future", "sample"), ("final", "sample"), ("episode", "sample"),
                          ("future", "insert")],
)  # fmt: skip
def test_rewards_read_the_stored_next_achieved_goal(reacher, strategy, relabel):
    """Row by row, the reward is the env's reward for the achieved goal stored at (episode,
    t + 1) under the row's goal, and that goal is the stored desired goal at (episode, t) or
    an achieved goal of the episode that the strategy allows."""
    copies = her.effective_k(strategy, 4) if relabel == "insert" else 0
    buffer = EpisodeBuffer(6, T, 10, 2, 2, copies)
    obs, actions = indexed_episodes(6)
    sid = jnp.int32(her.strategy_id(strategy))
    state = store_episodes(reacher, buffer, buffer.init(), obs, actions, jax.random.PRNGKey(3), sid)
    batch = sample(reacher, buffer, state, strategy, k=4, batch=8192)

    episode, t = np.rint(np.asarray(batch.obs[:, :2])).astype(int).T
    np.testing.assert_array_equal(np.asarray(batch.next_obs[:, :2]), np.stack([episode, t + 1], 1))
    stored = np.asarray(state.obs)
    achieved = np.asarray(reacher.achieved_goal(state.obs))  # [episode, T + 1, goal]
    goal = np.asarray(reacher.desired_goal(batch.obs))
    np.testing.assert_allclose(reacher.desired_goal(batch.next_obs), goal, atol=1e-7)

    relabelled = np.asarray(batch.relabelled)
    assert 0.3 < relabelled.mean() < 0.9
    own = np.asarray(reacher.desired_goal(stored[episode, t]))
    np.testing.assert_array_equal(goal[~relabelled], own[~relabelled])
    # The relabelled goal's time index t': the one stored achieved goal it equals.
    distance = np.linalg.norm(achieved[episode] - goal[:, None], axis=-1)  # [rows, T + 1]
    goal_t = distance.argmin(axis=1)
    assert distance[relabelled, goal_t[relabelled]].max() < 1e-7
    allowed = {"future": goal_t > t, "final": goal_t == T, "episode": goal_t >= 1}[strategy]
    assert allowed[relabelled].all()

    next_achieved = achieved[episode, t + 1]
    expected = np.where(np.linalg.norm(next_achieved - goal, axis=-1) < THRESHOLD, 0.0, -1.0)
    np.testing.assert_array_equal(np.asarray(batch.reward), expected)
    assert 0.05 < (expected == 0).mean() < 0.95  # both outcomes occur
    # The check tells t + 1 from t: read at t, a good share of the rewards would differ.
    at_t = np.where(np.linalg.norm(achieved[episode, t] - goal, axis=-1) < THRESHOLD, 0.0, -1.0)
    assert (at_t != expected).mean() > 0.1
