"""Reference trajectories of Gymnasium's own Reacher-v5, for the parity tests.

    python -m tools.make_reacher_reference --out tests/reference/reacher_v5_set.npz

Steps `gymnasium.make("Reacher-v5")` (MuJoCo's C library, float64, MuJoCo's default
solver settings) from `reset(seed=first_seed + i)` under several families of action
sequences: uniform random ones like the 64 episodes of `reacher_v5_traj.npz`, and
ones that drive the elbow (joint1) into its limit of +-3 rad at many speeds, hold it
there, pull it out and hit it again. Writes the same fields as `reacher_v5_traj.npz`
(`qpos0`, `qvel0`, `actions`, `observations`, `fingertip_xy`, `dense_reward`, `note`)
plus `family` (each episode's family, an index into `families`) and `meta` (the
settings and versions, JSON). Actions are float32 values stored as float64, so the
file compresses and a float32 replay feeds the same actions.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import platform
import sys
from pathlib import Path

import numpy as np
import tyro

FAMILIES = ("uniform", "small", "saturate", "push-release", "bang-bang", "creep", "sine", "whip")
STEPS = 50
LIMIT = 3.0  # joint1's range is (-3, 3) in Reacher-v5's MJCF


@dataclasses.dataclass(frozen=True)
class Args:
    out: Path = Path("tests/reference/reacher_v5_set.npz")
    """Where to write the trajectories (compressed npz)."""
    episodes_per_family: int = 64
    """Episodes of each action family."""
    first_seed: int = 1000
    """Episode i resets with seed first_seed + i and draws its actions from it."""


def family_actions(family: str, rng: np.random.Generator) -> np.ndarray:
    """One episode's actions (STEPS x 2) in [-1, 1], float32 values."""
    t = np.arange(STEPS)
    side = rng.choice([-1.0, 1.0])
    if family == "uniform":  # as the random episodes of reacher_v5_traj.npz
        actions = rng.uniform(-1, 1, (STEPS, 2))
    elif family == "small":
        actions = rng.uniform(-0.3, 0.3, (STEPS, 2))
    elif family == "saturate":  # elbow pinned at the limit, the shoulder random
        actions = np.stack([rng.uniform(-1, 1, STEPS), np.full(STEPS, side)], axis=1)
    elif family == "push-release":  # into the limit, then out the other way
        switch = rng.integers(8, 35)
        elbow = np.where(t < switch, side * rng.uniform(0.2, 1), -side * rng.uniform(0.2, 1))
        actions = np.stack([rng.uniform(-0.5, 0.5, STEPS), elbow], axis=1)
    elif family == "bang-bang":  # repeated hits at varied speeds, and releases
        period = rng.integers(3, 13)
        elbow = side * np.where((t // period) % 2 == 0, 1.0, -1.0) * rng.uniform(0.3, 1, STEPS)
        actions = np.stack([rng.uniform(-1, 1, STEPS), elbow], axis=1)
    elif family == "creep":  # slow approach: small torques, low impact speeds
        elbow = side * rng.uniform(0.02, 0.3) + rng.uniform(-0.02, 0.02, STEPS)
        actions = np.stack([rng.uniform(-0.1, 0.1, STEPS), elbow], axis=1)
    elif family == "sine":
        period, phase = rng.uniform(8, 40, 2), rng.uniform(0, 2 * np.pi, 2)
        amplitude = rng.uniform(0.3, 1, 2)
        actions = amplitude * np.sin(2 * np.pi * t[:, None] / period + phase)
    elif family == "whip":  # the shoulder saturated: its coupling swings the elbow
        shoulder = side * np.where(t < rng.integers(10, 40), 1.0, -1.0)
        actions = np.stack([shoulder, rng.uniform(-0.3, 0.3, STEPS)], axis=1)
    else:
        raise ValueError(f"unknown action family {family!r}")
    return np.clip(actions, -1, 1).astype(np.float32).astype(np.float64)


def run_episode(env, seed: int, actions: np.ndarray) -> dict:
    """Reset with `seed`, step through `actions`; the fields of one reference episode."""
    observation, _ = env.reset(seed=seed)
    sim = env.unwrapped
    qpos0, qvel0 = sim.data.qpos.copy(), sim.data.qvel.copy()
    observations, fingertips, rewards = [observation], [], []
    for action in actions:
        observation, reward, terminated, truncated, _ = env.step(action)
        assert not terminated and not (truncated and len(rewards) < STEPS - 1)
        observations.append(observation)
        fingertips.append(sim.get_body_com("fingertip")[:2].copy())
        rewards.append(reward)
    return {
        "qpos0": qpos0,
        "qvel0": qvel0,
        "actions": actions,
        "observations": np.array(observations),
        "fingertip_xy": np.array(fingertips),
        "dense_reward": np.array(rewards),
    }


def limit_crossings(observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per episode, how many steps end with joint1 past its limit after one that did
    not; and the elbow's speed before each such step (rad/s), all episodes together.

    The observation holds cos and sin of the angle: unwrapped along the episode (the
    elbow turns by under 1 rad a step, from a reset within 0.1 rad of 0), they give
    the angle itself, also where it goes past the limit beyond pi."""
    elbow = np.unwrap(np.arctan2(observations[..., 3], observations[..., 1]), axis=1)
    past = np.abs(elbow) > LIMIT
    entering = past[:, 1:] & ~past[:, :-1]
    return entering.sum(axis=1), np.abs(observations[:, :-1, 7][entering])


def main(args: Args) -> None:
    import gymnasium as gym
    import mujoco

    from mjxher.host.provenance import commit

    if args.episodes_per_family < 1:
        fail("--episodes-per-family must be at least 1")
    env = gym.make("Reacher-v5")
    opt = env.unwrapped.model.opt
    episodes, family_index = [], []
    for f, family in enumerate(FAMILIES):
        for i in range(args.episodes_per_family):
            seed = args.first_seed + f * args.episodes_per_family + i
            actions = family_actions(family, np.random.default_rng(seed))
            episodes.append(run_episode(env, seed, actions))
            family_index.append(f)
    data = {key: np.stack([e[key] for e in episodes]) for key in episodes[0]}
    crossings, speeds = limit_crossings(data["observations"])
    meta = {
        "script": "tools/make_reacher_reference.py",
        "commit": commit(),
        "env": "gymnasium.make('Reacher-v5'), default arguments",
        "episodes_per_family": args.episodes_per_family,
        "first_seed": args.first_seed,
        "seeds": "episode i: reset(seed=first_seed + i); its actions from "
        "numpy.random.default_rng(first_seed + i)",
        "solver": {
            "iterations": int(opt.iterations),
            "ls_iterations": int(opt.ls_iterations),
            "tolerance": float(opt.tolerance),
            "timestep": float(opt.timestep),
            "integrator": mujoco.mjtIntegrator(opt.integrator).name,
            "warmstart": not opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART,
        },
        "versions": {
            "gymnasium": gym.__version__,
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "episodes_crossing_the_limit": int((crossings > 0).sum()),
        "limit_crossings": int(crossings.sum()),
        "elbow_speed_before_a_crossing_rad_s": {
            "min": round(float(speeds.min()), 3),
            "median": round(float(np.median(speeds)), 3),
            "max": round(float(speeds.max()), 3),
        },
    }
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        save(args.out, data, family_index, meta)
    except OSError as error:
        fail(f"cannot write {args.out}: {error.strerror or error}")
    print(json.dumps(meta, indent=2))
    for f, family in enumerate(FAMILIES):
        mine = np.array(family_index) == f
        print(f"{family:>12}: {int((crossings[mine] > 0).sum())} of {int(mine.sum())} "
              f"episodes cross joint1's limit, {int(crossings[mine].sum())} crossings")  # fmt: skip
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")


def save(out: Path, data: dict, family_index: list[int], meta: dict) -> None:
    np.savez_compressed(
        out,
        **data,
        family=np.array(family_index, np.int8),
        families=np.array(FAMILIES),
        note=np.array(
            "observations[:, 0] is the reset observation; observations[:, t+1] follows "
            "actions[:, t]; fingertip_xy and dense_reward after each step"
        ),
        meta=np.array(json.dumps(meta)),
    )


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


if __name__ == "__main__":
    main(tyro.cli(Args))
