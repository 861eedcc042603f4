"""The one episode loop (`mjxher.core.rollout`): what it records, what each kind of
policy gets, and the trainer's rollout as it was before the loop was shared.

The closed-form Reacher (compiled in seconds) stands in for every env."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from mjxher.core.rollout import rollout, rollout_from
from tools.transfer import host_policy

EPISODES, STEPS = 4, 6


@pytest.fixture(scope="module")
def env():
    return make_env("reacher-analytic")


def noisy(env):
    """A policy of the obs and the step's key, as the trainer's."""
    return lambda obs, key: jnp.tanh(
        obs[:, : env.action_size] + jax.random.normal(key, (obs.shape[0], env.action_size))
    )


def test_the_trainers_rollout_is_the_loop_it_had(env):
    """The keys split as before (a reset key and a step key, the step key split per
    step), the same steps: the very same numbers."""
    policy, key = noisy(env), jax.random.PRNGKey(3)

    def before(key):
        reset_key, step_key = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(reset_key, EPISODES))

        def step(state, key):
            action = policy(state.obs, key)
            state = jax.vmap(env.step)(state, action)
            return state, (state.obs, action)

        first = state.obs
        _, (obs, actions) = jax.lax.scan(step, state, jax.random.split(step_key, STEPS))
        obs = jnp.concatenate([first[:, None], jnp.swapaxes(obs, 0, 1)], axis=1)
        return obs, jnp.swapaxes(actions, 0, 1)

    now = jax.jit(lambda key: rollout(env, policy, key, EPISODES, STEPS))(key)
    for a, b in zip(now, jax.jit(before)(key), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_it_records_what_it_is_asked_from_the_first_state_on(env):
    key = jax.random.PRNGKey(0)

    def record(state):
        return {"qpos": state.pipeline_state.qpos, "reward": state.reward}

    obs, _ = jax.jit(lambda key: rollout(env, noisy(env), key, EPISODES, STEPS))(key)
    kept, actions = jax.jit(lambda key: rollout(env, noisy(env), key, EPISODES, STEPS,
                                                record=record))(key)  # fmt: skip
    assert kept["qpos"].shape == (EPISODES, STEPS + 1, env.mj_model.nq)
    assert kept["reward"].shape == (EPISODES, STEPS + 1)
    assert obs.shape == (EPISODES, STEPS + 1, env.observation_size)
    assert actions.shape == (EPISODES, STEPS, env.action_size)
    # index 0 is the reset's state (to float32's last bit: another program compiles it)
    reset_key, _ = jax.random.split(key)
    reset = jax.vmap(env.reset)(jax.random.split(reset_key, EPISODES))
    np.testing.assert_allclose(kept["qpos"][:, 0], reset.pipeline_state.qpos, atol=1e-6)
    np.testing.assert_allclose(obs[:, 0], reset.obs, atol=1e-6)
    # a record of nothing adds nothing; the final state is still there
    final, nothing, _ = rollout_from(env, noisy(env), reset, jax.random.split(key, STEPS),
                                     lambda state: ())  # fmt: skip
    assert nothing == () and final.obs.shape == (EPISODES, env.observation_size)


def test_a_python_loop_of_the_steps_gives_the_same_episodes(env):
    """From given states, a timed policy gets each step's index: the same observations
    as env.step in a Python loop. Given a number of steps, a policy gets None."""
    start = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), EPISODES))

    def timed(obs, t):
        return jnp.full((obs.shape[0], env.action_size), 0.1) * jnp.cos(t)

    _, obs, actions = jax.jit(lambda s: rollout_from(env, timed, s, jnp.arange(STEPS)))(start)
    step, state, loop = jax.jit(jax.vmap(env.step)), start, [start.obs]
    for t in range(STEPS):
        state = step(state, timed(state.obs, jnp.asarray(t)))
        loop.append(state.obs)
    np.testing.assert_allclose(obs, np.stack(loop, 1), atol=1e-5)
    np.testing.assert_allclose(actions[:, 2], 0.1 * np.cos(2.0), rtol=1e-6)

    seen = []

    def untimed(obs, nothing):
        seen.append(nothing)
        return timed(obs, 0.0)

    rollout_from(env, untimed, start, STEPS)
    assert seen == [None]  # traced once, given no input


def test_a_host_policy_runs_inside_the_loop(env):
    """A NumPy policy through `host_policy` acts as its JAX twin."""
    start = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(2), EPISODES))
    twin = lambda obs, _: jnp.tanh(obs[:, : env.action_size])  # noqa: E731
    on_host = host_policy(lambda obs: np.tanh(obs[:, : env.action_size]), env.action_size)
    ours = jax.jit(lambda s: rollout_from(env, on_host, s, STEPS)[1])(start)
    np.testing.assert_allclose(ours, jax.jit(lambda s: rollout_from(env, twin, s, STEPS)[1])(start),
                               atol=1e-5)  # fmt: skip
