"""What the transfer tools share: panda-gym's PandaReach-v3 with our observation vector
(`PandaGym`, the one panda-gym wrapper: `tools/gym_transfer.py`,
`tools/panda_gym_transfer.py`, `tools/panda_gym_motion.py`), and an exported NumPy
policy's episodes in our env (`policy_episodes`, through `mjxher.core.rollout`).

panda-gym (3.0.7, with pybullet) is a tool of these scripts, not a dependency of the
project: `pip install panda-gym==3.0.7`."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

import numpy as np


def missing_panda_gym() -> str | None:
    """Why panda-gym cannot run here, or None."""
    missing = [name for name in ("panda_gym", "pybullet") if importlib.util.find_spec(name) is None]
    if missing:
        return (f"{' and '.join(missing)} not installed: this tool needs panda-gym "
                "(pip install panda-gym==3.0.7, which brings pybullet)")  # fmt: skip
    return None


class PandaGym:
    """panda-gym's PandaReach-v3 (ee control, sparse) with our observation vector: its
    `observation` (ee position, ee velocity) followed by its `desired_goal`. `step`
    steps the unwrapped env (`base`): no TimeLimit, and no end at the first success."""

    def __init__(self, threshold: float = 0.05):
        import gymnasium
        import panda_gym  # noqa: F401  (registers the envs)

        self.env = gymnasium.make("PandaReach-v3", control_type="ee", reward_type="sparse")
        self.max_episode_steps = self.env.spec.max_episode_steps
        self.base = self.env.unwrapped
        self.base.task.distance_threshold = threshold

    @staticmethod
    def vector(obs: dict) -> np.ndarray:
        return np.concatenate([obs["observation"], obs["desired_goal"]])

    def reset(self, seed: int | None = None) -> np.ndarray:
        return self.vector(self.env.reset(seed=seed)[0])

    def reset_to(self, goal: np.ndarray) -> np.ndarray:
        """An episode at the neutral pose with this goal."""
        self.env.reset(seed=0)  # the arm to the neutral pose; the goal drawn is replaced
        goal = np.asarray(goal, np.float64)
        self.base.task.goal = goal
        self.base.sim.set_base_pose("target", goal, np.array([0.0, 0.0, 0.0, 1.0]))
        return self.vector(self.base._get_obs())

    def step(self, action: np.ndarray) -> np.ndarray:
        return self.vector(self.base.step(np.asarray(action, np.float32))[0])

    def action_scale(self, action: np.ndarray) -> np.ndarray:
        """The IK target's offset from the ee position for `action`, from the neutral
        pose: 0.05 m x action if the scale is 0.05 (the first step, no z clip)."""
        self.reset_to(np.zeros(3))
        robot, targets = self.base.robot, []
        original = robot.inverse_kinematics

        def recording(link, position, orientation):
            targets.append(np.array(position))
            return original(link=link, position=position, orientation=orientation)

        robot.inverse_kinematics = recording
        try:
            start = robot.get_ee_position()
            self.base.step(np.asarray(action, np.float32))
        finally:
            robot.inverse_kinematics = original
        return targets[0] - start

    def base_frame_position(self) -> list[float]:
        """The arm's base link frame in the world (PyBullet reports its centre of mass)."""
        client, body = self.base.sim.physics_client, self.base.sim._bodies_idx["panda"]
        com_pos, com_rot = client.getBasePositionAndOrientation(body)
        inertial_pos, inertial_rot = client.getDynamicsInfo(body, -1)[3:5]
        frame = client.multiplyTransforms(
            com_pos, com_rot, *client.invertTransform(inertial_pos, inertial_rot)
        )
        return [round(x, 12) for x in frame[0]]

    def interface(self) -> dict:
        """What panda-gym's objects say about the task's interface."""
        sim, robot, task = self.base.sim, self.base.robot, self.base.task
        obs = self.base._get_obs()
        action = np.array([0.6, -0.4, 0.2])
        return {
            "observation": {key: list(value.shape) for key, value in obs.items()},
            "achieved_goal_is_observation_0_3": bool(
                np.array_equal(obs["achieved_goal"], obs["observation"][:3])
            ),
            "ee_link": int(robot.ee_link),
            "action_space": [
                list(robot.action_space.shape),
                float(robot.action_space.low[0]),
                float(robot.action_space.high[0]),
            ],  # fmt: skip
            "action_scale_m": (self.action_scale(action) / action).tolist(),
            "timestep_s": float(sim.timestep),
            "substeps": int(sim.n_substeps),
            "episode_steps": int(self.max_episode_steps),
            "goal_low": task.goal_range_low.tolist(),
            "goal_high": task.goal_range_high.tolist(),
            "threshold": float(task.distance_threshold),
            "base_position": self.base_frame_position(),
            "neutral_joints": robot.neutral_joint_values[:7].tolist(),
        }

    def close(self) -> None:
        self.env.close()


def host_policy(act: Callable[[np.ndarray], np.ndarray], action_size: int):
    """A host function `act(obs [n, obs]) -> actions [n, act]` (a NumPy policy) as a
    rollout's policy (`mjxher.core.rollout.Policy`): called at each step through
    `jax.pure_callback`, its actions cast to the observations' dtype."""

    import jax

    def policy(obs, _):
        shape = jax.ShapeDtypeStruct((obs.shape[0], action_size), obs.dtype)
        return jax.pure_callback(lambda o: np.asarray(act(o), shape.dtype), shape, obs)

    return policy


# (id(env), id(policy)) -> (env, policy, their compiled episodes): the entry holds both,
# so that neither id is reused while it stands.
_PROGRAMS: dict = {}


def policy_episodes(env, policy, state) -> np.ndarray:
    """A NumPy policy's (`mjxher.trained.policy`, called on the host at each step)
    observations `[n, steps + 1, obs]` in our `env` from the batched `state`, for the
    policy's episode steps: one program per env and policy."""
    key = (id(env), id(policy))
    if key not in _PROGRAMS:
        import jax

        from mjxher.core.rollout import rollout_from

        act, steps = host_policy(policy, env.action_size), policy.layout["episode_steps"]
        program = jax.jit(lambda state: rollout_from(env, act, state, steps)[1])
        _PROGRAMS[key] = (env, policy, program)
    return np.asarray(_PROGRAMS[key][2](state))
