"""PandaPickAndPlace in MJX: panda-gym 3's PandaPickAndPlace-v3 on our Panda MJCF.

PandaPush's task (envs/panda_push.py) with the gripper free: two prismatic fingers, a
4-D action (the last entry opens or closes them) and goals up to 0.2 m above the
table. The arm and the hand are PandaPush's (the arm in closed form, the hand in MJX
on its grasp site); the fingers get motors like PyBullet's position control
(`_finger_forces`).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import State

from envs.panda import EE_PARTS
from envs.panda_push import HAND, OBJECT_GOAL_PART, OBJECT_PARTS, PandaPush

MODEL_PATH = Path(__file__).parent / "assets" / "panda_pick_and_place.xml"
FINGERS = slice(3, 5)  # the fingers' qpos and qvel follow the hand's
# A held cube's start (`reset_grasped`): each finger this far from the hand's centre,
# 2 mm into the 4 cm cube, so that the fingers' motors hold it from the first step.
HELD_FINGER = 0.018
GRASP_IK_ROUNDS = 12  # IK linearisations that bring the arm's grasp site onto the cube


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

    def __init__(self, control: str = "ee"):
        super().__init__(control)
        m = self.mj_model
        fingers = [m.joint(name).id for name in ("finger1", "finger2")]
        assert list(m.jnt_qposadr[fingers]) == list(range(FINGERS.start, FINGERS.stop))
        self._finger_low = jnp.asarray(m.jnt_range[fingers, 0], jnp.float32)
        self._finger_high = jnp.asarray(m.jnt_range[fingers, 1], jnp.float32)
        # A finger's own mass: its diagonal of the mass matrix (a slide's, no armature).
        self._finger_mass = jnp.asarray(m.body_mass[m.jnt_bodyid[fingers]], jnp.float32)
        data = mujoco.MjData(m)
        mujoco.mj_kinematics(m, data)
        # each finger's axis, world y component: -1 and +1 with the hand pointing down
        self._finger_axis = jnp.asarray(data.xaxis[fingers, 1], jnp.float32)

    @property
    def observation_size(self) -> int:
        return 22

    @property
    def action_size(self) -> int:
        return super().action_size + 1

    def reset(self, rng: jax.Array) -> State:
        goal, object_pos = self.sample_task(rng)
        return self.reset_to(self._neutral, goal, object_pos)

    def reset_grasped(self, rng: jax.Array) -> State:
        """`reset(rng)`'s goal and cube, the cube lifted to a height drawn like the goal's
        and held between the closed fingers at the grasp site: the HER paper's start for
        pick-and-place exploration (`TrainConfig.grasp_start`), not panda-gym's reset."""
        goal, object_pos = self.sample_task(rng)
        low, high = self.goal_low[2], self.goal_high[2]
        height = jax.random.uniform(jax.random.fold_in(rng, 1), minval=low, maxval=high)
        object_pos = object_pos.at[2].set(height)

        def closer(_, q):  # IK from the neutral pose, relinearised each round
            return jnp.clip(self._inverse_kinematics(object_pos, q), self._low, self._high)

        arm_q = jax.lax.fori_loop(0, GRASP_IK_ROUNDS, closer, self._neutral)
        # the cube at the grasp site the arm reached (within a millimetre of the target)
        object_pos = self._site_pose(arm_q)[0]
        return self.reset_to(arm_q, goal, object_pos, jnp.full(2, HELD_FINGER))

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

    def reset_to(self, qpos, goal, object_pos=None, fingers=None) -> State:
        """PandaPush's, the fingers at `fingers` (2, default closed)."""
        return self._at_rest(*self.start_state(qpos, object_pos, fingers), goal)

    def start_state(self, arm_qpos, object_pos=None, fingers=None):
        """PandaPush's, the fingers at `fingers` (2, default closed)."""
        qpos, userdata = super().start_state(arm_qpos, object_pos)
        fingers = jnp.zeros(2, qpos.dtype) if fingers is None else fingers.astype(qpos.dtype)
        return jnp.concatenate([qpos[HAND], fingers, qpos[HAND.stop :]]), userdata

    def _plan(self, qpos, qvel, userdata, action):
        """PandaPush's, and the fingers' targets (each MJX step the same)."""
        action = jnp.clip(action, -1.0, 1.0)
        userdata, hand = super()._plan(qpos, qvel, userdata, action)
        fingers = self._finger_targets(qpos[FINGERS], action[-1])
        return userdata, (hand, jnp.broadcast_to(fingers, (len(hand), 2)))

    def _motor_forces(self, qpos, qvel, target):
        """The hand's motor forces and the fingers' (ctrl, 5)."""
        hand, fingers = target
        hand = self._hand_forces(qpos, qvel, hand)
        fingers = self._finger_forces(qpos[FINGERS], qvel[FINGERS], fingers)
        # The fingers slide along world -y and +y on the hand: as its motors accelerate
        # it along y, each finger needs its mass times that to keep its place on it
        # (else a finger at the end of its range slides past, with no limit to stop it).
        carry = self._finger_mass * (hand[1] - self._hand_weight[1]) / self._hand_mass
        return jnp.concatenate([hand, fingers + carry * self._finger_axis])

    def _finger_targets(self, fingers: jax.Array, action: jax.Array) -> jax.Array:
        """Each finger's target (2): half of the current width + 0.2 m x action
        (panda.py set_action; not clipped, as there: the range stops the fingers)."""
        width = fingers[0] + fingers[1]
        return jnp.full(2, 0.5 * (width + self.finger_step * action), fingers.dtype)

    def _finger_forces(self, fingers, speeds, target) -> jax.Array:
        """The fingers' motor forces (ctrl, 2) for one MJX step toward their targets.

        PyBullet's position-control motor of each finger on its own: the velocity
        constraint `position_gain (target - q) / h` of its 2 ms step h (held over the
        MJX step H), its impulse at most 170 N x H,
        through the finger's own mass (PyBullet solves all 9 motors with the contacts
        in one problem; here the hand's motion is added by `_motor_forces`, and gravity along
        the finger's axis is left out). The range 0-0.04 m acts as Bullet's
        joint limit would on a free finger: the wanted speed stops at the range's end,
        so a finger pressed closed or open rests there, with no limit constraint.
        """
        h = self.mj_model.opt.timestep
        wanted = self.position_gain * (target - fingers) / self.arm.timestep
        low, high = self._finger_low - fingers, self._finger_high - fingers
        wanted = jnp.clip(wanted, low / h, high / h)
        force = self._finger_mass * (wanted - speeds) / h
        return jnp.clip(force, -self.finger_force, self.finger_force)

    def _observation_of(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array) -> jax.Array:
        """The 22 observation entries from a state's qpos (12), qvel (11) and goal."""
        width = qpos[FINGERS.start : FINGERS.start + 1] + qpos[FINGERS.stop - 1 : FINGERS.stop]
        parts = self._object_parts(qpos, qvel)
        return jnp.concatenate([qpos[HAND], qvel[HAND], width, *parts, goal])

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
