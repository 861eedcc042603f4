"""The networks' hidden dtype: bfloat16 computes the hidden layers, float32 the rest."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from mjxher import TrainConfig
from mjxher.core.networks import Actor, TwinCritic
from mjxher.host.options import RunOptions
from mjxher.host.run import train


def test_bfloat16_hidden_layers_keep_float32_params_and_outputs_close_to_float32():
    obs = jax.random.normal(jax.random.PRNGKey(0), (64, 10))
    action = jax.random.uniform(jax.random.PRNGKey(1), (64, 2), minval=-1, maxval=1)
    actor_params = Actor(2).init(jax.random.PRNGKey(2), obs)
    critic_params = TwinCritic().init(jax.random.PRNGKey(3), obs, action)
    for params in (actor_params, critic_params):
        assert {leaf.dtype for leaf in jax.tree.leaves(params)} == {jnp.dtype(jnp.float32)}

    # The same parameters through both dtypes: the heads' outputs stay float32, and
    # bfloat16's 8-bit significand moves them by a few parts in a thousand, not more.
    mu, sigma = Actor(2).apply(actor_params, obs)
    mu_bf16, sigma_bf16 = Actor(2, dtype=jnp.bfloat16).apply(actor_params, obs)
    q = TwinCritic().apply(critic_params, obs, action)
    q_bf16 = TwinCritic(dtype=jnp.bfloat16).apply(critic_params, obs, action)
    for full, half in ((mu, mu_bf16), (sigma, sigma_bf16), (q, q_bf16)):
        assert half.dtype == jnp.float32 and half.shape == full.shape
        scale = float(jnp.abs(full).max())
        np.testing.assert_allclose(half, full, atol=0.02 * scale)
        assert not np.array_equal(half, full)  # bfloat16 did compute the hidden layers


def test_bfloat16_gradients_are_float32_and_match_float32_in_direction():
    obs = jax.random.normal(jax.random.PRNGKey(0), (256, 10))
    action = jax.random.uniform(jax.random.PRNGKey(1), (256, 2), minval=-1, maxval=1)
    params = TwinCritic().init(jax.random.PRNGKey(3), obs, action)

    def grads(dtype):
        loss = lambda p: jnp.mean(TwinCritic(dtype=dtype).apply(p, obs, action) ** 2)  # noqa: E731
        return ravel_pytree(jax.grad(loss)(params))[0]

    full, half = grads(jnp.float32), grads(jnp.bfloat16)
    assert half.dtype == jnp.float32
    cosine = jnp.dot(full, half) / (jnp.linalg.norm(full) * jnp.linalg.norm(half))
    assert cosine > 0.99


@pytest.mark.long  # a program of its own; the layers are checked above
def test_a_bfloat16_run_trains_through_the_whole_trainer(tmp_path):
    config = TrainConfig(
        env="reacher-analytic", hidden_dtype="bfloat16", epochs=1, cycles=2, episodes=4,
        steps=10, updates=4, batch_size=32, eval_episodes=8, buffer_capacity=2_000,
        hidden_sizes=(32, 32),
    )  # fmt: skip
    options = RunOptions(checkpoint=False, out_dir=tmp_path, run_name="bf16")
    summary = train(config, options, print_fn=lambda *_: None, tensorboard=False)
    lines = (tmp_path / "bf16" / "metrics.jsonl").read_text().splitlines()
    metrics = [json.loads(line) for line in lines]
    assert len(metrics) == 1 and summary["status"] == "finished"
    for name in ("critic_loss", "actor_loss", "q_mean", "entropy"):
        assert np.isfinite(metrics[0][name]), name


def test_glorot_uniform_init_is_keras_dense_default():
    """The report's networks (Keras Dense): weights U(+-sqrt(6 / (fan_in + fan_out))),
    biases 0; the default stays Flax's LeCun normal (std 1 / sqrt(fan_in))."""
    obs = jnp.zeros((1, 10))
    glorot = Actor(2, (256, 256), kernel_init="glorot_uniform").init(jax.random.PRNGKey(0), obs)
    lecun = Actor(2, (256, 256)).init(jax.random.PRNGKey(0), obs)
    first = glorot["params"]["MLP_0"]["Dense_0"]["kernel"]  # 10 -> 256
    bound = np.sqrt(6 / (10 + 256))
    assert np.abs(first).max() <= bound and np.abs(first).max() > 0.95 * bound
    assert np.all(glorot["params"]["MLP_0"]["Dense_0"]["bias"] == 0)
    np.testing.assert_allclose(np.std(lecun["params"]["MLP_0"]["Dense_0"]["kernel"]),
                               1 / np.sqrt(10), rtol=0.1)  # fmt: skip
