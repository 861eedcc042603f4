"""Peer: brax's own SAC trainer (`brax.training.agents.sac`) on brax's MJX reacher.

python -m benchmarks.brax_sac --num-envs 16 128 1024 --out runs/benchmarks/brax_sac

Settings follow the report where brax allows: 3×256 networks, batch 256, lr 3e-4,
γ 0.99, τ 0.005, 50-step episodes. Brax updates `grad_updates_per_step` times per
batched env step (the report: 40 updates per 16 × 50 steps). Throughput is taken
from brax's own `training/sps` of the last training epoch (the first one compiles).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from benchmarks.common import write_results
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    num_envs: tuple[int, ...] = (16, 128, 1024)
    """Envs stepped in lockstep by brax's trainer."""
    steps_per_epoch: int = 200
    """Batched env steps per timed training epoch."""
    epochs: int = 3
    """Training epochs (brax evaluates between them); the first one compiles."""
    grad_updates_per_step: int = 1
    """SAC updates per batched env step."""
    out: Path = Path("runs/benchmarks/brax_sac")
    """Output path stem (.json and .md are written)."""


def ensure_device_put_replicated() -> None:
    """Brax 0.14.2 calls `jax.device_put_replicated`, which jax 0.11 removed."""
    if hasattr(jax, "device_put_replicated"):
        return

    def device_put_replicated(tree, devices):
        stacked = jax.tree.map(lambda x: jnp.stack([jnp.asarray(x)] * len(devices)), tree)
        mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))
        return jax.device_put(stacked, sharding)

    jax.device_put_replicated = device_put_replicated


def measure(num_envs: int, args: Args) -> dict:
    from brax import envs as brax_envs
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    env = brax_envs.get_environment("reacher", backend="mjx")
    epochs = []
    network = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=(256,) * 3)
    start = time.perf_counter()
    sac.train(
        environment=env,
        num_timesteps=args.epochs * args.steps_per_epoch * num_envs,
        episode_length=50,
        num_envs=num_envs,
        num_eval_envs=16,
        learning_rate=3e-4,
        discounting=0.99,
        batch_size=256,
        tau=0.005,
        num_evals=args.epochs + 1,
        grad_updates_per_step=args.grad_updates_per_step,
        min_replay_size=0,
        max_replay_size=1_000_000,
        network_factory=network,
        progress_fn=lambda step, metrics: epochs.append(dict(metrics)),
    )
    total_s = time.perf_counter() - start
    steps_per_s = float(epochs[-1]["training/sps"])
    return {
        "num_envs": num_envs,
        "env_steps_per_s": steps_per_s,
        "updates_per_s": steps_per_s / num_envs * args.grad_updates_per_step,
        "total_s_incl_compile": total_s,
    }


def main(args: Args) -> None:
    ensure_device_put_replicated()
    rows = []
    columns = ["num_envs", "env_steps_per_s", "updates_per_s", "total_s_incl_compile"]
    meta = {**provenance(), **dataclasses.asdict(args), "out": str(args.out)}
    for num_envs in args.num_envs:
        rows.append(measure(num_envs, args))
        write_results(args.out, rows, columns, meta)  # after each size: a stopped run keeps them


if __name__ == "__main__":
    main(tyro.cli(Args))
