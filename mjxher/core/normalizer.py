"""Running mean and std of observations, as OpenAI's HER normalises network inputs."""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

CLIP_RAW, CLIP_NORMALIZED, EPS = 200.0, 5.0, 1e-2


@flax.struct.dataclass
class NormalizerState:
    count: jax.Array
    mean: jax.Array
    m2: jax.Array  # sum of squared deviations from the mean


def init(size: int) -> NormalizerState:
    return NormalizerState(jnp.zeros(()), jnp.zeros(size), jnp.zeros(size))


def update(state: NormalizerState, x: jax.Array) -> NormalizerState:
    """Merge a batch `[..., size]` into the running moments (Chan et al.'s parallel formula)."""
    x = jnp.clip(x.reshape(-1, x.shape[-1]), -CLIP_RAW, CLIP_RAW)
    n = jnp.float32(x.shape[0])
    batch_mean = x.mean(axis=0)
    batch_m2 = ((x - batch_mean) ** 2).sum(axis=0)
    total = state.count + n
    delta = batch_mean - state.mean
    return NormalizerState(
        count=total,
        mean=state.mean + delta * n / total,
        m2=state.m2 + batch_m2 + delta**2 * state.count * n / total,
    )


def normalize(state: NormalizerState, x: jax.Array) -> jax.Array:
    """`x` standardised and clipped; before any data, the identity (mean 0, std 1), as in
    OpenAI's HER: a std of EPS would scale the first rollout's inputs by 100."""
    std = jnp.sqrt(state.m2 / jnp.maximum(state.count, 1.0) + EPS**2)
    std = jnp.where(state.count > 0, std, 1.0)
    x = jnp.clip(x, -CLIP_RAW, CLIP_RAW)
    return jnp.clip((x - state.mean) / std, -CLIP_NORMALIZED, CLIP_NORMALIZED)
