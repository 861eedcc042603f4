"""Divergence: NaN or Inf in an epoch's losses, Q values or in the networks themselves.

A diverged run keeps producing numbers (a NaN policy still "fails" every episode),
so the host checks every epoch: the metrics it reports, and every parameter and
optimizer moment of the SAC state (a NaN can sit in the networks before it shows in
an averaged loss).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

PARAMETERS = "parameters"


def _finite(tree) -> jax.Array:
    leaves = [
        jnp.isfinite(leaf).all()
        for leaf in jax.tree.leaves(tree)
        if jnp.issubdtype(leaf.dtype, jnp.inexact)
    ]
    return jnp.stack(leaves).all() if leaves else jnp.bool_(True)


finite_state_per_run = jax.jit(jax.vmap(_finite))
"""Per run of a state stacked over runs (a single run's too: one run), whether every
float of it is finite: one bool per run."""


def nonfinite(metrics: dict[str, float], parameters_finite: bool) -> list[str]:
    """The quantities that are NaN or Inf: metric names, and `parameters`."""
    names = [name for name, value in metrics.items() if not math.isfinite(value)]
    return names + ([] if parameters_finite else [PARAMETERS])
