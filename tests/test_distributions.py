"""The squashed-Gaussian log-prob against a float64 reference."""

import jax
import jax.numpy as jnp
import numpy as np

from mjxher.core.distributions import sample_squashed, squashed_log_prob


def reference_log_prob(u, mu, sigma):
    """log N(u; mu, sigma) - log(1 - tanh(u)^2), in float64 numpy, summed over dims."""
    gaussian = -0.5 * ((u - mu) / sigma) ** 2 - np.log(sigma) - 0.5 * np.log(2 * np.pi)
    return np.sum(gaussian - np.log1p(-(np.tanh(u) ** 2)), axis=-1)


def test_log_prob_matches_float64_reference():
    rng = np.random.default_rng(0)
    mu = rng.normal(0, 1, (1000, 3))
    sigma = rng.uniform(0.05, 2.0, (1000, 3))
    u = mu + sigma * rng.normal(size=(1000, 3))
    ours = squashed_log_prob(jnp.float32(u), jnp.float32(mu), jnp.float32(sigma))
    np.testing.assert_allclose(ours, reference_log_prob(u, mu, sigma), rtol=1e-5, atol=1e-4)


def test_log_prob_is_finite_where_tanh_saturates():
    u = jnp.array([[15.0, -15.0]])
    value = squashed_log_prob(u, jnp.zeros((1, 2)), jnp.ones((1, 2)))
    assert jnp.isfinite(value).all()
    # -log(1 - tanh(u)^2) ~ 2|u| - 2 log 2 for large |u|
    expected = 2 * (-0.5 * 15.0**2 - 0.5 * np.log(2 * np.pi)) + 2 * (2 * 15.0 - 2 * np.log(2))
    np.testing.assert_allclose(value[0], expected, rtol=1e-5)


def test_sample_is_squashed_and_consistent():
    mu, sigma = jnp.full((4096, 2), 0.3), jnp.full((4096, 2), 0.7)
    action, log_prob = sample_squashed(jax.random.PRNGKey(0), mu, sigma)
    assert (jnp.abs(action) < 1).all()
    u = np.arctanh(np.clip(np.asarray(action, np.float64), -1 + 1e-7, 1 - 1e-7))
    np.testing.assert_allclose(log_prob, reference_log_prob(u, 0.3, 0.7), rtol=1e-3, atol=2e-3)
