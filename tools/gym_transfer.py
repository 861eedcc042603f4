"""An exported policy in the reference simulators, beside the same policy in our env.

    python -m tools.gym_transfer tests/reference/exported_reacher_epoch1.npz \
        tests/reference/exported_reacher_epoch3.npz --episodes 500 --out transfer.json

Reacher policies run in Gymnasium's own `Reacher-v5` (MuJoCo's C library, float64)
under the task's sparse goal (`SparseGoalReacher`: success when the fingertip is
within the threshold of the target after the last step); Panda policies with ee
control in panda-gym's `PandaReach-v3` (PyBullet), every episode run for all its
steps. For each policy (the NumPy forward pass of `mjxher.trained.policy`, in every
simulator) three sets of episodes:

- ours: our env (the policy's, or `--ours-env`) from N resets drawn with `--seed`;
- same starts: the reference simulator from exactly those start states (Reacher: arm
  angles, velocities and target; Panda: the goal, the arm at its neutral pose);
- own resets: the reference simulator's own reset distribution, seeded with `--seed`.

It prints one table row per policy and writes everything, with the per-episode
outcomes and provenance, to `--out` (.json, and a .md table beside it).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import gymnasium
import numpy as np
import tyro

from mjxher.trained.policy import NumpyPolicy
from tools.transfer import PandaGym, policy_episodes


class SparseGoalReacher(gymnasium.Wrapper):
    """Gymnasium's Reacher-v5 as a sparse goal task: reward 0 when the fingertip lies
    within `threshold` of the target, else -1; `info` says `is_success` and the distance.

    The observation is Reacher-v5's own: target xy at 4:6 (the desired goal), fingertip
    minus target at 8:10 (so the achieved goal is their sum)."""

    def __init__(self, env: gymnasium.Env, threshold: float = 0.015):
        super().__init__(env)
        self.threshold = threshold

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        distance = float(np.linalg.norm(obs[8:10]))
        success = distance < self.threshold
        info = {**info, "is_success": success, "distance": distance}
        return obs, float(success) - 1.0, terminated, truncated, info

    def reset_to(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Start an episode from these joint positions (arm, target) and velocities."""
        self.env.reset()
        base = self.env.unwrapped
        base.set_state(np.asarray(qpos, np.float64), np.asarray(qvel, np.float64))
        return base._get_obs()


def _reference(policy: NumpyPolicy):
    env = policy.layout["env"]
    if env.startswith("reacher"):
        return SparseGoalReacher(gymnasium.make("Reacher-v5"), policy.layout["threshold"])
    if env.startswith("panda"):
        if policy.layout["action"].get("control") != "ee":
            raise ValueError("panda-gym's PandaReach-v3 takes ee actions; this policy's are "
                             f"{policy.layout['action'].get('control')}")  # fmt: skip
        return PandaGym(policy.layout["threshold"])
    raise ValueError(f"no reference simulator for env {env!r}")


def reference_episodes(policy: NumpyPolicy, starts=None, episodes: int = 0, seed: int = 0):
    """Observations `[n, steps + 1, obs]` of the policy in the reference simulator, from
    `starts` (one tuple of arrays per start state's part) or from its own seeded resets."""
    sim, steps = _reference(policy), policy.layout["episode_steps"]
    count = len(starts[0]) if starts is not None else episodes
    out = np.zeros((count, steps + 1, policy.observation_size))
    # Gymnasium's reset and step return tuples led by the observation; PandaGym the observation
    # vector alone.
    observation = lambda out: out[0] if isinstance(out, tuple) else out  # noqa: E731
    for episode in range(count):
        if starts is not None:
            obs = sim.reset_to(*(part[episode] for part in starts))
        else:  # seeded once: the episodes continue its random stream
            obs = observation(sim.reset(seed=seed if episode == 0 else None))
        out[episode, 0] = obs
        for t in range(steps):
            obs = observation(sim.step(policy(obs)))
            out[episode, t + 1] = obs
    sim.close()
    return out


@functools.cache
def _compiled_env(env_name: str, control: str):
    """Our env and its batched reset, compiled once for every policy of a run."""
    import jax

    from envs import make_env

    env = make_env(env_name, control=control)
    return env, jax.jit(jax.vmap(env.reset))


def our_episodes(policy: NumpyPolicy, env_name: str, episodes: int, seed: int):
    """Start states drawn by our env's reset, and the policy's observations from them."""
    import jax

    control = policy.layout["action"].get("control", "ee")
    env, reset = _compiled_env(env_name, control)
    state = reset(jax.random.split(jax.random.PRNGKey(seed), episodes))
    if env_name.startswith("reacher"):
        starts = (state.pipeline_state.qpos, state.pipeline_state.qvel)
    else:
        starts = (env.desired_goal(state.obs),)
    return tuple(np.asarray(part) for part in starts), policy_episodes(env, policy, state)


def final_distance(policy: NumpyPolicy, obs: np.ndarray) -> np.ndarray:
    final = obs[:, -1]
    return np.linalg.norm(policy.achieved_goal(final) - policy.desired_goal(final), axis=-1)


def compare(policy: NumpyPolicy, episodes: int, seed: int, ours_env: str | None = None) -> dict:
    """Success in our env, in the reference from the same starts and from its own resets."""
    env_name = ours_env or policy.layout["env"]
    starts, ours = our_episodes(policy, env_name, episodes, seed)
    same = reference_episodes(policy, starts)
    own = reference_episodes(policy, episodes=episodes, seed=seed)
    ours_success = final_distance(policy, ours) < policy.layout["threshold"]
    same_success = final_distance(policy, same) < policy.layout["threshold"]
    own_success = final_distance(policy, own) < policy.layout["threshold"]
    differ = np.flatnonzero(ours_success != same_success)
    gap = np.abs(ours - same).max(axis=-1)  # [episodes, steps + 1]
    return {
        "policy_env": policy.layout["env"],
        "ours_env": env_name,
        "epoch": policy.layout["provenance"].get("epoch"),
        "episodes": episodes,
        "ours_success": float(ours_success.mean()),
        "same_starts_success": float(same_success.mean()),
        "own_resets_success": float(own_success.mean()),
        "episodes_agreeing": float((ours_success == same_success).mean()),
        "own_over_ours": float(own_success.mean() / max(ours_success.mean(), 1e-12)),
        "reset_obs_max_error": float(gap[:, 0].max()),
        "first_step_obs_max_error": float(gap[:, 1].max()),
        "final_distance_median_gap": float(
            np.median(np.abs(final_distance(policy, ours) - final_distance(policy, same)))
        ),
        "differing_episodes": [
            {
                "episode": int(i),
                "ours_final_distance": float(final_distance(policy, ours)[i]),
                "same_starts_final_distance": float(final_distance(policy, same)[i]),
            }
            for i in differ
        ],  # fmt: skip
        "ours_successes": "".join("1" if s else "0" for s in ours_success),
        "same_starts_successes": "".join("1" if s else "0" for s in same_success),
    }


@dataclasses.dataclass(frozen=True)
class Args:
    policies: tyro.conf.Positional[tuple[Path, ...]]
    """Exported policy files (`train.py export`)."""
    episodes: int = 500
    """Episodes per set (ours, same starts, own resets)."""
    seed: int = 0
    """Seed of our resets and of the reference simulator's own."""
    ours_env: str | None = None
    """Our env to compare with (default: the one each policy trained on)."""
    out: Path | None = None
    """Write the results here (.json, and a .md table beside it)."""


COLUMNS = ("policy", "epoch", "ours_env", "episodes", "ours_success", "same_starts_success",
           "episodes_agreeing", "own_resets_success", "own_over_ours")  # fmt: skip


def main(args: Args, print_fn=print) -> dict:
    from mjxher.host.provenance import provenance

    rows = []
    for path in args.policies:
        policy = NumpyPolicy.load(path)
        rows.append({"policy": str(path), **compare(policy, args.episodes, args.seed,
                                                    args.ours_env)})  # fmt: skip
    import mujoco

    meta = {**provenance(), "gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__,
            "seed": args.seed}  # fmt: skip
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        cells = [f"{row[c]:.1%}" if isinstance(row[c], float) and c != "episodes" else str(row[c])
                 for c in COLUMNS]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    print_fn("\n".join(lines))
    result = {"meta": meta, "rows": rows}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
        caption = (
            f"{meta['device']} ({meta['platform']}), commit {meta['commit']}, "
            f"gymnasium {meta['gymnasium']}, mujoco {meta['mujoco']}, {meta['date']}"
        )
        args.out.with_suffix(".md").write_text(caption + "\n\n" + "\n".join(lines) + "\n")
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
