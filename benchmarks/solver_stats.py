"""C MuJoCo's constraint solver over scripted panda-push episodes (our MJCF, float64):
Newton iterations per 5 ms step and line-search evaluations per iteration, against the
MJCF's caps (what MJX, which runs every line-search step under vmap, could cap lower).

    python -m benchmarks.solver_stats --episodes 8 [--solver iterations=4,ls_iterations=3]
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from benchmarks.common import env_with_solver, parse_solver_variant, rollout_tasks
from envs.panda_push import PandaPush
from tools.object_tasks.episodes import CSim, jax_float, run_c_episode, start_of
from tools.object_tasks.push import scripted_action


def scripted_episodes(env: PandaPush, episodes: int) -> tuple[np.ndarray, ...]:
    """Newton iterations per MuJoCo step, line-search evaluations per iteration, and each
    episode's final cube-goal distance, of the scripted pusher on the push test's tasks
    (PRNGKey(0))."""
    iterations, evaluations, distances = [], [], []

    class CountingSim(CSim):
        def substep(self):
            super().substep()
            n = int(self.d.solver_niter[0])
            iterations.append(n)
            stats = self.d.solver[: min(n, len(self.d.solver))]
            evaluations.extend(int(stat.neval) for stat in stats)

    policy = jax.jit(scripted_action)
    sim = CountingSim(env)
    for goal, cube in zip(*rollout_tasks(env.sample_goal_and_object, episodes), strict=True):
        start = start_of(env, cube)
        obs, _, _ = run_c_episode(sim, start, goal, lambda obs, _: policy(jax_float(obs)))
        distances.append(np.linalg.norm(env.achieved_goal(obs[-1]) - goal))
    return np.array(iterations), np.array(evaluations), np.array(distances)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8, help="at most 64")
    parser.add_argument("--solver", default=None, metavar="NAME=VALUE[,NAME=VALUE]",
                        help="opt fields to run with (iterations, ls_iterations, tolerance, "
                             "ls_tolerance; default: the MJCF's)")  # fmt: skip
    args = parser.parse_args()
    if not 1 <= args.episodes <= 64:
        parser.error(f"--episodes must be in 1..64, got {args.episodes}")
    env = env_with_solver("panda-push", parse_solver_variant(args.solver) if args.solver else {})
    opt = env.mj_model.opt
    print(f"caps: {opt.iterations} Newton iterations, {opt.ls_iterations} line-search steps; "
          f"tolerance {opt.tolerance:g}")  # fmt: skip
    iterations, evaluations, distances = scripted_episodes(env, args.episodes)
    print(f"scripted success {np.mean(distances < env.default_threshold):.1%} of {args.episodes}, "
          f"median final distance {np.median(distances):.4f} m")  # fmt: skip
    print(f"{len(iterations)} steps: Newton iterations mean {iterations.mean():.2f}, max "
          f"{iterations.max()}; line-search evaluations per iteration mean "
          f"{evaluations.mean():.2f}, max {evaluations.max()}")  # fmt: skip
    for cap in (3, 4, 5, 6, 8):
        print(f"  iterations with more than {cap} evaluations: {np.mean(evaluations > cap):.2%}")


if __name__ == "__main__":
    main()
