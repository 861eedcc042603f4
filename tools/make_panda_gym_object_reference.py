"""The object tasks' scripted policies and random actions in panda-gym's own PyBullet envs.

    python -m tools.make_panda_gym_object_reference --panda-gym-python /work/venv-sb3/bin/python
    python -m tools.make_panda_gym_object_reference --ours   # also our envs, and the table

For each of PandaPush-v3, PandaSlide-v3 and PandaPickAndPlace-v3 (ee control, sparse
reward), `--episodes` episodes of 50 steps from resets seeded `seed + episode` (v3
draws a fresh OS seed at every unseeded reset), all 50 steps of each (v3 would end at
the first success; success here is the final step's, as in ours), under two policies:
the task's scripted policy (`tools/object_tasks/`, the same JAX function our tests
run: it acts from this interpreter on panda-gym's observation, observation then
desired goal, which is our layout, checked at each reset) and uniform random actions
in [-1, 1] (numpy's `default_rng(seed)`, the same on our side). Written to `--out`
(`tests/reference/panda_gym_objects.json`): each task's resets (goal, object start),
the statistics of `episode_summary` and provenance, for
`tests/test_object_tasks_vs_panda_gym.py`, which runs ours from the same resets.

panda-gym (3.0.7, with pybullet) is not a dependency of the project: it runs in a
process of its own (`tools/panda_gym_worker.py`) under `--panda-gym-python`, an
interpreter that has it (numpy, gymnasium, panda-gym; no JAX needed).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pickle
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from mjxher.host.provenance import ROOT, commit
from tools.object_tasks import pick_and_place, push, slide

WORKER = Path(__file__).parent / "panda_gym_worker.py"
EPISODE_STEPS = 50
MOVED = 0.01  # m: an object "moved" in an episode when its xy travelled more than this
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9, 0.99)


class Task(NamedTuple):
    panda_gym_id: str
    policy: Callable  # policy(obs, t) -> action, batched over the leading axis
    action_size: int
    object_slice: slice  # the object's position (the achieved goal) in the observation
    goal_slice: slice  # the desired goal


TASKS = {
    "panda-push": Task("PandaPush-v3", lambda obs, t: push.scripted_action(obs), 3,
                       slice(6, 9), slice(18, 21)),
    "panda-slide": Task("PandaSlide-v3", slide.scripted_action, 3, slice(6, 9), slice(18, 21)),
    "panda-pick-and-place": Task("PandaPickAndPlace-v3",
                                 lambda obs, t: pick_and_place.scripted_action(obs), 4,
                                 slice(7, 10), slice(19, 22)),
}  # fmt: skip


def random_actions(seed: int, episodes: int, action_size: int) -> np.ndarray:
    """The random policy's actions `[episodes, steps, act]`, uniform in [-1, 1]."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (episodes, EPISODE_STEPS, action_size)).astype(np.float32)


def _stats(values: np.ndarray) -> dict:
    out = {"mean": float(values.mean())}
    out.update({f"q{round(q * 100):02d}": float(np.quantile(values, q)) for q in QUANTILES})
    out["max"] = float(values.max())
    return out


def episode_summary(task: Task, obs0: np.ndarray, obs: np.ndarray) -> dict:
    """What the comparison reads of episodes from reset observations `obs0 [E, obs]` and the
    observations after each step `obs [E, T, obs]`: final-step success (object within 0.05 m
    of the goal) and at any step (v3's own), the object's xy displacement from its start to
    the episode's end (its distribution, the share above MOVED), the ee's motion per step
    over all steps, and the share of episodes whose object ended below the table top."""
    obs0, obs = np.asarray(obs0, np.float64), np.asarray(obs, np.float64)
    everything = np.concatenate([obs0[:, None], obs], axis=1)
    distance = np.linalg.norm(obs[..., task.object_slice] - obs[..., task.goal_slice], axis=-1)
    start, end = obs0[:, task.object_slice], obs[:, -1, task.object_slice]
    displacement = np.linalg.norm(end[:, :2] - start[:, :2], axis=-1)
    ee_step = np.linalg.norm(np.diff(everything[..., 0:3], axis=1), axis=-1)
    return {
        "episodes": len(obs0),
        "success": float((distance[:, -1] < 0.05).mean()),
        "success_any_step": float((distance < 0.05).any(axis=1).mean()),
        "final_distance_median": float(np.median(distance[:, -1])),
        "displacement": {
            **_stats(displacement),
            "moved_share": float((displacement > MOVED).mean()),
        },
        "ee_step": _stats(ee_step),
        "fell_share": float((end[:, 2] < -0.05).mean()),
        "per_episode": {
            "success": (distance[:, -1] < 0.05).astype(int).tolist(),
            "displacement": np.round(displacement, 6).tolist(),
        },
    }


class PandaGymWorker:
    """`tools/panda_gym_worker.py` under another interpreter: panda-gym's envs of one
    task, reset and stepped in lockstep."""

    def __init__(self, python: str):
        self.process = subprocess.Popen([python, str(WORKER)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE)  # fmt: skip

    def call(self, *request):
        pickle.dump(request, self.process.stdin)
        self.process.stdin.flush()
        try:
            return pickle.load(self.process.stdout)
        except EOFError:
            sys.exit(f"error: the panda-gym worker stopped (exit {self.process.wait()}); "
                     "its traceback is above")  # fmt: skip

    def close(self):
        pickle.dump(("close",), self.process.stdin)
        self.process.stdin.close()
        self.process.wait(timeout=60)


def float32_list(a: np.ndarray) -> list:
    """float32 values as JSON lists, in the 9 digits that give each back exactly."""
    return [[float(f"{x:.9g}") for x in row] for row in np.asarray(a, np.float32)]


def check_layout(task: Task, obs: np.ndarray, parts: dict) -> None:
    """panda-gym's flat observation is the layout the policies read: the ee's position and
    velocity first, pick-and-place's finger width next, the object's position where
    `task.object_slice` says, equal to the achieved goal."""
    np.testing.assert_array_equal(obs[:, 0:3], parts["ee"].astype(np.float32))
    np.testing.assert_array_equal(obs[:, 3:6], parts["ee_velocity"].astype(np.float32))
    np.testing.assert_array_equal(obs[:, task.object_slice], parts["achieved"])
    np.testing.assert_array_equal(obs[:, task.object_slice], parts["object"].astype(np.float32))
    if task.action_size == 4:
        np.testing.assert_array_equal(obs[:, 6], parts["width"].astype(np.float32))
    assert obs.shape[1] == task.goal_slice.stop


def panda_gym_episodes(worker: PandaGymWorker, task: Task, seeds: np.ndarray, actions, chunk):
    """Episodes from resets of `seeds`, the scripted policy's (`actions` None) or these
    `[E, T, act]`: reset observations `[E, obs]`, observations after each step `[E, T, obs]`."""
    policy = jax.jit(task.policy)
    first, later = [], []
    for begin in range(0, len(seeds), chunk):
        part = seeds[begin : begin + chunk]
        obs, parts = worker.call("reset", part)
        check_layout(task, obs, parts)
        first.append(obs)
        steps = []
        for t in range(EPISODE_STEPS):
            if actions is None:
                action = np.asarray(policy(jnp.asarray(obs, jnp.float32), t))
            else:
                action = actions[begin : begin + len(part), t]
            obs = worker.call("step", action)
            steps.append(obs)
        later.append(np.stack(steps, axis=1))
    return np.concatenate(first), np.concatenate(later)


def our_episodes(name: str, goals: np.ndarray, objects: np.ndarray, actions: np.ndarray):
    """Our env's episodes from the resets of (`goals`, `objects`) `[E, 3]`, the arm at its
    neutral pose: the scripted policy's and, from the same resets, `actions`' `[E, T, act]`,
    one compiled program. Reset observations and observations after each step of each
    policy, as a dict {"scripted": (obs0, obs), "random": (obs0, obs)}."""
    from envs import make_env
    from envs.panda import NEUTRAL
    from mjxher.core.rollout import rollout_from

    env, task, n = make_env(name), TASKS[name], len(goals)

    @jax.jit
    def episodes(goals, objects, actions):
        reset = jax.vmap(lambda g, o: env.reset_to(jnp.asarray(NEUTRAL), g, o))
        state = reset(jnp.concatenate([goals, goals]), jnp.concatenate([objects, objects]))
        is_random = jnp.arange(2 * n)[:, None] >= n

        def act(obs, x):
            t, given = x
            return jnp.where(is_random, given, task.policy(obs, t))

        pad = jnp.zeros_like(actions)
        given = jnp.swapaxes(jnp.concatenate([pad, actions]), 0, 1)
        _, obs, _ = rollout_from(env, act, state, (jnp.arange(EPISODE_STEPS), given))
        return obs

    obs = np.asarray(episodes(*(jnp.asarray(a, jnp.float32) for a in (goals, objects, actions))))
    return {"scripted": (obs[:n, 0], obs[:n, 1:]), "random": (obs[n:, 0], obs[n:, 1:])}


@dataclasses.dataclass(frozen=True)
class Args:
    panda_gym_python: str = sys.executable
    """An interpreter with panda-gym 3.0.7 (and pybullet, gymnasium) installed."""
    out: Path = Path("tests/reference/panda_gym_objects.json")
    """Where the reference goes."""
    episodes: int = 200
    """Episodes of each task and policy."""
    seed: int = 0
    """Episode i's reset seed is seed + i; the random actions' generator's seed."""
    chunk: int = 10
    """panda-gym envs stepped in lockstep (each PyBullet env holds about 90 MB)."""
    tasks: tuple[str, ...] = tuple(TASKS)
    """Our names of the tasks to measure."""
    ours: bool = False
    """Also run our envs from the same resets and print both side by side (reads --out
    instead of measuring panda-gym if --reuse)."""
    reuse: bool = False
    """With --ours: compare with the reference already at --out, measure nothing in panda-gym."""


def measure_panda_gym(args: Args) -> dict:
    worker = PandaGymWorker(args.panda_gym_python)
    seeds = np.arange(args.seed, args.seed + args.episodes)
    reference = {"tasks": {}}
    try:
        for name in args.tasks:
            task = TASKS[name]
            info = worker.call("make", task.panda_gym_id, min(args.chunk, args.episodes))
            assert info["max_episode_steps"] == EPISODE_STEPS and info["distance_threshold"] == 0.05
            actions = random_actions(args.seed, args.episodes, task.action_size)
            entry = {"panda_gym_id": task.panda_gym_id, "kwargs": info["kwargs"]}
            for policy, given in (("scripted", None), ("random", actions)):
                obs0, obs = panda_gym_episodes(worker, task, seeds, given, args.chunk)
                entry[policy] = episode_summary(task, obs0, obs)
                print(f"{name} {policy}: success {entry[policy]['success']:.3f}", flush=True)
            entry["goals"] = float32_list(obs0[:, task.goal_slice])
            entry["objects"] = float32_list(obs0[:, task.object_slice])
            reference["tasks"][name] = entry
    finally:
        worker.close()
    reference["meta"] = {
        "panda_gym": info["versions"],
        "panda_gym_python": info["python"],
        "control_type": "ee",
        "reward_type": "sparse",
        "episodes": args.episodes,
        "episode_steps": EPISODE_STEPS,
        "reset_seeds": f"{args.seed} + episode (0 to {args.episodes - 1})",
        "random_actions": f"numpy default_rng({args.seed}).uniform(-1, 1, (episodes, 50, act))"
        ", float32",
        "policy_jax": jax.__version__,
        "commit": commit(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": "python -m tools.make_panda_gym_object_reference " + " ".join(sys.argv[1:]),
    }  # fmt: skip
    return reference


def ours_beside(reference: dict, tasks) -> dict:
    """Our summaries from the reference's resets and random actions, per task and policy."""
    seed = int(reference["meta"]["reset_seeds"].split()[0])
    out = {}
    for name in tasks:
        entry, task = reference["tasks"][name], TASKS[name]
        goals, objects = np.asarray(entry["goals"]), np.asarray(entry["objects"])
        actions = random_actions(seed, len(goals), task.action_size)
        episodes = our_episodes(name, goals, objects, actions)
        out[name] = {policy: episode_summary(task, *episodes[policy]) for policy in episodes}
    return out


def print_table(reference: dict, ours: dict) -> None:
    print("| task | policy | success % (ours / panda-gym) | object xy travel mean cm | median cm "
          "| moved > 1 cm % | ee per step mean mm | ee p90 mm |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, by_policy in ours.items():
        for policy, mine in by_policy.items():
            theirs = reference["tasks"][name][policy]
            cells = [
                (mine["success"] * 100, theirs["success"] * 100, ".1f"),
                (mine["displacement"]["mean"] * 100, theirs["displacement"]["mean"] * 100, ".2f"),
                (mine["displacement"]["q50"] * 100, theirs["displacement"]["q50"] * 100, ".2f"),
                (mine["displacement"]["moved_share"] * 100,
                 theirs["displacement"]["moved_share"] * 100, ".1f"),
                (mine["ee_step"]["mean"] * 1e3, theirs["ee_step"]["mean"] * 1e3, ".1f"),
                (mine["ee_step"]["q90"] * 1e3, theirs["ee_step"]["q90"] * 1e3, ".1f"),
            ]  # fmt: skip
            text = " | ".join(f"{a:{f}} / {b:{f}}" for a, b, f in cells)
            print(f"| {name} | {policy} | {text} |")


def main(args: Args) -> None:
    unknown = set(args.tasks) - set(TASKS)
    if unknown:
        sys.exit(f"error: unknown tasks {sorted(unknown)}; known: {list(TASKS)}")
    out = args.out if args.out.is_absolute() else ROOT / args.out
    if args.reuse:
        reference = json.loads(out.read_text())
    else:
        reference = measure_panda_gym(args)
        out.write_text(json.dumps(reference, indent=1) + "\n")
        print(f"wrote {out}")
    if args.ours:
        ours = ours_beside(reference, args.tasks)
        print(json.dumps({n: {p: {k: v for k, v in s.items() if k != "per_episode"}
                              for p, s in d.items()} for n, d in ours.items()}))  # fmt: skip
        print_table(reference, ours)


if __name__ == "__main__":
    main(tyro.cli(Args))
