"""PandaPush in MJX: panda-gym 3's PandaPush-v3 task, the arm in closed form, the hand and
the cube in MJX.

The arm's motion is panda-reach-analytic's (envs/panda_analytic.py: PandaReach's ee
actions, IK and PyBullet-like joint motors on panda.xml's arm, 20 steps of 2 ms an env
step); MJX simulates only the hand, on three slide joints, and the cube, in 5 ms steps:
each MJX step the hand's motors bring the hand onto where the arm's grasp site is at that
step's end (envs/assets/panda_push.xml says what this drops).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.panda import EE_PARTS
from envs.panda_analytic import PandaReachAnalytic

MODEL_PATH = Path(__file__).parent / "assets" / "panda_push.xml"
N_ARM = 7  # the closed-form arm's joints; its angles and speeds are mjx.Data.userdata
HAND = slice(0, 3)  # the hand's qpos (the grasp site's world position) and qvel come first
# The lowest the hand's target goes: the grasp site above the fingertips (panda.xml's
# fingers), where panda-gym's table stops them.
FINGERTIPS = 0.0072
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


class Table:
    """The table part of an object task: panda_push.xml's fixed top, the goal's marker the
    only mocap body, nothing applied to the object. A task with another table names its
    own class (`PandaPush.table_type`, PandaSlide's `SlideTable`); the env builds it on
    the task's model."""

    def __init__(self, model: mujoco.MjModel):
        del model  # a fixed table reads nothing from the model

    def mocap_positions(self, qpos: jax.Array, goal: jax.Array) -> jax.Array:
        """The mocap bodies' positions at rest: the goal's marker."""
        return goal[None].astype(qpos.dtype)

    def inputs(self, data: mjx.Data) -> mjx.Data:
        """What the table sets before an MJX step (besides the motors): nothing."""
        return data


class PandaPush(PandaReachAnalytic):
    """The Panda, gripper blocked closed, must push a 4 cm cube to a goal on the table.

    panda-gym 3.0.7 (envs/tasks/push.py, envs/panda_tasks.py PandaPushEnv): the cube
    (1 kg) starts at rest, upright, at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the
    goal at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the arm at its neutral pose.
    Observation (21): ee position, ee velocity, object position, object orientation
    (PyBullet's euler angles), object linear velocity, object angular velocity (world
    axes), desired goal. Achieved goal = object position; success and reward at 0.05 m
    (GoalEnv's). Control "ee" (or "joints") as PandaReach's: 3-D action x 0.05 m, the
    ee's position the hand's (where the table or the cube stopped it).
    Episodes are 50 steps (panda-gym's TimeLimit) and never end early.
    """

    obj_low = (-0.15, -0.15)
    obj_high = (0.15, 0.15)
    goal_low = (-0.15, -0.15, 0.02)
    goal_high = (0.15, 0.15, 0.02)
    object_size = 0.04
    model_path = MODEL_PATH  # the task's scene; a subclass names its own
    table_type = Table  # the scene's table part; a subclass names its own
    reference_task = "PandaPush-v3"
    achieved_part = "object_position"
    frame_skip = 8  # MuJoCo steps of the model's 5 ms an env step (n_substeps: the arm's 2 ms)

    def __init__(self, control: str = "ee"):
        # PandaReach builds the closed-form arm (and its IK chain) from panda.xml.
        super().__init__(control)
        self.mj_model = mujoco.MjModel.from_xml_path(str(self.model_path))
        self.model = mjx.put_model(self.mj_model)
        m = self.mj_model
        self._object_qpos = int(m.jnt_qposadr[m.joint("object").id])
        self._object_dof = int(m.jnt_dofadr[m.joint("object").id])
        self.table = self.table_type(m)
        hand = m.body("ee").id
        assert list(m.jnt_qposadr[:3]) == [0, 1, 2] and m.nuserdata == 2 * N_ARM
        # The hand's slides are decoupled (no rotation) and each sees the hand's whole
        # mass plus its armature: the force that brings it from (x, v) onto x* in one
        # step h is this mass x ((x* - x) / h - v) / h, plus its weight.
        self._hand_mass = float(m.body_subtreemass[hand] + m.dof_armature[0])
        self._hand_weight = -float(m.body_subtreemass[hand]) * m.opt.gravity
        self._hand_force = jnp.asarray(m.actuator_ctrlrange[:3, 1], jnp.float32)
        arm_h, h = self.arm.timestep, float(m.opt.timestep)
        assert np.isclose(self.n_substeps * arm_h, self.frame_skip * h)
        # Each MJX step's end, linearly between the arm's 2 ms positions (n_substeps + 1).
        ends = (np.arange(self.frame_skip) + 1) * h / arm_h
        grid = np.arange(self.n_substeps + 1)
        self._interpolation = np.maximum(0.0, 1.0 - np.abs(ends[:, None] - grid)).astype(np.float32)

    @property
    def backend(self) -> str:
        return "mjx"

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
        return self._at_rest(*self.start_state(qpos, object_pos), goal)

    def start_state(self, arm_qpos, object_pos=None):
        """The model's qpos and userdata at rest: the hand at the arm's grasp site at
        joint angles `arm_qpos` (7), the cube upright at `object_pos`."""
        if object_pos is None:
            object_pos = jnp.array([0.0, 0.0, self.object_size / 2])
        upright = jnp.array([1.0, 0.0, 0.0, 0.0])
        hand = self._site_pose(arm_qpos)[0]
        qpos = jnp.concatenate([hand, object_pos, upright]).astype(arm_qpos.dtype)
        return qpos, jnp.concatenate([arm_qpos, jnp.zeros_like(arm_qpos)])

    def _at_rest(self, qpos: jax.Array, userdata: jax.Array, goal: jax.Array) -> State:
        data = mjx.make_data(self.model).replace(
            qpos=qpos,
            qvel=jnp.zeros(self.mj_model.nv, qpos.dtype),
            userdata=userdata.astype(qpos.dtype),
            mocap_pos=self._mocap_positions(qpos, goal),
        )
        data = mjx.forward(self.model, data)
        obs = self._observation(data)
        zero = jnp.zeros((), jnp.float32)
        return State(data, obs, self.task_reward(self.achieved_goal(obs), goal), zero, {})

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        userdata, targets = self._plan(data.qpos, data.qvel, data.userdata, action)

        def substep(j, d):
            return mjx.step(self.model, self._inputs(d, jax.tree.map(lambda x: x[j], targets)))

        data = jax.lax.fori_loop(0, self.frame_skip, substep, data.replace(userdata=userdata))
        obs = self._observation(data)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _plan(self, qpos, qvel, userdata, action):
        """The arm's env step in closed form: its new state (userdata) and the hand's
        target at each MJX step's end `[frame_skip, 3]` (a subclass adds its own)."""
        arm_q, arm_v = userdata[:N_ARM], userdata[N_ARM:]
        # panda-gym moves from the ee position of 2 ms before: the hand's, where the
        # table or the cube may have stopped it.
        start = qpos[HAND] - self.arm.timestep * qvel[HAND]
        arm_action = action[: 3 if self.control == "ee" else N_ARM]
        target = self._joint_targets(arm_q, arm_v, arm_action, start)
        return self._arm_motion(arm_q, arm_v, target)

    def _arm_motion(self, arm_q, arm_v, target):
        """The arm's n_substeps 2 ms steps toward joint targets: its new userdata, and
        its grasp site at each MJX step's end, kept above the table (the hand's targets)."""

        def substep(qv, _):
            q, v, _ = self._arm_substep(*qv, target)
            return (q, v), q

        (q, v), path = jax.lax.scan(substep, (arm_q, arm_v), None, self.n_substeps)
        sites = jax.vmap(lambda x: self._site_pose(x)[0])(jnp.concatenate([arm_q[None], path]))
        hand = jnp.matmul(self._interpolation, sites, precision=jax.lax.Precision.HIGHEST)
        hand = hand.at[:, 2].max(FINGERTIPS)
        return jnp.concatenate([q, v]), hand

    def _mocap_positions(self, qpos: jax.Array, goal: jax.Array) -> jax.Array:
        """The mocap bodies' positions at rest (the table's: `Table.mocap_positions`)."""
        return self.table.mocap_positions(qpos, goal)

    def _inputs(self, data: mjx.Data, target) -> mjx.Data:
        """One MJX step's inputs toward its target: the table's (`Table.inputs`), then the
        motors' forces."""
        data = self.table.inputs(data)
        return data.replace(ctrl=self._motor_forces(data.qpos, data.qvel, target))

    def _motor_forces(self, qpos: jax.Array, qvel: jax.Array, target) -> jax.Array:
        """The motors' forces (ctrl) toward this MJX step's target: the hand's."""
        return self._hand_forces(qpos, qvel, target)

    def _hand_forces(self, qpos, qvel, target) -> jax.Array:
        """The hand's motor forces (3) that bring it onto `target` at this step's end."""
        h = self.mj_model.opt.timestep
        force = self._hand_mass * ((target - qpos[HAND]) / h - qvel[HAND]) / h
        force = force + self._hand_weight.astype(qpos.dtype)
        return jnp.clip(force, -self._hand_force, self._hand_force)

    def _observation(self, data: mjx.Data) -> jax.Array:
        return self._observation_of(data.qpos, data.qvel, data.mocap_pos[0])

    def _observation_of(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array) -> jax.Array:
        """The 21 observation entries from a state's qpos (10), qvel (9) and goal."""
        return jnp.concatenate([qpos[HAND], qvel[HAND], *self._object_parts(qpos, qvel), goal])

    def _object_parts(self, qpos: jax.Array, qvel: jax.Array) -> tuple[jax.Array, ...]:
        """The object's position, euler angles, linear and angular velocity (world)."""
        start, dof = self._object_qpos, self._object_dof
        pos, quat = qpos[start : start + 3], qpos[start + 3 : start + 7]
        # MuJoCo's free joint: linear velocity in world axes, angular in the body's.
        vel, spin = qvel[dof : dof + 3], qvel[dof + 3 : dof + 6]
        return pos, euler_from_quaternion(quat), vel, _rotate(quat, spin)

    def ee_position(self, state: State) -> jax.Array:
        return state.pipeline_state.qpos[..., HAND]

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

    def observation_layout(self, steps: int, threshold: float) -> dict:
        layout = super().observation_layout(steps, threshold)
        return {**layout, "substeps": self.frame_skip}
