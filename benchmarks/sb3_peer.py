"""A peer for experiment 1: Stable-Baselines3's SAC, no HER, on panda-gym's sparse PandaReach-v3.

    pip install stable-baselines3==2.9.2 panda-gym==3.0.7 tyro   # a venv of its own
    python benchmarks/sb3_peer.py --seeds 0 1 2 --epochs 10 --out results/cpu-COMMIT-sb3-peer

A system no one here wrote, on the reference simulator, with the report's settings
(docs/RESULTS.md, experiment 1; /work/shared/reference/TASKS.md): alpha fixed at 0.05,
actor and critics 3 x 256 ReLU, batch 256, Adam 3e-4, gamma 0.99, tau 0.005, buffer 1e6.
An epoch is `--cycles` cycles; a cycle collects `--episodes` episodes of 50 steps (one
DummyVecEnv of that many envs, one SB3 rollout of 50 vector steps) and then does
`--updates` gradient updates. After each epoch, `--eval-episodes` deterministic episodes
give the success rate (the share whose final step is within 0.05 m of the goal) and the
mean return. PandaReach-v3 ends an episode at the first success; here every episode runs
its 50 steps (`terminated` is dropped: the 50-step TimeLimit truncates, SB3 bootstraps).

The seeds train in lockstep, epoch by epoch (each with its own RNG states, saved and
restored around its turn), so a run cut short leaves them at the same epoch. results.csv
gets a row per seed and epoch as it is done; provenance.json the versions and settings.
This is a tool of the benchmarks, not a dependency of mjxher: it imports nothing of it.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import importlib.metadata
import importlib.util
import json
import os
import platform
import random
import subprocess
import sys
import time
from pathlib import Path

import tyro

ROOT = Path(__file__).resolve().parents[1]
NEEDED = {"stable_baselines3": "stable-baselines3", "panda_gym": "panda-gym", "torch": "torch"}
INSTALL = "pip install stable-baselines3==2.9.2 panda-gym==3.0.7"
VERSIONED = ("stable-baselines3", "torch", "panda-gym", "pybullet", "gymnasium", "numpy", "tyro")
EPISODE_STEPS = 50  # PandaReach-v3's TimeLimit, and the report's episode
COLUMNS = ("seed", "epoch", "eval_success_rate", "eval_return", "eval_final_distance",
           "env_steps", "updates", "seconds")  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Args:
    seeds: tuple[int, ...] = (0, 1, 2)
    """Seeds, trained in lockstep (one epoch of each in turn)."""
    epochs: int = 10
    """Epochs per seed (the report ran 40)."""
    cycles: int = 50
    """Cycles per epoch."""
    episodes: int = 16
    """Episodes collected per cycle: the number of parallel envs."""
    updates: int = 40
    """Gradient updates per cycle."""
    eval_episodes: int = 100
    """Deterministic evaluation episodes after each epoch (the report ran 500)."""
    out: Path = Path("results/sb3-peer")
    """Folder for results.csv and provenance.json."""
    minutes: float = 0.0
    """Start no new round of epochs after this many minutes (0: no limit)."""
    threads: int = 1
    """torch threads."""


def missing() -> str | None:
    """Why this tool cannot run here, or None."""
    absent = [pip for module, pip in NEEDED.items() if importlib.util.find_spec(module) is None]
    if absent:
        return f"{', '.join(absent)} not installed: this tool needs them ({INSTALL})"
    return None


def versions() -> dict[str, str]:
    found = {}
    for name in VERSIONED:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "missing"
    return found


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit() -> str:
    try:
        run = dict(cwd=ROOT, capture_output=True, text=True, check=True)
        head = subprocess.run(["git", "rev-parse", "HEAD"], **run).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], **run)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{head}-dirty" if dirty.stdout.strip() else head


def make_env(seed: int | None = None):
    """PandaReach-v3, sparse, ee control, whose episodes run all 50 steps."""
    import gymnasium as gym
    import panda_gym  # noqa: F401  (registers the envs)

    class FullLength(gym.Wrapper):
        """Drops v3's termination at success: the TimeLimit alone ends an episode."""

        def step(self, action):
            obs, reward, _, truncated, info = self.env.step(action)
            return obs, reward, False, truncated, info

    env = FullLength(gym.make("PandaReach-v3", reward_type="sparse", control_type="ee"))
    if seed is not None:
        env.reset(seed=seed)
    return env


def evaluate(model, envs, episodes: int, seed: int) -> dict:
    """Deterministic episodes, `len(envs)` at a time, seeded `seed + episode`."""
    import numpy as np

    success, returns, distance = [], [], []
    for start in range(0, episodes, len(envs)):
        batch = envs[: min(len(envs), episodes - start)]
        obs = [env.reset(seed=seed + start + i)[0] for i, env in enumerate(batch)]
        total = np.zeros(len(batch))
        for _ in range(EPISODE_STEPS):
            stacked = {key: np.stack([o[key] for o in obs]) for key in obs[0]}
            actions, _ = model.predict(stacked, deterministic=True)
            steps = [env.step(a) for env, a in zip(batch, actions, strict=True)]
            obs = [s[0] for s in steps]
            total += [s[1] for s in steps]
        final = np.array([np.linalg.norm(o["achieved_goal"] - o["desired_goal"]) for o in obs])
        success += list(final < 0.05)
        returns += list(total)
        distance += list(final)
    return {
        "eval_success_rate": float(np.mean(success)),
        "eval_return": float(np.mean(returns)),
        "eval_final_distance": float(np.mean(distance)),
    }


class Seeded:
    """The global RNG states (random, NumPy, torch) one seed's model draws from, kept
    between its turns so that the seeds in lockstep do not share a stream."""

    def __init__(self, seed: int):
        import numpy as np
        import torch

        random.seed(seed)
        # SB3's replay buffer samples from NumPy's legacy global RNG: that is the state to keep.
        np.random.seed(seed)  # noqa: NPY002
        torch.manual_seed(seed)
        self.save()

    def save(self):
        import numpy as np
        import torch

        numpy_state = np.random.get_state()  # noqa: NPY002
        self.states = (random.getstate(), numpy_state, torch.get_rng_state())

    def __enter__(self):
        import numpy as np
        import torch

        random.setstate(self.states[0])
        np.random.set_state(self.states[1])  # noqa: NPY002
        torch.set_rng_state(self.states[2])
        return self

    def __exit__(self, *exc):
        self.save()


def make_model(args: Args, seed: int):
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([make_env for _ in range(args.episodes)])
    env.seed(seed)
    return SAC(
        "MultiInputPolicy",
        env,
        learning_rate=3e-4,
        buffer_size=1_000_000,
        learning_starts=0,  # the policy acts from the first step; updates after the first cycle
        batch_size=256,
        tau=0.005,
        gamma=0.99,
        train_freq=(EPISODE_STEPS, "step"),  # vector steps: one cycle = `episodes` episodes
        gradient_steps=args.updates,
        ent_coef=0.05,
        policy_kwargs={"net_arch": [256, 256, 256]},
        seed=seed,
        device="cpu",
        verbose=0,
    )


def main(args: Args) -> None:
    why = missing()
    if why:
        print(f"error: {why}", file=sys.stderr)
        raise SystemExit(1)
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import torch

    torch.set_num_threads(args.threads)

    args.out.mkdir(parents=True, exist_ok=True)
    steps_per_epoch = args.cycles * args.episodes * EPISODE_STEPS
    provenance = {
        "tool": "benchmarks/sb3_peer.py",
        "env": "PandaReach-v3, reward_type sparse, control ee, 50 steps, no termination",
        "settings": {**dataclasses.asdict(args), "out": str(args.out)},
        "sac": {
            "policy": "MultiInputPolicy",
            "net_arch": [256, 256, 256],
            "ent_coef": 0.05,
            "learning_rate": 3e-4,
            "batch_size": 256,
            "gamma": 0.99,
            "tau": 0.005,
            "buffer_size": 1_000_000,
            "learning_starts": 0,
            "train_freq": [EPISODE_STEPS, "step"],
            "gradient_steps": args.updates,
            "n_envs": args.episodes,
        },  # fmt: skip
        "expected_per_epoch": {"env_steps": steps_per_epoch, "updates": args.cycles * args.updates},
        "eval": "deterministic, seeded 1_000_000 * (seed + 1) + episode, success = final "
        "step's ee within 0.05 m of the goal",
        "versions": versions(),
        "python": sys.version.split()[0],
        "device": "cpu",
        "cpu": cpu_model(),
        "torch_threads": torch.get_num_threads(),
        "commit": git_commit(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    (args.out / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")

    path = args.out / "results.csv"
    with path.open("w", newline="") as f:
        csv.writer(f).writerow(COLUMNS)
    eval_envs = [make_env() for _ in range(min(args.episodes, args.eval_episodes))]
    runs = {}
    for seed in args.seeds:
        rng = Seeded(seed)
        with rng:
            runs[seed] = (make_model(args, seed), rng, [0.0])
    began = time.perf_counter()
    for epoch in range(1, args.epochs + 1):
        if args.minutes and time.perf_counter() - began > 60 * args.minutes:
            print(f"time limit: stopped before epoch {epoch}", flush=True)
            break
        for seed, (model, rng, seconds) in runs.items():
            start = time.perf_counter()
            with rng:
                model.learn(total_timesteps=steps_per_epoch, reset_num_timesteps=False)
                train_seconds = time.perf_counter() - start
                metrics = evaluate(model, eval_envs, args.eval_episodes, 1_000_000 * (seed + 1))
            seconds[0] += time.perf_counter() - start
            row = {"seed": seed, "epoch": epoch, **metrics, "env_steps": model.num_timesteps,
                   "updates": model._n_updates, "seconds": round(seconds[0], 1)}  # fmt: skip
            with path.open("a", newline="") as f:
                csv.writer(f).writerow([row[c] for c in COLUMNS])
            print(f"seed {seed} epoch {epoch}: success {row['eval_success_rate']:.3f} return "
                  f"{row['eval_return']:.2f} final distance {row['eval_final_distance']:.3f} "
                  f"env steps {row['env_steps']} updates {row['updates']} "
                  f"train {train_seconds:.0f} s, total {row['seconds']} s", flush=True)  # fmt: skip


if __name__ == "__main__":
    main(tyro.cli(Args))
