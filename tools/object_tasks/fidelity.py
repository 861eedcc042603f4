"""MJX against C MuJoCo on the object tasks, by checks that chaos does not grow.

- Teacher-forced steps: along whole C MuJoCo episodes (the scripted policy, the scripted
  policy with noise, random actions), C's state at each env step's start is put into
  MJX, which takes that one env step (the closed-form arm's plan, then the env's MuJoCo
  steps of the hand and object); the gap to C's next state is one step's error, never
  compounded.
- Divergence against C's own: MJX's scripted episodes replayed open loop in C (MJX's
  actions), and again from a start perturbed at float32 rounding (qpos x (1 + 1e-7 n),
  n standard normal; the arm's angles too). The step at which MJX and C part (ee or object more than
  PART_M apart) against the step at which C parts from itself; for reference, the step
  at which MJX parts from itself so perturbed, and C from C rounded to float32 at every
  MuJoCo step.

`python -m tools.object_tasks.fidelity` prints both per task (docs/TASKS.md).
"""

import argparse
import copy
import functools
import os
import platform
import subprocess
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np

from envs.panda_pick_and_place import FINGERS, PandaPickAndPlace
from envs.panda_push import HAND, PandaPush
from envs.panda_slide import PandaSlide
from tools.object_tasks import pick_and_place, push, slide
from tools.object_tasks.episodes import (
    CSim,
    MjxEnvSteps,
    c_env_steps,
    jax_float,
    run_c_episode,
    start_of,
)

PART_M = 5e-3  # m of ee or object gap at which two runs count as parted
PERTURBATION = 1e-7  # relative, on qpos and the arm's angles: float32's rounding
POLICIES = ("scripted", "noisy", "random")
NOISE = 0.5  # the noisy policy: the scripted action + U(-NOISE, NOISE), clipped


@dataclass(frozen=True)
class Task:
    """What the checks need of one object task."""

    name: str
    env_class: type
    policy: object  # policy(obs, t) -> action, batched or not
    ee: slice
    object: slice
    goal: slice
    fingers: bool = False

    def start(self, env, object_pos: np.ndarray) -> np.ndarray:
        """The state (`start_of`) at a reset with the object at `object_pos`."""
        return start_of(env, object_pos)

    def sample(self, env, key) -> tuple[np.ndarray, np.ndarray]:
        """A reset's goal (3) and object position (3), as the env draws them."""
        draw = env.sample_task if self.fingers else env.sample_goal_and_object
        goal, object_pos = draw(key)
        return np.asarray(goal, np.float64), np.asarray(object_pos, np.float64)


TASKS = {
    "push": Task(
        "push", PandaPush, lambda obs, t: push.scripted_action(obs),
        slice(0, 3), slice(6, 9), slice(18, 21),
    ),
    "slide": Task(
        "slide", PandaSlide, slide.scripted_action,
        slice(0, 3), slice(6, 9), slice(18, 21),
    ),
    "pick_and_place": Task(
        "pick_and_place", PandaPickAndPlace,
        lambda obs, t: pick_and_place.scripted_action(obs),
        slice(0, 3), slice(7, 10), slice(19, 22), fingers=True,
    ),
}  # fmt: skip


def quaternion_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation angle (rad) between unit (w, x, y, z) quaternions `[..., 4]`."""
    w = np.abs(np.sum(a * b, axis=-1))
    cross = a[..., :1] * b[..., 1:] - b[..., :1] * a[..., 1:] + np.cross(a[..., 1:], b[..., 1:])
    return 2.0 * np.arctan2(np.linalg.norm(cross, axis=-1), w)


def qpos_gaps(task: Task, env, mjx_qpos: np.ndarray, c_qpos: np.ndarray) -> dict:
    """|MJX - C| per state: the hand's position (m, the largest coordinate), the fingers'
    (m), the object's position (m, the largest coordinate) and orientation (rad)."""
    start = env._object_qpos
    gap = np.abs(mjx_qpos - c_qpos)
    out = {"hand": gap[:, HAND].max(-1)}
    if task.fingers:
        out["fingers"] = gap[:, FINGERS].max(-1)
    out["object"] = gap[:, start : start + 3].max(-1)
    quat = slice(start + 3, start + 7)
    out["angle"] = quaternion_angle(mjx_qpos[:, quat], c_qpos[:, quat])
    return out


@functools.cache
def jitted_policy(name: str):
    """The task's scripted policy, compiled once."""
    return jax.jit(TASKS[name].policy)


def c_policy(task: Task, kind: str, seed: int):
    """`act(obs, t)` for a C episode: the scripted policy, with noise, or random actions."""
    policy, rng = jitted_policy(task.name), np.random.default_rng(seed)
    size = 4 if task.fingers else 3

    def act(obs, t):
        if kind == "random":
            return rng.uniform(-1.0, 1.0, size)
        action = np.asarray(policy(jax_float(obs), t), np.float64)
        if kind == "noisy":
            action = np.clip(action + rng.uniform(-NOISE, NOISE, size), -1.0, 1.0)
        return action

    return act


def teacher_forced(task: Task, env, steps: MjxEnvSteps, episodes: int, seed: int = 0) -> dict:
    """Per policy, `episodes` C episodes, each env step retaken by MJX from C's state:
    qpos_gaps of every step `{policy: {part: [episodes x T]}}`."""
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes * len(POLICIES))
    out, sim = {}, CSim(env)
    for p, kind in enumerate(POLICIES):
        states, actions = [], []
        for e in range(episodes):
            goal, object_pos = task.sample(env, keys[p * episodes + e])
            act = c_policy(task, kind, seed=1000 * p + e)
            episode, taken = c_env_steps(sim, task.start(env, object_pos), goal, act)
            states.append(episode)
            actions.append(taken)
        start = {k: np.concatenate([s[k][:-1] for s in states]) for k in states[0]}
        c_next = np.concatenate([s["qpos"][1:] for s in states])
        mjx_next = steps(start, np.concatenate(actions))["qpos"]
        out[kind] = qpos_gaps(task, env, mjx_next, c_next)
    return out


def mjx_start(env, starts: np.ndarray, goals: np.ndarray) -> dict:
    """MJX states at rest at `starts` `[B, nq + nuserdata]` (`start_of`), the goals'
    mocaps at `goals` `[B, 3]`."""
    qpos, userdata = starts[:, : env.mj_model.nq], starts[:, env.mj_model.nq :]
    mocap = jax.jit(jax.vmap(env._mocap_positions))(jax_float(qpos), jax_float(goals))
    zero = np.zeros((len(qpos), env.mj_model.nv))
    return {"qpos": qpos, "qvel": zero, "qacc_warmstart": zero, "mocap_pos": np.asarray(mocap),
            "userdata": userdata}  # fmt: skip


def mjx_rollout(task: Task, env, steps: MjxEnvSteps, keys) -> tuple[np.ndarray, ...]:
    """The scripted policy's MJX episodes from rest, one env step of the batch at a time:
    goals `[B, 3]`, starts `[B, nq + nuserdata]`, observations `[B, T + 1, obs]`, actions
    `[B, T, act]`."""
    draws = [task.sample(env, k) for k in keys]
    goals = np.stack([g for g, _ in draws])
    qpos = np.stack([task.start(env, o) for _, o in draws])
    state, policy = mjx_start(env, qpos, goals), jitted_policy(task.name)
    obs, actions = [steps.observe(state)], []
    for t in range(env.episode_length):
        actions.append(np.asarray(policy(jax_float(obs[-1]), t)))
        state = steps(state, actions[-1])
        obs.append(state["obs"])
    return goals, qpos, np.stack(obs, 1), np.stack(actions, 1)


def mjx_replay(env, steps: MjxEnvSteps, qpos, goals, actions: np.ndarray) -> np.ndarray:
    """MJX episodes from rest at `qpos` (starts, `start_of`) under `actions` `[B, T, act]`:
    observations `[B, T + 1, obs]`."""
    state = mjx_start(env, qpos, goals)
    obs = [steps.observe(state)]
    for t in range(actions.shape[1]):
        state = steps(state, actions[:, t])
        obs.append(state["obs"])
    return np.stack(obs, 1)


def parting_step(task: Task, a: np.ndarray, b: np.ndarray) -> int:
    """The first env step (1-based) after which two episodes' observations `[T + 1,
    obs]` have ee or object more than PART_M apart; T + 1 if they never do."""
    gap = np.maximum(
        np.abs(a[:, task.ee] - b[:, task.ee]).max(-1),
        np.abs(a[:, task.object] - b[:, task.object]).max(-1),
    )
    return int(np.argmax(gap > PART_M)) if np.any(gap > PART_M) else len(gap)


def rounded_to_float32(sim: CSim) -> CSim:
    """A copy of `sim` (its compiled control shared) whose qpos and qvel are rounded to
    float32 after every MuJoCo step: C with the rounding of MJX's float32 state."""
    sim = copy.copy(sim)
    substep = sim.substep  # the copy's own

    def rounded():
        substep()
        for field in (sim.d.qpos, sim.d.qvel):
            field[:] = field.astype(np.float32)

    sim.substep = rounded
    return sim


def divergence(
    task: Task, env, steps: MjxEnvSteps, episodes: int = 32, seed: int = 1, references=False
) -> dict:
    """Over `episodes` scripted MJX episodes, their actions replayed open loop: the steps
    at which C parts from MJX (`mjx_c`) and from C started at a qpos perturbed at
    float32's rounding (`c_c`), `[episodes]` each; the steps at which the object first
    moved (1 mm, in C). With `references`, also MJX's from the perturbed start against
    MJX's (`mjx_mjx`) and C rounded to float32 at every 2 ms step against C (`c32_c`)."""
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    goals, qpos, mjx_obs, actions = mjx_rollout(task, env, steps, keys)
    rng, sim = np.random.default_rng(seed), CSim(env)
    perturbed = qpos * (1.0 + PERTURBATION * rng.standard_normal(qpos.shape))
    out = {key: [] for key in ("mjx_c", "c_c", "moved")}
    if references:
        mjx2 = mjx_replay(env, steps, perturbed, goals, actions)
        out["mjx_mjx"] = [parting_step(task, mjx2[e], mjx_obs[e]) for e in range(episodes)]
        rounded_sim, out["c32_c"] = rounded_to_float32(sim), []
    for e in range(episodes):
        replay = lambda _, t, e=e: actions[e, t]  # noqa: E731
        c = run_c_episode(sim, qpos[e], goals[e], replay)[0]
        c2 = run_c_episode(sim, perturbed[e], goals[e], replay)[0]
        out["mjx_c"].append(parting_step(task, mjx_obs[e], c))
        out["c_c"].append(parting_step(task, c2, c))
        if references:
            c32 = run_c_episode(rounded_sim, qpos[e], goals[e], replay)[0]
            out["c32_c"].append(parting_step(task, c32, c))
        travel = np.linalg.norm(c[:, task.object] - c[0, task.object], axis=-1)
        out["moved"].append(int(np.argmax(travel > 1e-3)) if np.any(travel > 1e-3) else len(travel))
    return {key: np.array(v) for key, v in out.items()}


def provenance() -> str:
    """CPU model, commit, XLA's instruction-set cap: one line."""
    cpu = next(
        (line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
         if line.startswith("model name")),
        platform.processor(),
    )  # fmt: skip
    flags = Path("/proc/cpuinfo").read_text()
    native = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "SSE4_2"
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()
    cap = next(
        (f.split("=", 1)[1] for f in os.environ.get("XLA_FLAGS", "").split()
         if f.startswith("--xla_cpu_max_isa=")),
        f"none (native {native})",
    )  # fmt: skip
    backend = jax.devices()[0].platform
    return f"{cpu}, {backend}, jax {jax.__version__}, commit {commit}, ISA cap {cap}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--episodes", type=int, default=2, help="teacher-forced, per policy")
    parser.add_argument("--divergence-episodes", type=int, default=32)
    args = parser.parse_args()
    print(provenance())
    for name in args.tasks:
        task = TASKS[name]
        env = task.env_class()
        steps = MjxEnvSteps(env)
        gaps = teacher_forced(task, env, steps, args.episodes)
        print(f"\n{name}: one env step from C's state, |MJX - C| median / p99 / max")
        for kind, parts in gaps.items():
            cells = ", ".join(
                f"{part} {np.median(v):.1e} / {np.quantile(v, 0.99):.1e} / {v.max():.1e}"
                for part, v in parts.items()
            )
            print(f"  {kind} ({len(parts['hand'])} steps): {cells}")
        d = divergence(task, env, steps, args.divergence_episodes, references=True)
        labels = (("MJX-C", "mjx_c"), ("C-C perturbed", "c_c"), ("MJX-MJX perturbed", "mjx_mjx"),
                  ("C-C float32", "c32_c"))  # fmt: skip
        for label, key in labels:
            v = d[key]
            print(
                f"  parting step ({label}, {len(v)} episodes): median {np.median(v):.1f}, "
                f"quartiles {np.quantile(v, 0.25):.1f}-{np.quantile(v, 0.75):.1f}, "
                f"never parted {np.sum(v > env.episode_length)}"
            )
        print(f"  object first moved: median step {np.median(d['moved']):.1f}")


if __name__ == "__main__":
    main()
