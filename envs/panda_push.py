"""PandaPush in MJX: panda-gym 3's PandaPush-v3 task on our Panda MJCF, with contacts.

The arm and its control are PandaReach's (envs/panda.py): the same ee actions, IK and
PyBullet-like joint motors. What is new is the cube on the table and MuJoCo's contact
physics (envs/assets/panda_push.xml says what that changes against PyBullet).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State
from mujoco import mjx
from mujoco.mjx._src import solver as mjx_solver

from envs.panda import EE_PARTS, PandaReach

MODEL_PATH = Path(__file__).parent / "assets" / "panda_push.xml"
N_ARM = 7  # the arm's joints come first in qpos and qvel; the cube's free joint follows
# The object's parts of an object task's observation, and its goal's: (name, width, meaning).
OBJECT_PARTS = (
    ("object_position", 3, "the object's centre in world m"),
    ("object_rotation", 3, "the object's roll, pitch, yaw in rad (PyBullet's euler)"),
    ("object_velocity", 3, "the object's linear velocity in world m/s"),
    ("object_angular_velocity", 3, "the object's angular velocity in world rad/s"),
)
OBJECT_GOAL_PART = ("desired_goal", 3, "the goal for the object's centre in world m")


def euler_from_quaternion(quat: jax.Array) -> jax.Array:
    """PyBullet's getEulerFromQuaternion (roll, pitch, yaw; R = Rz Ry Rx) of MuJoCo's
    (w, x, y, z) quaternions `[..., 4]`, its gimbal-lock branches included."""
    w, x, y, z = (quat[..., i] for i in range(4))
    sarg = -2.0 * (x * z - w * y)
    roll = jnp.arctan2(2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)
    yaw = jnp.arctan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    down, up = sarg <= -0.99999, sarg >= 0.99999
    pitch = jnp.where(down, -0.5 * jnp.pi, jnp.where(up, 0.5 * jnp.pi, jnp.arcsin(sarg)))
    roll = jnp.where(down | up, 0.0, roll)
    yaw = jnp.where(down, 2.0 * jnp.arctan2(x, -y), yaw)
    yaw = jnp.where(up, 2.0 * jnp.arctan2(-x, y), yaw)
    return jnp.stack([roll, pitch, yaw], axis=-1)


def _rotate(quat: jax.Array, vec: jax.Array) -> jax.Array:
    """`vec` (body frame) in world axes, for a unit (w, x, y, z) quaternion."""
    w, axis = quat[..., :1], quat[..., 1:]
    t = 2.0 * jnp.cross(axis, vec)
    return vec + w * t + jnp.cross(axis, t)


class PandaPush(PandaReach):
    """The Panda, gripper blocked closed, must push a 4 cm cube to a goal on the table.

    panda-gym 3.0.7 (envs/tasks/push.py, envs/panda_tasks.py PandaPushEnv): the cube
    (1 kg) starts at rest, upright, at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the
    goal at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the arm at its neutral pose.
    Observation (21): ee position, ee velocity, object position, object orientation
    (PyBullet's euler angles), object linear velocity, object angular velocity (world
    axes), desired goal. Achieved goal = object position; success and reward at 0.05 m
    (GoalEnv's). Control "ee" (or "joints") as PandaReach's: 3-D action x 0.05 m.
    Episodes are 50 steps (panda-gym's TimeLimit) and never end early.
    """

    obj_low = (-0.15, -0.15)
    obj_high = (0.15, 0.15)
    goal_low = (-0.15, -0.15, 0.02)
    goal_high = (0.15, 0.15, 0.02)
    object_size = 0.04
    model_path = MODEL_PATH  # the task's scene; a subclass names its own
    reference_task = "PandaPush-v3"
    achieved_part = "object_position"

    def __init__(self, reward_type: str = "sparse", threshold: float | None = None, control="ee"):
        # PandaReach builds the arm's model, limits and motor dynamics from panda.xml
        # (its ArmDynamics needs a contact-free chain); the task model's arm is the same
        # (tests check it), so the controller drives it unchanged.
        super().__init__(reward_type, threshold, control)
        self.mj_model = mujoco.MjModel.from_xml_path(str(self.model_path))
        self.model = mjx.put_model(self.mj_model)
        self._chain = self._read_chain(self.mj_model, self.mj_model.site("grasp").id)
        self._object_qpos = self.mj_model.jnt_qposadr[self.mj_model.joint("object").id]

    @property
    def observation_size(self) -> int:
        return 21

    def reset(self, rng: jax.Array) -> State:
        goal, object_pos = self.sample_goal_and_object(rng)
        return self.reset_to(self._neutral, goal, object_pos)

    def sample_goal_and_object(self, rng: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The goal (3) and the object's start (3) that `reset(rng)` draws (the goal
        first, as panda-gym), without building the state."""
        goal_key, object_key = jax.random.split(rng)
        low, high = jnp.asarray(self.goal_low), jnp.asarray(self.goal_high)
        goal = jax.random.uniform(goal_key, (3,), minval=low, maxval=high)
        xy = jax.random.uniform(
            object_key, (2,), minval=jnp.asarray(self.obj_low), maxval=jnp.asarray(self.obj_high)
        )
        return goal, jnp.append(xy, self.object_size / 2)

    def reset_to(self, qpos: jax.Array, goal: jax.Array, object_pos: jax.Array = None) -> State:
        """The state at rest with the arm at joint angles `qpos` (7), the cube upright at
        `object_pos` (default: the table's centre) and this goal."""
        if object_pos is None:
            object_pos = jnp.array([0.0, 0.0, self.object_size / 2])
        upright = jnp.array([1.0, 0.0, 0.0, 0.0])
        full = jnp.concatenate([qpos, object_pos, upright]).astype(qpos.dtype)
        return self._at_rest(full, goal)

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        target = self._joint_targets(data.qpos[:N_ARM], data.qvel[:N_ARM], action)

        def substep(_, d):
            return self._physics_step(d, lambda d: self._arm_torques(d, target))

        data = jax.lax.fori_loop(0, self.n_substeps, substep, data)
        obs = self._observation(data)
        reward = self.reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _physics_step(self, data: mjx.Data, control) -> mjx.Data:
        """mjx.step (implicitfast, no sensors), its inputs set by `control(data) -> data`
        between MJX's velocity and actuation stages: there MJX has computed the mass
        matrix and bias forces at this state, which the motors need too."""
        m = self.model
        data = control(mjx.fwd_velocity(m, mjx.fwd_position(m, data)))
        data = mjx.fwd_acceleration(m, mjx.fwd_actuation(m, data))
        return mjx.implicit(m, mjx_solver.solve(m, data))

    def _arm_torques(self, data: mjx.Data, target: jax.Array) -> mjx.Data:
        """`data` with ctrl the motors' torques toward `target`, from the arm's block of
        MJX's mass matrix and bias forces: the motors see the arm alone (the cube is a
        tree of its own, so the block is the arm's M and c + g, as ArmDynamics.dynamics
        computes them); the cube's push on the fingers acts through the contact solver."""
        qpos, qvel, dynamics = self._arm_state(data)
        return data.replace(ctrl=self._motor_torques(qpos, qvel, target, dynamics))

    def _arm_state(self, data: mjx.Data):
        """The arm's joint angles, speeds, and (M, bias) from MJX, as motor_torques takes
        them (nested lists of scalars)."""
        matrix = data._impl.M[:N_ARM, :N_ARM]
        bias = data.qfrc_bias[:N_ARM]
        dynamics = ([[matrix[i, j] for j in range(N_ARM)] for i in range(N_ARM)],
                    [bias[i] for i in range(N_ARM)])  # fmt: skip
        return data.qpos[:N_ARM], data.qvel[:N_ARM], dynamics

    def _observation(self, data: mjx.Data) -> jax.Array:
        return self._observation_of(data.qpos, data.qvel, data.mocap_pos[0])

    def _observation_of(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array) -> jax.Array:
        """The 21 observation entries from a state's qpos (14), qvel (13) and goal."""
        arm = super()._observation_of(qpos[:N_ARM], qvel[:N_ARM], goal)[:6]
        start = self._object_qpos
        pos, quat = qpos[start : start + 3], qpos[start + 3 : start + 7]
        # MuJoCo's free joint: linear velocity in world axes, angular in the body's.
        vel, spin = qvel[N_ARM : N_ARM + 3], qvel[N_ARM + 3 : N_ARM + 6]
        rotation = euler_from_quaternion(quat)
        return jnp.concatenate([arm, pos, rotation, vel, _rotate(quat, spin), goal])

    def ee_position(self, state: State) -> jax.Array:
        return self.forward_kinematics(state.pipeline_state.qpos[..., :N_ARM])

    def object_position(self, obs: jax.Array) -> jax.Array:
        return obs[..., 6:9]

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 6:9]

    def desired_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 18:21]

    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.concatenate([obs[..., :18], goal], axis=-1)

    def observation_parts(self) -> tuple[tuple[str, int, str], ...]:
        return (*EE_PARTS, *OBJECT_PARTS, OBJECT_GOAL_PART)
