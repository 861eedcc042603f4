"""panda-gym's envs in a process of their own, stepped in lockstep for another process.

    PYTHON tools/panda_gym_worker.py     # PYTHON: an interpreter with panda-gym 3.0.7

Run by `tools/make_panda_gym_object_reference.py` (`PandaGymWorker`), so that the
policies act from the project's interpreter (JAX) while PyBullet runs in one that has
panda-gym, which the project does not depend on. This file imports numpy, gymnasium
and panda_gym only. Requests and replies are pickled tuples on stdin and on the
process's original stdout; the C-level stdout is moved to stderr first, as PyBullet
prints there.
"""

import os
import pickle
import sys


def main() -> None:
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # PyBullet's prints go to stderr, not into the replies
    sys.stdout = sys.stderr
    requests = sys.stdin.buffer

    import importlib.metadata

    import gymnasium
    import numpy as np
    import panda_gym  # noqa: F401  (registers the envs)

    envs = []

    def flat(obs):
        return np.concatenate([obs["observation"], obs["desired_goal"]])

    def make(env_id, count):
        envs.clear()
        for _ in range(count):
            env = gymnasium.make(env_id, control_type="ee", reward_type="sparse")
            envs.append(env)
        spec, task = envs[0].spec, envs[0].unwrapped.task
        return {
            "max_episode_steps": spec.max_episode_steps,
            "distance_threshold": float(task.distance_threshold),
            "kwargs": {k: v for k, v in spec.kwargs.items() if isinstance(v, str | int | float)},
            "versions": {
                name: importlib.metadata.version(name)
                for name in ("panda-gym", "pybullet", "gymnasium", "numpy")
            },  # fmt: skip
            "python": sys.version.split()[0],
        }

    def reset(seeds):
        """The first len(seeds) envs reset, each with its seed: the flat observations
        `[n, obs]` and, to check the layout, what the robot and the task report beside
        them."""
        out, parts = [], {"ee": [], "ee_velocity": [], "width": [], "object": [], "achieved": []}
        for env, seed in zip(envs, seeds, strict=False):  # the first len(seeds) envs
            obs, _ = env.reset(seed=int(seed))
            base = env.unwrapped
            out.append(flat(obs))
            parts["ee"].append(base.robot.get_ee_position())
            parts["ee_velocity"].append(base.robot.get_ee_velocity())
            parts["width"].append(base.robot.get_fingers_width())
            parts["object"].append(base.sim.get_base_position("object"))
            parts["achieved"].append(obs["achieved_goal"])
        return np.stack(out), {k: np.stack(v) for k, v in parts.items()}

    def step(actions):
        """One step of the first len(actions) unwrapped envs (no TimeLimit; a success ends
        nothing): `[n, obs]`."""
        out = []
        for env, action in zip(envs, actions, strict=False):
            out.append(flat(env.unwrapped.step(np.asarray(action, np.float32))[0]))
        return np.stack(out)

    handlers = {"make": make, "reset": reset, "step": step}
    while True:
        try:
            name, *args = pickle.load(requests)
        except EOFError:
            break
        if name == "close":
            break
        pickle.dump(handlers[name](*args), replies)
        replies.flush()
    for env in envs:
        env.close()


if __name__ == "__main__":
    main()
