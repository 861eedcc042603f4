"""How far the Panda's end effector moves per step: panda-gym's PandaReach-v3 beside ours.

    python -m tools.panda_gym_motion            # our two Panda envs, and panda-gym's

For each env, `ee` control:
(a) saturated actions held from the neutral pose, each axis +1 and -1, for an episode:
    the ee displacement of every step;
(b) uniform random actions in [-1, 1]^3 over many episodes: moved / commanded per step,
    where commanded is the ee target's offset after the z >= 0 clip (both tasks clip
    it), its mean over all steps and over the steps that start and end at least 3 cm
    above the table (below that panda-gym's fingers touch its table), the largest step,
    whether anything was NaN; for ours, how often the fingers end a step below the
    table top (the MJX env's touch it, the closed form's pass through it);
(d) ours only: the scripted policy clip((goal - ee) / 0.05, -1, 1) toward the reset's
    goals (the goal box), how often its fingers end a step below the table top;
(c) panda-gym's random-action states replayed through ours: the same joint angles,
    joint speeds and action, one step; ours moved / commanded beside panda-gym's on
    the same states, and how far the two displacements differ.
panda-gym's figures need `pip install panda-gym==3.0.7` (it brings pybullet), a tool of
this script, not a dependency of the project; without it the script measures ours only.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from envs import make_env
from mjxher.core.rollout import rollout_from
from mjxher.host.provenance import ROOT, provenance, versions
from tools.transfer import PandaGym

ENVS = ("panda-reach", "panda-reach-analytic")
# The six saturated actions of (a): +x, -x, +y, -y, +z, -z.
SATURATED = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
TABLE_CLEARANCE = 0.03  # m: panda-gym's fingers touch its table when the ee is lower
DOWN = 5  # SATURATED's row of -z: the fingers stop on the table (ours with MJX's contact)
EE_STEP = 0.05  # m per unit action, in both tasks
EPISODE_LENGTH = 50
# What the replay (c) keeps of each panda-gym step: joint angles and speeds before it,
# the action, the joint angles after it.
RECORD = ("qpos", "qvel", "action", "qpos_next")


@dataclasses.dataclass(frozen=True)
class Args:
    envs: tuple[str, ...] = ENVS
    """Our envs to measure."""
    episodes: int = 1000
    """Random-action episodes for each of our envs, run as one batch."""
    panda_gym_episodes: int = 200
    """Random-action episodes in panda-gym (PyBullet runs them one step at a time)."""
    replay_episodes: int = 20
    """Of panda-gym's random episodes, how many to replay through ours, step by step."""
    panda_gym: bool = True
    """Measure panda-gym too (needs panda-gym and pybullet installed)."""
    scripted: bool = True
    """Measure (d), the scripted policy toward the goals (one more compiled rollout)."""
    seed: int = 0
    """Seed of the random actions (and of our goals, which do not change the motion)."""
    out_dir: Path | None = None
    """Where panda_motion.json goes; default results/cpu-<commit>-panda-motion."""


def commanded(ee: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Length of the commanded ee move: target = ee + 0.05 clip(a), its z clipped at 0."""
    target = ee + EE_STEP * np.clip(action, -1.0, 1.0)
    target[..., 2] = np.maximum(target[..., 2], 0.0)
    return np.linalg.norm(target - ee, axis=-1)


def motion_summary(ee: np.ndarray, actions: np.ndarray) -> dict:
    """Per-step statistics of ee positions `[episodes, steps + 1, 3]` under `actions`."""
    moved = np.linalg.norm(np.diff(ee, axis=1), axis=-1)
    asked = commanded(ee[:, :-1], actions)
    ratio = moved / asked
    finite = np.isfinite(moved)
    away = np.minimum(ee[:, :-1, 2], ee[:, 1:, 2]) >= TABLE_CLEARANCE
    return {
        "steps": int(moved.size),
        "any_nan": bool(not finite.all()),
        "moved_over_commanded_mean": float(np.nanmean(ratio)),
        "moved_over_commanded_of_sums": float(np.nansum(moved) / asked.sum()),
        "moved_over_commanded_mean_away_from_table": float(np.nanmean(ratio[away])),
        "steps_away_from_table": int(away.sum()),
        "max_step_m": float(np.nanmax(moved)) if finite.any() else float("nan"),
        "mean_step_m": float(np.nanmean(moved)),
    }


def saturated_summary(ee: np.ndarray) -> dict:
    """Per-step displacements `[6, steps]` of the six saturated episodes of (a)."""
    moved = np.linalg.norm(np.diff(ee, axis=1), axis=-1)
    return {
        "actions": SATURATED.tolist(),
        "step_m": np.round(moved, 6).tolist(),
        "max_step_m": float(np.nanmax(moved)) if np.isfinite(moved).any() else float("nan"),
        "any_nan": bool(not np.isfinite(moved).all()),
        "lowest_z_m": np.round(ee[:, :, 2].min(axis=1), 4).tolist(),
        "end_m": np.round(ee[:, -1], 4).tolist(),
        "down_ee_m": np.round(ee[DOWN], 5).tolist(),  # the -z episode's ee, every step
    }


def below_table(clearance: np.ndarray) -> dict:
    """How often the fingers end a step below the table top, from their lowest corner's
    height `[episodes, steps]` after each step (`PandaReach.table_clearance`)."""
    below = clearance < 0.0
    return {
        "steps_fraction": float(below.mean()),
        "episodes_fraction": float(below.any(axis=1).mean()),
        "lowest_clearance_m": float(clearance.min()),
    }


def _ee_rollout(env, start, actions, scripted=False):
    """ee positions `[batch, steps + 1, 3]` from `start` under `actions [steps, batch, 3]`
    (with `scripted`, clip((goal - ee) / 0.05, -1, 1) instead), and the fingers' table
    clearance after each step `[batch, steps]`."""

    def policy(obs, action):
        if scripted:
            return jnp.clip((env.desired_goal(obs) - env.achieved_goal(obs)) / EE_STEP, -1, 1)
        return action

    def record(state):
        return state.obs[:, :3], env.table_clearance(state.pipeline_state.qpos)

    _, (ee, clearance), _ = rollout_from(env, policy, start, actions, record)
    return ee, clearance[:, 1:]


def measure_ours(env, args: Args) -> dict:
    key_goals, key_actions = jax.random.split(jax.random.PRNGKey(args.seed))

    @jax.jit
    def saturated():
        start = jax.vmap(env.reset)(jax.random.split(key_goals, len(SATURATED)))
        actions = jnp.broadcast_to(jnp.asarray(SATURATED, jnp.float32), (EPISODE_LENGTH, 6, 3))
        return _ee_rollout(env, start, actions)[0]

    @jax.jit
    def random():
        start = jax.vmap(env.reset)(jax.random.split(key_goals, args.episodes))
        actions = jax.random.uniform(
            key_actions, (EPISODE_LENGTH, args.episodes, 3), minval=-1.0, maxval=1.0
        )
        return *_ee_rollout(env, start, actions), actions.transpose(1, 0, 2)

    @jax.jit
    def scripted():
        start = jax.vmap(env.reset)(jax.random.split(key_goals, args.episodes))
        return _ee_rollout(env, start, jnp.zeros((EPISODE_LENGTH, args.episodes, 3)), True)[1]

    ee, clearance, actions = (np.asarray(x, np.float64) for x in random())
    measured = {
        "saturated": saturated_summary(np.asarray(saturated(), np.float64)),
        "random": {**motion_summary(ee, actions), "fingers_below_table": below_table(clearance)},
    }
    if args.scripted:
        measured["scripted_to_goal_box"] = {
            "episodes": args.episodes,
            "fingers_below_table": below_table(np.asarray(scripted(), np.float64)),
        }
    return measured


def replay(env, record: dict) -> dict:
    """panda-gym's recorded states and actions, one step each through `env`.

    Both envs' ee positions come from our forward kinematics of their joint angles
    (equal to panda-gym's to 2.5e-7 m), not from panda-gym's reported ee position,
    which PyBullet computed before its last 2 ms step (1-3 mm behind while moving).
    """
    q, v, action, q_next = (jnp.asarray(record[k], jnp.float32) for k in RECORD)

    @jax.jit
    def one_step(q, v, action, q_next):
        goal = jnp.zeros((q.shape[0], 3))
        state = jax.vmap(env.reset_to)(q, goal)
        state = state.replace(pipeline_state=state.pipeline_state.replace(qvel=v))
        ours = jax.vmap(env.step)(state, action).obs[:, :3]
        return env.forward_kinematics(q), ours, env.forward_kinematics(q_next)

    ee, ee_next, pg_next = (np.asarray(x, np.float64) for x in one_step(q, v, action, q_next))
    asked = commanded(ee, record["action"])
    ours = np.linalg.norm(ee_next - ee, axis=-1) / asked
    theirs = np.linalg.norm(pg_next - ee, axis=-1) / asked
    difference = np.linalg.norm(ee_next - pg_next, axis=-1)
    away = np.minimum(ee[:, 2], pg_next[:, 2]) >= TABLE_CLEARANCE
    return {
        "states": int(len(q)),
        "any_nan": bool(not np.isfinite(ee_next).all()),
        "ours_moved_over_commanded_mean": float(ours.mean()),
        "panda_gym_moved_over_commanded_mean": float(theirs.mean()),
        "ours_moved_over_commanded_mean_away_from_table": float(ours[away].mean()),
        "panda_gym_moved_over_commanded_mean_away_from_table": float(theirs[away].mean()),
        "states_away_from_table": int(away.sum()),
        "displacement_difference_m": {
            "median": float(np.median(difference)),
            "p90": float(np.percentile(difference, 90)),
            "max": float(difference.max()),
            "median_away_from_table": float(np.median(difference[away])),
        },
    }


def measure_panda_gym(args: Args) -> tuple[dict, dict]:
    """panda-gym's (a) and (b), and the states of its first replay episodes for (c)."""
    sim = PandaGym()
    env = sim.base  # no TimeLimit: we count the steps ourselves
    robot, client = env.robot, env.sim.physics_client
    body = env.sim._bodies_idx[robot.body_name]

    def joints():
        states = [client.getJointState(body, j) for j in range(7)]
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def episode(seed, actions, record=None):
        env.reset(seed=seed)
        ee = [robot.get_ee_position().copy()]
        for action in actions:
            q, v = joints()
            env.step(action)  # success ends nothing here: every episode has all its steps
            ee.append(robot.get_ee_position().copy())
            if record is not None:
                for name, value in zip(RECORD, (q, v, action, joints()[0]), strict=True):
                    record[name].append(value)
        return np.array(ee)

    saturated = np.stack(
        [episode(i, np.broadcast_to(a, (EPISODE_LENGTH, 3))) for i, a in enumerate(SATURATED)]
    )
    rng = np.random.default_rng(args.seed)
    actions = rng.uniform(-1.0, 1.0, (args.panda_gym_episodes, EPISODE_LENGTH, 3))
    record = {name: [] for name in RECORD}
    ee = np.stack(
        [episode(i, a, record if i < args.replay_episodes else None) for i, a in enumerate(actions)]
    )
    sim.close()
    result = {"saturated": saturated_summary(saturated), "random": motion_summary(ee, actions)}
    return result, {name: np.array(values) for name, values in record.items()}


PANDA_SOURCES = ("envs/panda.py", "envs/panda_analytic.py", "envs/arm.py", "envs/clamping.py",
                 "envs/assets/panda.xml", "mjxher/core/rollout.py", "tools/panda_gym_motion.py",
                 "tools/transfer.py")  # fmt: skip


def panda_sources_clean() -> bool | None:
    """Whether the files that make the Panda envs and this script are HEAD's (the tree's
    other files may differ: they do not enter these figures)."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--", *PANDA_SOURCES], cwd=ROOT,
                             capture_output=True, text=True, check=True)  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return not out.stdout.strip()


def main(args: Args) -> None:
    if args.episodes < 1 or args.panda_gym_episodes < 1 or args.replay_episodes < 0:
        sys.exit("error: --episodes and --panda-gym-episodes must be at least 1")
    try:
        envs = {name: make_env(name) for name in args.envs}
    except ValueError as error:
        sys.exit(f"error: {error}")
    if any(not name.startswith("panda") for name in envs):
        sys.exit("error: this measures the Panda envs only")
    meta = provenance()
    out_dir = args.out_dir or ROOT / "results" / f"cpu-{meta['commit']}-panda-motion"
    result = {
        "meta": {**meta, "versions": versions("panda-gym", "pybullet", "gymnasium"),
                 "panda_sources_clean": panda_sources_clean()},
        "settings": {**dataclasses.asdict(args), "out_dir": str(out_dir),
                     "table_clearance_m": TABLE_CLEARANCE, "episode_length": EPISODE_LENGTH},
        "envs": {},
    }  # fmt: skip
    record = None
    if args.panda_gym:
        try:
            result["envs"]["panda-gym"], record = measure_panda_gym(args)
        except ImportError as error:
            sys.exit(f"error: panda-gym is not installed ({error}); pip install panda-gym==3.0.7")
    for name, env in envs.items():
        result["envs"][name] = measure_ours(env, args)
        if record is not None and len(record["qpos"]):
            result["envs"][name]["replay_of_panda_gym_states"] = replay(env, record)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "panda_motion.json").write_text(json.dumps(result, indent=1) + "\n")
    print_table(result)
    print(f"wrote {out_dir / 'panda_motion.json'}")


def print_table(result: dict) -> None:
    print("| env | moved/commanded (random) | away from table | max step (random) | "
          "max step (saturated) | NaN |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for name, r in result["envs"].items():
        rand, sat = r["random"], r["saturated"]
        print(f"| {name} | {rand['moved_over_commanded_mean']:.3f} | "
              f"{rand['moved_over_commanded_mean_away_from_table']:.3f} | "
              f"{rand['max_step_m']:.3f} m | {sat['max_step_m']:.3f} m | "
              f"{rand['any_nan'] or sat['any_nan']} |")  # fmt: skip
    for name, r in result["envs"].items():
        for action, steps in zip(r["saturated"]["actions"], r["saturated"]["step_m"], strict=True):
            print(f"{name} {action}: " + " ".join(f"{s:.3f}" for s in steps[:12]) + " ...")
        for action, low, end in zip(r["saturated"]["actions"], r["saturated"]["lowest_z_m"],
                                    r["saturated"]["end_m"], strict=True):  # fmt: skip
            print(f"{name} {action}: lowest z {low:.4f} m, ends at {end}")
        for key, part in (("random", r["random"]), ("scripted", r.get("scripted_to_goal_box"))):
            if part and "fingers_below_table" in part:
                below = part["fingers_below_table"]
                print(f"{name} {key}: fingers below the table top after "
                      f"{below['steps_fraction']:.4f} of steps, in "
                      f"{below['episodes_fraction']:.3f} of episodes, lowest "
                      f"{below['lowest_clearance_m']:.4f} m")  # fmt: skip
        if "replay_of_panda_gym_states" in r:
            rep = r["replay_of_panda_gym_states"]
            difference = rep["displacement_difference_m"]["median"]
            print(f"{name} on panda-gym's {rep['states']} states: moved/commanded "
                  f"{rep['ours_moved_over_commanded_mean']:.3f} (panda-gym "
                  f"{rep['panda_gym_moved_over_commanded_mean']:.3f}), away from the table "
                  f"{rep['ours_moved_over_commanded_mean_away_from_table']:.3f} (panda-gym "
                  f"{rep['panda_gym_moved_over_commanded_mean_away_from_table']:.3f}); "
                  f"displacement difference median {difference:.4f} m")  # fmt: skip


if __name__ == "__main__":
    main(tyro.cli(Args))
