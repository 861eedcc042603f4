"""What sparse Panda reach gives a learner before it learns, in panda-gym and in ours.

    python -m benchmarks.reach_floor --sim ours --episodes 1000         # mjxher's env
    python -m benchmarks.reach_floor --sim panda-gym --episodes 1000    # PandaReach-v3

For a zero and a uniform random policy, every episode its full 50 steps: the distance
from the end effector to the goal at reset (quantiles), the share of episodes whose final
step is within the threshold (what the evaluation counts), the share that are within it
at some step (episodes in which a sparse reward is seen at all) and the mean return.
panda-gym side: its own resets, seeded `--seed + episode`; needs panda-gym 3.0.7 (`pip
install panda-gym==3.0.7`), not mjxher. Ours: `--env` (default the MJX `panda-reach`).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import importlib.util
import json
import sys
from typing import Literal

import numpy as np
import tyro

STEPS = 50
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclasses.dataclass(frozen=True)
class Args:
    sim: Literal["ours", "panda-gym"] = "ours"
    """Which simulator and task code."""
    episodes: int = 1000
    """Episodes per policy."""
    seed: int = 0
    """Seed of the resets and random actions."""
    env: str = "panda-reach"
    """Our env's name (--sim ours)."""


def summary(initial: np.ndarray, distances: np.ndarray, threshold: float) -> dict:
    """`initial` [n], `distances` [n, STEPS] after each step."""
    within = distances < threshold
    return {
        "initial_distance_quantiles": dict(
            zip(map(str, QUANTILES), np.quantile(initial, QUANTILES).round(4).tolist(), strict=True)
        ),  # fmt: skip
        "initial_distance_mean": float(initial.mean()),
        "initial_within_threshold": float((initial < threshold).mean()),
        "final_step_success": float(within[:, -1].mean()),
        "within_threshold_at_some_step": float(within.max(axis=1).mean()),
        "mean_return": float(-(~within).sum(axis=1).mean()),
        "final_distance_mean": float(distances[:, -1].mean()),
    }


def panda_gym(args: Args) -> dict:
    if importlib.util.find_spec("panda_gym") is None:
        print("error: panda-gym not installed (pip install panda-gym==3.0.7)", file=sys.stderr)
        raise SystemExit(1)
    import gymnasium as gym
    import panda_gym  # noqa: F401

    env = gym.make("PandaReach-v3", reward_type="sparse", control_type="ee").unwrapped
    rng = np.random.default_rng(args.seed)
    out = {}
    for policy in ("zero", "random"):
        initial, distances = [], []
        for episode in range(args.episodes):
            obs, _ = env.reset(seed=args.seed + episode)
            initial.append(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
            row = []
            for _ in range(STEPS):  # the unwrapped env: no TimeLimit, and success does not stop it
                a = np.zeros(3) if policy == "zero" else rng.uniform(-1, 1, 3)
                obs, *_ = env.step(a.astype(np.float32))
                row.append(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
            distances.append(row)
        out[policy] = summary(np.array(initial), np.array(distances), env.task.distance_threshold)
    return out


def ours(args: Args) -> dict:
    import jax
    import jax.numpy as jnp

    from envs import make_env
    from mjxher.core.rollout import rollout

    env = make_env(args.env)
    policies = {
        "zero": lambda obs, key: jnp.zeros((obs.shape[0], env.action_size)),
        "random": lambda obs, key: jax.random.uniform(
            key, (obs.shape[0], env.action_size), minval=-1, maxval=1
        ),
    }
    out = {}
    for name, policy in policies.items():
        run = jax.jit(lambda key, p=policy: rollout(env, p, key, args.episodes, STEPS))
        obs, _ = run(jax.random.PRNGKey(args.seed))
        d = np.linalg.norm(np.asarray(env.achieved_goal(obs) - env.desired_goal(obs)), axis=-1)
        out[name] = summary(d[:, 0], d[:, 1:], float(env.default_threshold))
    return out


def main(args: Args) -> None:
    if args.sim == "panda-gym":
        names = ("panda-gym", "pybullet", "gymnasium", "numpy")
        versions = {name: importlib.metadata.version(name) for name in names}
        result = {"sim": "panda-gym PandaReach-v3", "versions": versions}
        result.update(panda_gym(args))
    else:
        from mjxher.host.provenance import provenance

        result = {**provenance(), "sim": args.env, **ours(args)}
    result.update(episodes=args.episodes, seed=args.seed, steps=STEPS)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main(tyro.cli(Args))
