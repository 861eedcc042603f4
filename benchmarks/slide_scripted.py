"""The scripted striker of tools/object_tasks/slide.py in C MuJoCo (our MJCF, float64)
on the tasks of tests/test_panda_slide.py's MJX rollout (the same keys through
`sample_goal_and_object`): is the task solvable outside MJX too?

    python -m benchmarks.slide_scripted --episodes 16 [--seed 1]

About 30 s an episode on a CPU core: each 2 ms step calls the env's JAX control once.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from benchmarks.common import rollout_tasks
from envs.panda_slide import PandaSlide
from tools.object_tasks.episodes import start_of
from tools.object_tasks.slide import c_scripted_episode

PUCK, GOAL = slice(6, 9), slice(18, 21)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16, help="at most 64")
    parser.add_argument("--seed", type=int, default=0, help="the tasks' PRNGKey (the test's: 0)")
    args = parser.parse_args()
    if not 1 <= args.episodes <= 64:
        parser.error(f"--episodes must be in 1..64, got {args.episodes}")
    env = PandaSlide()
    goals, pucks = rollout_tasks(env.sample_goal_and_object, args.episodes, args.seed)
    distances = []
    for number, (goal, puck) in enumerate(zip(goals, pucks, strict=True)):
        obs, _ = c_scripted_episode(env, start_of(env, puck), goal)
        distances.append(float(np.linalg.norm(obs[-1, PUCK] - obs[-1, GOAL])))
        print(f"episode {number + 1}/{args.episodes}: final distance {distances[-1]:.4f} m",
              flush=True)  # fmt: skip
    success = np.asarray(distances) < env.default_threshold
    print(f"C MuJoCo: {success.sum()} of {len(success)} ({success.mean():.1%}); final distance "
          f"median {np.median(distances):.4f} m, 90th percentile "
          f"{np.quantile(distances, 0.9):.4f} m")  # fmt: skip
    print(json.dumps({"seed": args.seed, "c_mujoco": [round(d, 4) for d in distances]}))


if __name__ == "__main__":
    main()
