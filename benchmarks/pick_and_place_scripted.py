"""The scripted picker of tools/object_tasks/pick_and_place.py outside MJX: in C MuJoCo
on our MJCF, and in panda-gym's own PandaPickAndPlace-v3 (PyBullet), on the tasks of
tests/test_panda_pick_and_place.py's MJX rollout (the same keys through `sample_task`).

    python -m benchmarks.pick_and_place_scripted --episodes 16 [--panda-gym]

panda-gym and pybullet are tools, not dependencies: only --panda-gym imports them. Its
observation is ours in the same order (obs['observation'] then obs['desired_goal']);
each episode's goal and cube are set after its reset, and it runs all 50 steps (v3
ends an episode on success; the final step's success is counted, as in ours).
"""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np

from benchmarks.common import rollout_tasks
from envs.panda_pick_and_place import PandaPickAndPlace
from tools.object_tasks.episodes import start_of
from tools.object_tasks.pick_and_place import c_episode, scripted_action


def c_mujoco(env, goals, cubes) -> list[float]:
    """Final distances of the scripted picker's episodes in C MuJoCo."""
    out = []
    for goal, cube in zip(goals, cubes, strict=True):
        obs, _ = c_episode(env, start_of(env, cube), goal)
        out.append(float(np.linalg.norm(obs[-1, 7:10] - obs[-1, 19:22])))
    return out


def panda_gym(goals, cubes, steps: int) -> list[float]:
    """Final distances of the scripted picker's episodes in panda-gym's own task."""
    import gymnasium as gym
    import panda_gym  # noqa: F401  (registers the envs)

    env = gym.make("PandaPickAndPlace-v3").unwrapped
    policy = jax.jit(scripted_action)
    out = []
    for goal, cube in zip(goals, cubes, strict=True):
        env.reset(seed=0)
        env.task.goal = goal.copy()
        env.sim.set_base_pose("target", goal, np.array([0.0, 0.0, 0.0, 1.0]))
        env.sim.set_base_pose("object", cube, np.array([0.0, 0.0, 0.0, 1.0]))
        obs = env._get_obs()
        for _ in range(steps):
            flat = np.concatenate([obs["observation"], obs["desired_goal"]]).astype(np.float32)
            obs, *_ = env.step(np.asarray(policy(flat)))
        out.append(float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"])))
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--panda-gym", action="store_true", help="also in panda-gym (PyBullet)")
    args = parser.parse_args()
    env = PandaPickAndPlace()
    goals, cubes = rollout_tasks(env.sample_task, args.episodes)
    results = {}
    if args.panda_gym:
        results["panda_gym"] = panda_gym(goals, cubes, env.episode_length)
    results["c_mujoco"] = c_mujoco(env, goals, cubes)
    for name, distances in results.items():
        success = np.asarray(distances) < env.default_threshold
        air = goals[:, 2] > 0.03
        print(f"{name}: {success.sum()} of {len(success)} ({success.mean():.1%}); goals in "
              f"the air {success[air].sum()} of {air.sum()}")  # fmt: skip
    print(json.dumps({k: [round(d, 4) for d in v] for k, v in results.items()}))


if __name__ == "__main__":
    main()
