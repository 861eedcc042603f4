"""Actor and twin critics of the report (Table I, Listing 3) in flax."""

from __future__ import annotations

import math
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

# Bounds on sigma (log-std in [-20, 2], as SpinningUp's SAC): the softplus head
# alone can reach 0, and log(0) would turn the log-prob into -inf.
# Plain floats: no module may touch a JAX backend at import (jax.distributed.initialize
# must come first).
SIGMA_MIN, SIGMA_MAX = math.exp(-20.0), math.exp(2.0)


class MLP(nn.Module):
    """Hidden ReLU layers of the given sizes."""

    hidden_sizes: Sequence[int]
    dtype: jnp.dtype = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for size in self.hidden_sizes:
            x = nn.relu(nn.Dense(size, dtype=self.dtype)(x))
        # The heads that follow compute in float32 from here (params float32).
        return x.astype(jnp.float32)


class Actor(nn.Module):
    """Gaussian policy before squashing: a linear mu head and a softplus sigma head."""

    action_size: int
    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = MLP(self.hidden_sizes, self.dtype)(obs)
        mu = nn.Dense(self.action_size, name="mu")(x)
        sigma = nn.softplus(nn.Dense(self.action_size, name="sigma")(x))
        return mu, jnp.clip(sigma, SIGMA_MIN, SIGMA_MAX)


class Critic(nn.Module):
    """Q(s, a): state and action concatenated, then the MLP and one linear output."""

    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = MLP(self.hidden_sizes, self.dtype)(jnp.concatenate([obs, action], axis=-1))
        return nn.Dense(1)(x)[..., 0]


class TwinCritic(nn.Module):
    """The two critics as one vmapped ensemble: one set of batched matmuls, not two."""

    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32
    num_critics: int = 2

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        ensemble = nn.vmap(
            Critic,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=0,
            axis_size=self.num_critics,
        )
        return ensemble(self.hidden_sizes, self.dtype)(obs, action)  # [num_critics, ...]
