"""The tanh-squashed Gaussian policy of SAC (the report's Listing 1)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)  # a float: no backend at import


def squashed_log_prob(pre_tanh: jax.Array, mu: jax.Array, sigma: jax.Array) -> jax.Array:
    """log pi(tanh(u)) for u ~ N(mu, sigma), summed over the action dimensions.

    The change of variables subtracts log(1 - tanh(u)^2), written as
    2 (log 2 - u - softplus(-2u)) so that it stays finite where tanh(u) = +-1.
    """
    z = (pre_tanh - mu) / sigma
    gaussian = -0.5 * z**2 - jnp.log(sigma) - _HALF_LOG_2PI
    log_det = 2.0 * (jnp.log(2.0) - pre_tanh - jax.nn.softplus(-2.0 * pre_tanh))
    return jnp.sum(gaussian - log_det, axis=-1)


def sample_squashed(key: jax.Array, mu: jax.Array, sigma: jax.Array):
    """A reparametrised sample a = tanh(mu + sigma * xi) and its log-prob."""
    pre_tanh = mu + sigma * jax.random.normal(key, mu.shape, mu.dtype)
    return jnp.tanh(pre_tanh), squashed_log_prob(pre_tanh, mu, sigma)
