"""An exported Panda policy in panda-gym's PandaReach-v3 (PyBullet) beside our Panda env.

    python -m tools.panda_gym_transfer weak.npz strong.npz --episodes 500

Each policy (`train.py export`, ee control) acts through the NumPy forward pass of
`mjxher.trained.policy` in both simulators, every episode for all its 50 steps (PandaReach-v3
would end at the first success; success here is the task's: the ee within the
threshold of the goal after the last step, and "any step" is v3's own):

- ours: our env (`--ours-env`, default the MJX `panda-reach`) from N goals drawn with
  `--seed`, the arm at the neutral pose;
- same goals: panda-gym reset (neutral pose), then its goal set to ours (the task's
  `goal` and the target body), so that both start from the same state;
- own resets: panda-gym's own resets, seeded `--seed + episode` (v3 reseeds from the
  OS on every reset that gets no seed, so a single seed would not repeat).

It checks the interface first (observation layout, action scale, substeps and their
timestep, episode length, goal box, threshold, base position: read from panda-gym's
objects, the action scale from the IK target of one step), then prints one row per
policy: success in ours, from the same goals and from panda-gym's resets, and how the
same-goal episodes agree (both succeed, both fail, only one). Everything, with the
per-episode outcomes and provenance, goes to `--out-dir` (panda_gym_transfer.json
and .md). panda-gym (3.0.7, with pybullet) is a tool of this script, not a
dependency of the project: `pip install panda-gym==3.0.7`.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import tyro

from mjxher.trained.policy import NumpyPolicy  # first of mjxher: XLA's CPU flags before jax starts
from tools.transfer import PandaGym, missing_panda_gym, policy_episodes

TABLE_CLEARANCE = 0.03  # m: below this panda-gym's fingers touch its table (ours has none)
PANDA_ENVS = ("panda-reach", "panda-reach-analytic")
# The files that make these figures: their hashes go into the results, so that a run
# from a tree whose Panda differs from its commit's can still be traced.
SOURCES = ("envs/panda.py", "envs/panda_analytic.py", "envs/arm.py", "envs/assets/panda.xml",
           "mjxher/core/rollout.py", "mjxher/trained/policy.py", "tools/panda_gym_transfer.py",
           "tools/transfer.py")  # fmt: skip


def sources(root: Path) -> dict:
    """sha256 (12 hex digits) of each of SOURCES, and whether each is HEAD's."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--", *SOURCES], cwd=root,
                             capture_output=True, text=True, check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        out = None
    return {
        name: {
            "sha256": hashlib.sha256((root / name).read_bytes()).hexdigest()[:12],
            "as_committed": None if out is None else name not in out,
        }
        for name in SOURCES
    }


def check_policy(policy: NumpyPolicy, path) -> None:
    env, control = policy.layout["env"], policy.layout["action"].get("control")
    if env not in PANDA_ENVS:
        raise ValueError(f"{path}: a policy of {env!r}; PandaReach-v3 takes a Panda reach policy")
    if control != "ee":
        raise ValueError(f"{path}: a policy with {control!r} actions; this compares ee control")


def our_interface(env) -> dict:
    from envs.panda import NEUTRAL

    return {
        "observation": {"observation": [6], "desired_goal": [3], "achieved_goal": [3]},
        "achieved_goal_is_observation_0_3": True,
        "action_space": [[env.action_size], -1.0, 1.0],
        "action_scale_m": [env.ee_step] * 3,
        "timestep_s": float(env.mj_model.opt.timestep),
        "substeps": int(env.n_substeps),
        "episode_steps": int(env.episode_length),
        "goal_low": list(env.goal_low),
        "goal_high": list(env.goal_high),
        "threshold": float(env.default_threshold),
        "base_position": env.mj_model.body("link0").pos.tolist(),
        "neutral_joints": list(NEUTRAL),
    }


def interface_matches(ours: dict, theirs: dict) -> dict:
    """Per entry that both have, whether they agree (numbers to 1e-6)."""
    out = {}
    for key in ours.keys() & theirs.keys():
        a, b = ours[key], theirs[key]
        if isinstance(a, dict):
            out[key] = a == {k: b.get(k) for k in a}
        elif key == "action_space":
            out[key] = a == b
        else:
            out[key] = bool(np.allclose(np.asarray(a, float), np.asarray(b, float), atol=1e-6))
    return dict(sorted(out.items()))


def panda_gym_episodes(sim: PandaGym, policy: NumpyPolicy, goals=None, seeds=None) -> np.ndarray:
    """Observations `[n, steps + 1, 9]` of the policy in panda-gym, from these goals at
    the neutral pose or from its own resets with these seeds."""
    steps = policy.layout["episode_steps"]
    count = len(goals) if goals is not None else len(seeds)
    out = np.zeros((count, steps + 1, policy.observation_size))
    for episode in range(count):
        obs = sim.reset_to(goals[episode]) if goals is not None else sim.reset(int(seeds[episode]))
        out[episode, 0] = obs
        for t in range(steps):
            obs = sim.step(policy(obs))
            out[episode, t + 1] = obs
    return out


@functools.cache
def _compiled(env):
    """Our env's batched reset and reset_to, compiled once for every policy."""
    import jax

    return jax.jit(jax.vmap(env.reset)), jax.jit(jax.vmap(env.reset_to))


def our_episodes(env, policy: NumpyPolicy, episodes: int, seed: int, goals=None):
    """Goals drawn by our env's reset (or these goals, the arm at the neutral pose) and
    the policy's observations `[n, steps + 1, 9]`."""
    import jax
    import jax.numpy as jnp

    from envs.panda import NEUTRAL

    reset, reset_to = _compiled(env)
    if goals is None:
        state = reset(jax.random.split(jax.random.PRNGKey(seed), episodes))
    else:
        neutral = jnp.broadcast_to(jnp.asarray(NEUTRAL, jnp.float32), (len(goals), 7))
        state = reset_to(neutral, jnp.asarray(goals, jnp.float32))
    obs = policy_episodes(env, policy, state)
    return obs[:, 0, 6:9].astype(np.float64), obs


def distances(obs: np.ndarray) -> np.ndarray:
    """Distance from the ee to the goal at every step, `[n, steps + 1]`."""
    return np.linalg.norm(obs[..., 0:3] - obs[..., 6:9], axis=-1)


def outcomes(obs: np.ndarray, threshold: float) -> dict:
    d = distances(obs)
    return {"final": d[:, -1] < threshold, "any_step": (d[:, 1:] < threshold).any(axis=1)}


def compare(policy: NumpyPolicy, env, sim: PandaGym, episodes: int, seed: int,
            own_resets: bool = True, goal_sets: int = 0) -> dict:  # fmt: skip
    """The policy in ours and in panda-gym from the same goals (and from its resets)."""
    threshold = policy.layout["threshold"]
    clock = time.perf_counter()
    goals, ours = our_episodes(env, policy, episodes, seed)
    ours_s = time.perf_counter() - clock
    clock = time.perf_counter()
    same = panda_gym_episodes(sim, policy, goals=goals)
    same_s = time.perf_counter() - clock
    ours_ok, same_ok = outcomes(ours, threshold), outcomes(same, threshold)
    a, b = ours_ok["final"], same_ok["final"]
    gap = np.linalg.norm(ours[..., 0:3] - same[..., 0:3], axis=-1)  # ee positions, [n, T+1]
    # The first action is the same in both (the same reset observation): what it did.
    moved_ours, moved_same = ours[:, 1, 0:3] - ours[:, 0, 0:3], same[:, 1, 0:3] - same[:, 0, 0:3]
    low = same[:, 1:, 2].min(axis=1) < TABLE_CLEARANCE  # panda-gym's ee near its table
    d_ours, d_same = distances(ours)[:, -1], distances(same)[:, -1]
    differ = np.flatnonzero(a != b)
    row = {
        "policy_env": policy.layout["env"],
        "epoch": policy.layout["provenance"].get("epoch"),
        "episodes": episodes,
        "ours_success": float(a.mean()),
        "same_goals_success": float(b.mean()),
        "ours_success_any_step": float(ours_ok["any_step"].mean()),
        "same_goals_success_any_step": float(same_ok["any_step"].mean()),
        "agreement": {
            "both_succeed": int((a & b).sum()),
            "both_fail": int((~a & ~b).sum()),
            "only_ours": int((a & ~b).sum()),
            "only_panda_gym": int((~a & b).sum()),
        },
        "episodes_agreeing": float((a == b).mean()),
        "reset_obs_max_error": float(np.abs(ours[:, 0] - same[:, 0]).max()),
        "first_step": {
            "ee_position_max_error_m": float(np.abs(ours[:, 1, 0:3] - same[:, 1, 0:3]).max()),
            "ee_velocity_max_error_m_s": float(np.abs(ours[:, 1, 3:6] - same[:, 1, 3:6]).max()),
            "displacement_median_ratio": float(
                np.median(np.linalg.norm(moved_ours, axis=-1) / np.linalg.norm(moved_same, axis=-1))
            ),
            "displacement_median_cosine": float(
                np.median(
                    np.sum(moved_ours * moved_same, -1)
                    / (np.linalg.norm(moved_ours, axis=-1) * np.linalg.norm(moved_same, axis=-1))
                )
            ),  # fmt: skip
            "displacement_median_gap_m": float(
                np.median(np.linalg.norm(moved_ours - moved_same, axis=-1))
            ),
        },
        "ee_gap_m": {
            "median_final": float(np.median(gap[:, -1])),
            "p90_final": float(np.quantile(gap[:, -1], 0.9)),
            "max_any_step": float(gap.max()),
        },
        "final_distance_median_m": {
            "ours": float(np.median(d_ours)),
            "same_goals": float(np.median(d_same)),
        },  # fmt: skip
        "table": {
            "episodes_below_clearance": int(low.sum()),
            "agreeing_below_clearance": float((a == b)[low].mean()) if low.any() else None,
            "agreeing_above_clearance": float((a == b)[~low].mean()) if (~low).any() else None,
        },
        "differing_episodes": [
            {
                "episode": int(i),
                "goal": goals[i].round(4).tolist(),
                "ours_final_distance": round(float(d_ours[i]), 5),
                "panda_gym_final_distance": round(float(d_same[i]), 5),
                "panda_gym_min_ee_z": round(float(same[i, 1:, 2].min()), 4),
            }
            for i in differ
        ],  # fmt: skip
        "ours_successes": "".join("1" if s else "0" for s in a),
        "same_goals_successes": "".join("1" if s else "0" for s in b),
        "seconds": {"ours": round(ours_s, 1), "same_goals": round(same_s, 1)},
    }
    if own_resets:
        clock = time.perf_counter()
        own = panda_gym_episodes(sim, policy, seeds=seed + np.arange(episodes))
        own_ok = outcomes(own, threshold)
        # and ours from those goals: whether a gap to ours comes from the goals drawn
        _, ours_own = our_episodes(env, policy, episodes, seed, goals=own[:, 0, 6:9])
        c = outcomes(ours_own, threshold)["final"]
        row["ours_on_own_resets_goals_success"] = float(c.mean())
        row["own_resets_episodes_agreeing"] = float((c == own_ok["final"]).mean())
        row["own_resets_success"] = float(own_ok["final"].mean())
        row["own_resets_success_any_step"] = float(own_ok["any_step"].mean())
        row["own_over_ours"] = float(own_ok["final"].mean() / max(a.mean(), 1e-12))
        row["seconds"]["own_resets"] = round(time.perf_counter() - clock, 1)
    if goal_sets:
        clock = time.perf_counter()
        row["goal_sets"] = goal_set_success(env, sim, policy, episodes, seed, goal_sets)
        row["seconds"]["goal_sets"] = round(time.perf_counter() - clock, 1)
    return row


def panda_gym_goals(sim: PandaGym, seeds) -> np.ndarray:
    """The goals of panda-gym's resets with these seeds (float32, as it observes them)."""
    return np.stack([sim.reset(int(seed))[6:9] for seed in seeds])


def goal_set_success(env, sim: PandaGym, policy: NumpyPolicy, episodes: int, seed: int,
                     sets: int) -> dict:  # fmt: skip
    """Success in ours over further sets of `episodes` goals: `sets` drawn by our reset
    (seeds after `seed`) and `sets` by panda-gym's (the seeds after its own resets'):
    how much a rate moves with the goals drawn alone."""
    threshold = policy.layout["threshold"]
    ours, theirs = [], []
    for k in range(1, sets + 1):
        _, obs = our_episodes(env, policy, episodes, seed + k)
        ours.append(float(outcomes(obs, threshold)["final"].mean()))
        goals = panda_gym_goals(sim, seed + k * episodes + np.arange(episodes))
        _, obs = our_episodes(env, policy, episodes, seed, goals=goals)
        theirs.append(float(outcomes(obs, threshold)["final"].mean()))
    return {"our_reset_seeds": [seed + k for k in range(1, sets + 1)], "our_reset_draws": ours,
            "panda_gym_seed_starts": [seed + k * episodes for k in range(1, sets + 1)],
            "panda_gym_draws": theirs}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Args:
    policies: tyro.conf.Positional[tuple[Path, ...]]
    """Exported Panda policy files (`train.py export`, ee control)."""
    episodes: int = 500
    """Episodes per set (ours, same goals, own resets)."""
    seed: int = 0
    """Seed of our goals, and the first of panda-gym's reset seeds."""
    ours_env: str = "panda-reach"
    """Our env: panda-reach (MJX) or panda-reach-analytic (the same dynamics in closed form)."""
    own_resets: bool = True
    """Also run panda-gym from its own resets."""
    goal_sets: int = 0
    """Also run ours from this many further goal sets of each draw (ours, panda-gym's)."""
    out_dir: Path | None = None
    """Where panda_gym_transfer.json and .md go (default
    results/<platform>-<commit>-panda-transfer)."""


COLUMNS = (
    "policy", "epoch", "ours_success", "same_goals_success", "agreement",
    "own_resets_success", "ours_on_own_resets_goals_success", "ours_success_any_step",
    "same_goals_success_any_step",
)  # fmt: skip


def _cell(row: dict, column: str) -> str:
    value = row.get(column)
    if column == "agreement":
        n = value
        return (f"{n['both_succeed']} / {n['both_fail']} / {n['only_ours']} / "
                f"{n['only_panda_gym']}")  # fmt: skip
    if isinstance(value, float):
        return f"{value:.1%}"
    return "" if value is None else str(value)


def table(rows: list[dict]) -> str:
    header = [c if c != "agreement" else "both ok / both fail / only ours / only panda-gym"
              for c in COLUMNS]  # fmt: skip
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(row, c) for c in COLUMNS) + " |" for row in rows]
    return "\n".join(lines)


def main(args: Args, print_fn=print) -> int:
    why = missing_panda_gym()
    if why is not None:
        print(f"error: {why}", file=sys.stderr)
        return 2
    if args.ours_env not in PANDA_ENVS:
        print(
            f"error: --ours-env {args.ours_env!r}: one of {', '.join(PANDA_ENVS)}", file=sys.stderr
        )
        return 2
    if not args.policies or args.episodes < 1:
        print("error: give at least one policy file and --episodes >= 1", file=sys.stderr)
        return 2
    policies = []
    for path in args.policies:
        try:
            policy = NumpyPolicy.load(path)
            check_policy(policy, path)
        except (OSError, ValueError, KeyError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        policies.append(policy)

    from envs import make_env
    from mjxher.host.provenance import provenance, versions

    env = make_env(args.ours_env, control="ee")
    sim = PandaGym(policies[0].layout["threshold"])
    try:
        theirs, ours = sim.interface(), our_interface(env)
        rows = []
        for path, policy in zip(args.policies, policies, strict=True):
            row = compare(
                policy, env, sim, args.episodes, args.seed, args.own_resets, args.goal_sets
            )
            rows.append({"policy": str(path), **row})
            print_fn(table(rows[-1:]).splitlines()[-1])
    finally:
        sim.close()
    root = Path(__file__).resolve().parents[1]
    meta = {**provenance(), "versions": versions("gymnasium", "panda-gym", "pybullet"),
            "sources": sources(root),
            "settings": {**dataclasses.asdict(args), "policies": [str(p) for p in args.policies],
                         "out_dir": None, "table_clearance_m": TABLE_CLEARANCE}}  # fmt: skip
    matches = interface_matches(ours, theirs)
    result = {"meta": meta, "interface": {"ours": ours, "panda_gym": theirs, "matches": matches},
              "rows": rows}  # fmt: skip
    print_fn(table(rows))
    print_fn(
        "interface: " + ", ".join(f"{k} {'same' if v else 'DIFFERS'}" for k, v in matches.items())
    )
    out_dir = args.out_dir or (
        root / "results" / f"{meta['platform']}-{meta['commit']}-panda-transfer"
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "panda_gym_transfer.json").write_text(json.dumps(result, indent=1) + "\n")
    caption = (f"{meta['device']} ({meta['platform']}), commit {meta['commit']}, ours "
               f"{args.ours_env}, panda-gym {versions['panda-gym']}, pybullet "
               f"{versions['pybullet']}, seed {args.seed}, {meta['date']}")  # fmt: skip
    (out_dir / "panda_gym_transfer.md").write_text(caption + "\n\n" + table(rows) + "\n")
    print_fn(f"wrote {out_dir / 'panda_gym_transfer.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(tyro.cli(Args)))
