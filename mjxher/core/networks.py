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
# Initial weights of every dense layer, by name: Flax's default, and Keras's (the
# report's networks, Listing 3). Biases start at 0 in both.
KERNEL_INITS = {
    "lecun_normal": nn.initializers.lecun_normal(),
    "glorot_uniform": nn.initializers.glorot_uniform(),
}


class MLP(nn.Module):
    """Hidden ReLU layers of the given sizes."""

    hidden_sizes: Sequence[int]
    dtype: jnp.dtype = jnp.float32
    kernel_init: str = "lecun_normal"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for size in self.hidden_sizes:
            x = nn.relu(
                nn.Dense(size, dtype=self.dtype, kernel_init=KERNEL_INITS[self.kernel_init])(x)
            )
        # The heads that follow compute in float32 from here (params float32).
        return x.astype(jnp.float32)


class Actor(nn.Module):
    """Gaussian policy before squashing: a linear mu head and a softplus sigma head."""

    action_size: int
    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32
    kernel_init: str = "lecun_normal"

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = MLP(self.hidden_sizes, self.dtype, self.kernel_init)(obs)
        init = KERNEL_INITS[self.kernel_init]
        mu = nn.Dense(self.action_size, name="mu", kernel_init=init)(x)
        sigma = nn.softplus(nn.Dense(self.action_size, name="sigma", kernel_init=init)(x))
        return mu, jnp.clip(sigma, SIGMA_MIN, SIGMA_MAX)


class Critic(nn.Module):
    """Q(s, a): state and action concatenated, then the MLP and one linear output."""

    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32
    kernel_init: str = "lecun_normal"

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        inputs = jnp.concatenate([obs, action], axis=-1)
        x = MLP(self.hidden_sizes, self.dtype, self.kernel_init)(inputs)
        return nn.Dense(1, kernel_init=KERNEL_INITS[self.kernel_init])(x)[..., 0]


class TwinCritic(nn.Module):
    """The two critics as one vmapped ensemble: one set of batched matmuls, not two."""

    hidden_sizes: Sequence[int] = (256, 256, 256)
    dtype: jnp.dtype = jnp.float32
    kernel_init: str = "lecun_normal"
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
        return ensemble(self.hidden_sizes, self.dtype, self.kernel_init)(obs, action)  # [n, ...]
