"""A program's device memory, estimated from its state's shapes before it compiles: a
run or a sweep that cannot fit stops with what to shrink, not with XLA's
RESOURCE_EXHAUSTED after minutes of compiling."""

from __future__ import annotations

import importlib.metadata
import os

import jax
import numpy as np

from mjxher.core.config import ConfigError, TrainConfig

GIB, MIB = 2**30, 2**20
# Room left for what the estimate does not count (XLA's temporaries, the envs' states).
USABLE = 0.9


def tree_bytes(tree) -> int:
    return sum(int(np.prod(x.shape)) * x.dtype.itemsize for x in jax.tree.leaves(tree))


def cuda_plugin_installed() -> bool:
    """Whether jax can run on a GPU here; without, the devices are the host's CPUs (asked
    of the installed packages, before jax starts its backends)."""
    for name in ("jax-cuda12-plugin", "jax-cuda13-plugin"):
        try:
            importlib.metadata.version(name)
            return True
        except importlib.metadata.PackageNotFoundError:
            pass
    return False


def host_bytes() -> int:
    """This machine's physical memory."""
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def device_limit(device) -> float | None:
    """The bytes a device may hold: its allocator's limit, or on a CPU the host's memory."""
    limit = (device.memory_stats() or {}).get("bytes_limit")
    if limit is None and device.platform == "cpu":
        limit = host_bytes()
    return limit


def plan(state_shape, runs_in_state: int, runs_per_device: int, config: TrainConfig) -> dict:
    """Bytes per run of the buffer and of the networks with their optimizer states, and a
    lower bound of what a device needs for `runs_per_device` runs."""
    buffer = tree_bytes(state_shape.buffer) // runs_in_state
    networks = tree_bytes(state_shape.sac) // runs_in_state
    obs_size, action_size = state_shape.buffer.obs.shape[-1], state_shape.buffer.actions.shape[-1]
    # An update holds a batch (observations before and after, actions) and at least one
    # hidden layer's activations of it; the buffer is donated, so it is held once, and the
    # epoch keeps one extra copy of the networks and their gradients.
    batch = 4 * config.batch_size * (2 * obs_size + action_size + max(config.hidden_sizes))
    need = runs_per_device * (buffer + 3 * networks + batch)
    return {"runs_per_device": runs_per_device, "buffer": buffer,
            "networks_and_optimizers": networks, "batch": batch, "need_bytes": need}  # fmt: skip


def check(memory_plan: dict, limit_bytes: float | None, what: str) -> dict:
    """Stop with what to shrink when `memory_plan` cannot fit `limit_bytes`."""
    need = memory_plan["need_bytes"]
    if limit_bytes is None or need <= USABLE * limit_bytes:
        return memory_plan
    runs = memory_plan["runs_per_device"]
    parts = (f"{runs} runs × " if runs > 1 else "") + (
        f"{memory_plan['buffer'] / MIB:,.0f} MiB of buffer, "
        f"{memory_plan['batch'] / MIB:,.0f} MiB of batch and networks"
    )
    fewer = "run fewer runs per device (more devices, or fewer runs), or " if runs > 1 else ""
    raise ConfigError(
        f"{what} needs at least {need / GIB:,.1f} GiB per device ({parts}), more than "
        f"{USABLE:.0%} of the {limit_bytes / GIB:,.1f} GiB a device has: {fewer}lower "
        "--buffer-capacity or --batch-size"
    )
