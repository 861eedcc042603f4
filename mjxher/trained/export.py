"""`train.py export`: a run's actor and normaliser as a NumPy policy file (`mjxher.trained.policy`).

The file's `layout` says, for the env the run trained on, what each slice of the
observation is, how the goals are read from it, and what an action does, so that
the policy can be driven from another simulator without this package's envs.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from mjxher.core import networks, normalizer
from mjxher.core.config import ConfigError, TrainConfig
from mjxher.trained.policy import FORMAT, NumpyPolicy


def observation_layout(config: TrainConfig, env) -> dict:
    """The named observation slices, goals, action and reference task of `config`'s env,
    as the env describes them (`GoalEnv.observation_layout`)."""
    try:
        layout = env.observation_layout(config.steps, config.resolved_threshold)
    except NotImplementedError:
        raise ConfigError(f"no observation layout is known for env {config.env!r}") from None
    covered = layout["observation"][-1]["slice"][1]
    if covered != env.observation_size:
        raise ConfigError(
            f"the {config.env} layout covers {covered} of the env's "
            f"{env.observation_size} observation entries"
        )
    return layout


def numpy_policy(config: TrainConfig, actor_params, obs_stats, provenance: dict) -> NumpyPolicy:
    """The NumPy policy of a run's actor parameters and normaliser statistics."""
    env = config.make_env()
    params = actor_params["params"]
    mlp = params["MLP_0"]

    def dense(layer) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(layer["kernel"], np.float32), np.asarray(layer["bias"], np.float32))

    hidden = tuple(dense(mlp[f"Dense_{i}"]) for i in range(len(config.hidden_sizes)))
    layout = {
        "format": FORMAT,
        "env": config.env,
        "threshold": config.resolved_threshold,
        **observation_layout(config, env),
        "normalizer": {
            "enabled": config.normalize_observations,
            "formula": "clip((clip(obs, -clip_raw, clip_raw) - mean) / std, -clip, clip), std "
            "= sqrt(m2 / count + eps^2), or 1 while count is 0",
            "clip_raw": normalizer.CLIP_RAW,
            "clip": normalizer.CLIP_NORMALIZED,
            "eps": normalizer.EPS,
        },
        "network": {
            "hidden_sizes": list(config.hidden_sizes),
            "activation": "relu",
            "hidden_dtype_trained": config.hidden_dtype,
            "output": "deterministic action tanh(x @ mu_kernel + mu_bias)",
            "sigma_bounds": [networks.SIGMA_MIN, networks.SIGMA_MAX],
        },
        "provenance": provenance,
    }
    size = env.observation_size
    return NumpyPolicy(
        hidden=hidden,
        mu=dense(params["mu"]),
        sigma=dense(params["sigma"]),
        obs_count=np.asarray(obs_stats["count"], np.float32).reshape(()),
        obs_mean=np.asarray(obs_stats["mean"], np.float32).reshape(size),
        obs_m2=np.asarray(obs_stats["m2"], np.float32).reshape(size),
        layout=layout,
    )


@dataclasses.dataclass(frozen=True)
class ExportConfig:
    """Write a run's trained policy as plain arrays with a NumPy forward pass."""

    run_dir: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="RUN_DIR")]
    """A run directory (config.json, checkpoints/) or a sweep directory (sweep.json)."""
    out: Annotated[Path | None, tyro.conf.arg(aliases=("-o",))] = None
    """The .npz file to write (default: policy-epochE.npz in RUN_DIR, policy-runI-epochE.npz
    in a sweep directory)."""
    epoch: int | None = None
    """The checkpointed epoch to export (default: the last)."""
    run: int | None = None
    """In a sweep directory: the run's index (its `run` column in results.csv)."""


def main(config: ExportConfig, print_fn=print) -> int:
    from mjxher.trained.evaluate import find_run, restore_policy

    run = find_run(config.run_dir, config.run)
    restored = restore_policy(run, config.epoch)
    policy = numpy_policy(run.config, restored.actor_params, restored.obs_stats,
                          restored.provenance())  # fmt: skip
    out = config.out
    if out is None:  # beside the checkpoints it came from, not in the working folder
        run_part = "" if config.run is None else f"run{config.run}-"
        out = Path(config.run_dir) / f"policy-{run_part}epoch{restored.epoch}.npz"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        policy.save(out)
    except OSError as error:
        raise ConfigError(
            f"cannot write {out}: {error.strerror or error}; choose another --out"
        ) from None
    layout = policy.layout
    parts = ", ".join(f"{p['name']} {p['slice'][0]}:{p['slice'][1]}" for p in layout["observation"])
    print_fn(f"wrote {out}: {run.label}, epoch {restored.epoch}, env {layout['env']}, "
             f"threshold {layout['threshold']}")  # fmt: skip
    print_fn(f"  observation ({policy.observation_size}): {parts}")
    print_fn(f"  action ({policy.action_size}, in [-1, 1]): {layout['action']['meaning']}")
    if run.config.hidden_dtype != "float32":
        print(f"note: the run trained with {run.config.hidden_dtype} hidden layers; the "
              "NumPy policy computes in float32", file=sys.stderr)  # fmt: skip
    return 0
