"""Sparse-goal Reacher in MJX: Gymnasium's Reacher-v5 with the report's goal wrapper."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State
from mujoco import mjx

from envs.base import GoalEnv, layout_slices

MODEL_PATH = Path(__file__).parent / "assets" / "reacher.xml"
# The observation's parts in order (Gymnasium's Reacher-v5): (name, width, meaning).
OBSERVATION_PARTS = (
    ("cos_q", 2, "cos of the two joint angles"),
    ("sin_q", 2, "sin of the two joint angles"),
    ("target_xy", 2, "the target's x, y in m (the desired goal)"),
    ("dq", 2, "the two joint velocities in rad/s"),
    ("fingertip_minus_target", 2, "fingertip xy - target xy in m"),
)


class Reacher(GoalEnv):
    """Two-link arm whose fingertip must reach a target on a disc of radius 0.2.

    Observation (10, as Gymnasium's v5): cos q, sin q, target xy, dq,
    fingertip - target. Desired goal = target xy; achieved goal = fingertip xy.
    One env step is `frame_skip` = 2 MuJoCo steps of 0.01 s with RK4.
    """

    goal_size = 2
    default_threshold = 0.015
    frame_skip = 2
    target_radius = 0.2

    def __init__(self):
        # The MJCF's solver settings (no warm start, 1 Newton iteration, no
        # line-search steps) give MJX a step without loops, exact in float32 too.
        self.mj_model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.model = mjx.put_model(self.mj_model)
        self._fingertip = self.mj_model.body("fingertip").id

    @property
    def observation_size(self) -> int:
        return 10

    @property
    def action_size(self) -> int:
        return 2

    def reset(self, rng: jax.Array) -> State:
        arm_key, target_key, vel_key = jax.random.split(rng, 3)
        arm = jax.random.uniform(arm_key, (2,), minval=-0.1, maxval=0.1)
        qvel = jnp.concatenate(
            [jax.random.uniform(vel_key, (2,), minval=-0.005, maxval=0.005), jnp.zeros(2)]
        )
        qpos = jnp.concatenate([arm, self._sample_target(target_key)])
        return self.reset_to(qpos, qvel)

    def _sample_target(self, rng: jax.Array) -> jax.Array:
        # Uniform on the disc. Gymnasium redraws from the square until the norm is
        # below the radius; polar sampling with sqrt(u) has the same law, no loop.
        radius_key, angle_key = jax.random.split(rng)
        radius = self.target_radius * jnp.sqrt(jax.random.uniform(radius_key))
        angle = jax.random.uniform(angle_key, minval=-jnp.pi, maxval=jnp.pi)
        return radius * jnp.stack([jnp.cos(angle), jnp.sin(angle)])

    def reset_to(self, qpos: jax.Array, qvel: jax.Array) -> State:
        """The state right after a reset with these joint positions and velocities."""
        data = mjx.make_data(self.model).replace(qpos=qpos, qvel=qvel)
        data = mjx.forward(self.model, data)
        obs = self._observation(data)
        zero = jnp.zeros((), qpos.dtype)
        return State(
            data, obs, self.task_reward(self.achieved_goal(obs), self.desired_goal(obs)), zero, {}
        )

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state.replace(ctrl=action)
        for _ in range(self.frame_skip):  # unrolled: no loop overhead on the device
            data = mjx.step(self.model, data)
        obs = self._observation(data)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _observation(self, data: mjx.Data) -> jax.Array:
        return self._observation_of(data.qpos, data.qvel, data.xpos[self._fingertip, :2])

    @staticmethod
    def _observation_of(qpos: jax.Array, qvel: jax.Array, fingertip: jax.Array) -> jax.Array:
        """Gymnasium's layout, whatever computed the state and the fingertip."""
        return jnp.concatenate(
            [jnp.cos(qpos[:2]), jnp.sin(qpos[:2]), qpos[2:], qvel[:2], fingertip - qpos[2:]]
        )

    def fingertip(self, state: State) -> jax.Array:
        return state.pipeline_state.xpos[self._fingertip, :2]

    def desired_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 4:6]

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 4:6] + obs[..., 8:10]

    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        # Listing 2 of the report: the target entries and the fingertip-target vector.
        fingertip = self.achieved_goal(obs)
        return jnp.concatenate([obs[..., :4], goal, obs[..., 6:8], fingertip - goal], axis=-1)

    def observation_layout(self, steps: int, threshold: float) -> dict:
        gear = [float(g) for g in self.mj_model.actuator_gear[:, 0]]
        return {
            "observation": layout_slices(OBSERVATION_PARTS),
            "desired_goal": ["target_xy"],
            "achieved_goal": ["target_xy", "fingertip_minus_target"],  # their sum
            "action": {
                "size": 2,
                "low": -1.0,
                "high": 1.0,
                "meaning": "motor controls of joint0 and joint1: torque = gear x action",
                "gear": gear,
            },
            "episode_steps": steps,
            "frame_skip": self.frame_skip,
            "timestep": float(self.mj_model.opt.timestep),
            "reference": "Gymnasium Reacher-v5 (MuJoCo): its 10-D observation as is",
            "success": f"|achieved - desired| < {threshold} after the last step",
        }
