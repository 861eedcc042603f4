"""PandaPickAndPlace in MJX: panda-gym 3's PandaPickAndPlace-v3 on our Panda MJCF.

PandaPush's task (envs/panda_push.py) with the gripper free: two prismatic fingers, a
4-D action (the last entry opens or closes them) and goals up to 0.2 m above the
table. The arm and its control are PandaReach's (the motors' mass matrix the arm's
block of this model's, with the fingers where they are); the fingers get motors like
PyBullet's position control (`_finger_forces`).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
from brax.envs.base import State

from envs.panda import EE_PARTS, PandaReach
from envs.panda_push import (
    N_ARM,
    OBJECT_GOAL_PART,
    OBJECT_PARTS,
    PandaPush,
    _rotate,
    euler_from_quaternion,
)

MODEL_PATH = Path(__file__).parent / "assets" / "panda_pick_and_place.xml"
FINGERS = slice(N_ARM, N_ARM + 2)  # the fingers' qpos and qvel follow the arm's


class PandaPickAndPlace(PandaPush):
    """The Panda, gripper free, must carry a 4 cm cube to a goal on or above the table.

    panda-gym 3.0.7 (envs/tasks/pick_and_place.py, envs/panda_tasks.py
    PandaPickAndPlaceEnv, envs/robots/panda.py with block_gripper=False): the cube (1
    kg) starts at rest, upright, at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the goal at
    (0, 0, 0.02) + U([-0.15, 0.15]^2 x [0, 0.2]), its height set to 0 (on the table)
    with probability 0.3; the goal is drawn first. The arm at its neutral pose, the
    fingers closed (width 0).
    Observation (22): ee position, ee velocity, finger width, object position, object
    orientation (PyBullet's euler angles), object linear velocity, object angular
    velocity (world axes), desired goal. Achieved goal = object position; success and
    reward at 0.05 m (GoalEnv's).
    Action (4, or 8 with control "joints"): the arm's part as PandaReach's; the last
    entry sets the target finger width to the current width + 0.2 m x action, each
    finger driven toward half of it. Episodes are 50 steps and never end early.
    """

    goal_low = (-0.15, -0.15, 0.02)
    goal_high = (0.15, 0.15, 0.22)
    goal_on_table_probability = 0.3
    finger_step = 0.2  # m of target width per unit action
    finger_force = 170.0  # N: panda-gym's joint_forces for the fingers
    model_path = MODEL_PATH
    reference_task = "PandaPickAndPlace-v3"

    def __init__(self, reward_type: str = "sparse", threshold: float | None = None, control="ee"):
        # PandaReach's arm control, as in PandaPush: the motors see the arm alone, its
        # block of MJX's mass matrix and bias forces (the fingers where they are).
        super().__init__(reward_type, threshold, control)
        m = self.mj_model
        self._object_dof = m.jnt_dofadr[m.joint("object").id]
        fingers = [m.joint(name).id for name in ("finger1", "finger2")]
        assert list(m.jnt_qposadr[fingers]) == list(range(N_ARM, N_ARM + 2))
        self._finger_low = jnp.asarray(m.jnt_range[fingers, 0], jnp.float32)
        self._finger_high = jnp.asarray(m.jnt_range[fingers, 1], jnp.float32)
        # A finger's own mass: its diagonal of the mass matrix (a slide's, no armature).
        self._finger_mass = jnp.asarray(m.body_mass[m.jnt_bodyid[fingers]], jnp.float32)

    @property
    def observation_size(self) -> int:
        return 22

    @property
    def action_size(self) -> int:
        return super().action_size + 1

    def reset(self, rng: jax.Array) -> State:
        goal, object_pos = self.sample_task(rng)
        return self.reset_to(self._neutral, goal, object_pos)

    def sample_task(self, rng: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The goal (3) and the cube's position (3) of a reset, as pick_and_place.py
        draws them: the goal first (three uniforms, then the table's coin), then the
        object."""
        goal_key, table_key, object_key = jax.random.split(rng, 3)
        low, high = jnp.asarray(self.goal_low), jnp.asarray(self.goal_high)
        goal = jax.random.uniform(goal_key, (3,), minval=low, maxval=high)
        on_table = jax.random.uniform(table_key) < self.goal_on_table_probability
        goal = goal.at[2].set(jnp.where(on_table, self.object_size / 2, goal[2]))
        xy = jax.random.uniform(
            object_key, (2,), minval=jnp.asarray(self.obj_low), maxval=jnp.asarray(self.obj_high)
        )
        return goal, jnp.append(xy, self.object_size / 2)

    def reset_to(
        self,
        qpos: jax.Array,
        goal: jax.Array,
        object_pos: jax.Array | None = None,
        fingers: jax.Array | None = None,
    ) -> State:
        """The state at rest with the arm at joint angles `qpos` (7), the fingers at
        `fingers` (2, default closed), the cube upright at `object_pos` (default: the
        table's centre) and this goal."""
        if object_pos is None:
            object_pos = jnp.array([0.0, 0.0, self.object_size / 2])
        if fingers is None:
            fingers = jnp.zeros(2)
        upright = jnp.array([1.0, 0.0, 0.0, 0.0])
        full = jnp.concatenate([qpos, fingers, object_pos, upright]).astype(qpos.dtype)
        return self._at_rest(full, goal)

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        action = jnp.clip(action, -1.0, 1.0)
        arm_target = self._joint_targets(data.qpos[:N_ARM], data.qvel[:N_ARM], action[:-1])
        finger_target = self._finger_targets(data.qpos[FINGERS], action[-1])

        def control(d):
            # the arm's motors from the arm's block of MJX's M and bias: the fingers at
            # their width, welded for this step (PandaPush._arm_torques)
            qpos, qvel, dynamics = self._arm_state(d)
            arm = self._motor_torques(qpos, qvel, arm_target, dynamics)
            fingers = self._finger_forces(d.qpos[FINGERS], d.qvel[FINGERS], finger_target)
            return d.replace(ctrl=jnp.concatenate([arm, fingers]))

        def substep(_, d):
            return self._physics_step(d, control)

        data = jax.lax.fori_loop(0, self.n_substeps, substep, data)
        obs = self._observation(data)
        reward = self.reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _finger_targets(self, fingers: jax.Array, action: jax.Array) -> jax.Array:
        """Each finger's target (2): half of the current width + 0.2 m x action
        (panda.py set_action; not clipped, as there: the range stops the fingers)."""
        width = fingers[0] + fingers[1]
        return jnp.full(2, 0.5 * (width + self.finger_step * action), fingers.dtype)

    def _finger_forces(self, fingers, speeds, target) -> jax.Array:
        """The fingers' motor forces (ctrl, 2) for one 2 ms step toward their targets.

        PyBullet's position-control motor of each finger on its own: the velocity
        constraint `position_gain (target - q) / h`, its impulse at most 170 N x h,
        through the finger's own mass (PyBullet solves all 9 motors with the contacts
        in one problem; here the hand is taken as fixed and gravity along the finger's
        axis is left out, both small beside 170 N). The range 0-0.04 m acts as Bullet's
        joint limit would on a free finger: the wanted speed stops at the range's end,
        so a finger pressed closed or open rests there, with no limit constraint.
        """
        h = self.mj_model.opt.timestep
        wanted = self.position_gain * (target - fingers) / h
        low, high = self._finger_low - fingers, self._finger_high - fingers
        wanted = jnp.clip(wanted, low / h, high / h)
        force = self._finger_mass * (wanted - speeds) / h
        return jnp.clip(force, -self.finger_force, self.finger_force)

    def _observation_of(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array) -> jax.Array:
        """The 22 observation entries from a state's qpos (16), qvel (15) and goal."""
        arm = PandaReach._observation_of(self, qpos[:N_ARM], qvel[:N_ARM], goal)[:6]
        width = qpos[N_ARM : N_ARM + 1] + qpos[N_ARM + 1 : N_ARM + 2]
        start, dof = self._object_qpos, self._object_dof
        pos, quat = qpos[start : start + 3], qpos[start + 3 : start + 7]
        # MuJoCo's free joint: linear velocity in world axes, angular in the body's.
        vel, spin = qvel[dof : dof + 3], qvel[dof + 3 : dof + 6]
        rotation = euler_from_quaternion(quat)
        return jnp.concatenate([arm, width, pos, rotation, vel, _rotate(quat, spin), goal])

    def finger_width(self, obs: jax.Array) -> jax.Array:
        return obs[..., 6]

    def object_position(self, obs: jax.Array) -> jax.Array:
        return obs[..., 7:10]

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 7:10]

    def desired_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 19:22]

    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.concatenate([obs[..., :19], goal], axis=-1)

    def observation_parts(self) -> tuple[tuple[str, int, str], ...]:
        finger = ("finger_width", 1, "the distance between the fingers in m")
        return (*EE_PARTS, finger, *OBJECT_PARTS, OBJECT_GOAL_PART)

    def action_layout(self) -> dict:
        """The arm's action and, last, the fingers' entry."""
        arm = super().action_layout()
        return {
            **arm,
            "size": arm["size"] + 1,
            "meaning": arm["meaning"] + "; the last entry: target finger width = current "
            f"width + {self.finger_step} m x action",
            "finger_step": self.finger_step,
        }
