"""PandaReach with MuJoCo's dynamics for our Panda MJCF written out in plain JAX.

The same model, motors and integrator as `envs.panda` (MJX): a serial chain of seven
hinges under gravity, no limits, torque motors, and MuJoCo's implicitfast step; but
no table: where the MJX env's fingers touch the table top (`table_clearance` < 0),
these pass through it, and the two part (docs/PANDA.md says how often). MJX's
general pipeline launches about 12,000 kernels for one 16-env step (20 substeps),
so on a GPU it is launch-bound at milliseconds; here a substep is the chain's mass
matrix (composite rigid bodies), its Coriolis and gravity forces (Newton-Euler) and
unrolled 7x7 LDL^T solves, all elementwise over the batch, so that XLA fuses it into
a few kernels (`envs.arm`). Every number comes from the compiled MjModel; the tests
check the mass matrix, forces, accelerations and steps against MuJoCo's C library,
and whole episodes that stay above the table against the MJX env.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State
from flax import struct

from envs.arm import ArmDynamics
from envs.panda import PandaReach

__all__ = ["ArmDynamics", "ArmState", "PandaReachAnalytic"]


@struct.dataclass
class ArmState:
    """The pipeline state: joint angles and velocities, the motors' torques of the last
    2 ms step (mjx.Data.ctrl in the MJX env) and the desired goal (its mocap_pos)."""

    qpos: jax.Array
    qvel: jax.Array
    ctrl: jax.Array
    goal: jax.Array


class PandaReachAnalytic(PandaReach):
    """PandaReach as `envs.panda.PandaReach`, stepped with the dynamics written out.

    Same observations, goals, resets, rewards and controls (the same IK and motor
    torques); the pipeline state is an `ArmState` instead of mjx.Data. The arm alone:
    the fingers' contact with the table is left out (the MJX env's only contact).
    """

    @property
    def backend(self) -> str:
        return "closed-form"

    def reset_to(self, qpos: jax.Array, goal: jax.Array) -> State:
        """The state at rest at joint angles `qpos`, with this goal (and no torque yet)."""
        zeros = jnp.zeros_like(qpos)
        arm = ArmState(qpos=qpos, qvel=zeros, ctrl=zeros, goal=goal)
        obs = self._observation_of(arm.qpos, arm.qvel, goal)
        zero = jnp.zeros((), jnp.float32)
        return State(arm, obs, self.task_reward(self.achieved_goal(obs), goal), zero, {})

    def step(self, state: State, action: jax.Array) -> State:
        arm = state.pipeline_state
        target = self._joint_targets(arm.qpos, arm.qvel, action)

        def substep(_, qvc):
            return self._arm_substep(qvc[0], qvc[1], target)

        q, v, ctrl = jax.lax.fori_loop(0, self.n_substeps, substep, (arm.qpos, arm.qvel, arm.ctrl))
        arm = arm.replace(qpos=q, qvel=v, ctrl=ctrl)
        obs = self._observation_of(q, v, arm.goal)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=arm, obs=obs, reward=reward)

    def _arm_substep(self, q: jax.Array, v: jax.Array, target: jax.Array):
        """One 2 ms step of the arm toward joint targets `target`: (q, v, ctrl) after it."""
        dynamics = self.arm.dynamics(q, v)  # once, for the motors and the step
        ctrl = self._motor_torques(q, v, target, dynamics)
        return (*self.arm.step(q, v, ctrl, dynamics), ctrl)
