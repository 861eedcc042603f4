"""PandaReach in MJX: panda-gym's PandaReach with the grasp target as end effector."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.base import GoalEnv

MODEL_PATH = Path(__file__).parent / "assets" / "panda.xml"
CONTROLS = ("ee", "joints")
NEUTRAL = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79)
# Hand pointing down: grasp-frame axes x -> +x, y -> -y, z -> -z (panda-gym's IK target).
DOWN = np.diag([1.0, -1.0, -1.0])


class PandaReach(GoalEnv):
    """Franka Panda whose grasp target must reach a goal in a 0.3 m box above the table.

    Observation (9): ee position, ee linear velocity, desired goal. Achieved goal =
    ee position. One env step is 20 MuJoCo steps of 2 ms under position servos.
    control "ee": action (3) x 0.05 m moves the ee target; damped least-squares IK
    (hand pointing down) turns it into joint targets. control "joints": action (7)
    x 0.05 rad moves the joint targets from the current angles.
    """

    goal_size = 3
    episode_length = 50
    default_threshold = 0.05
    n_substeps = 20
    ee_step = 0.05  # m per unit action
    joint_step = 0.05  # rad per unit action
    goal_low = (-0.15, -0.15, 0.0)
    goal_high = (0.15, 0.15, 0.3)
    ik_iterations = 3
    ik_damping = 1e-2  # lambda of the damped least squares, in residual units (m, rad)
    ik_rot_weight = 0.5
    unroll = False  # orientation residual (rad) weighed against position (m)

    def __init__(self, reward_type: str = "sparse", threshold: float | None = None, control="ee"):
        super().__init__(reward_type, threshold)
        if control not in CONTROLS:
            raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
        self.control = control
        self.mj_model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.model)
        self._site = self.mj_model.site("grasp").id
        self._low = jnp.asarray(self.mj_model.jnt_range[:, 0], jnp.float32)
        self._high = jnp.asarray(self.mj_model.jnt_range[:, 1], jnp.float32)
        self._neutral = jnp.asarray(NEUTRAL, jnp.float32)

    @property
    def observation_size(self) -> int:
        return 9

    @property
    def action_size(self) -> int:
        return 3 if self.control == "ee" else 7

    def reset(self, rng: jax.Array) -> State:
        goal = jax.random.uniform(
            rng, (3,), minval=jnp.asarray(self.goal_low), maxval=jnp.asarray(self.goal_high)
        )
        return self.reset_to(self._neutral, goal)

    def reset_to(self, qpos: jax.Array, goal: jax.Array) -> State:
        """The state at rest at joint angles `qpos` (servos holding them) with this goal."""
        data = self._data0.replace(
            qpos=qpos, qvel=jnp.zeros_like(qpos), ctrl=qpos, mocap_pos=goal[None]
        )
        data = mjx.forward(self.model, data)
        obs = self._observation(data)
        zero = jnp.zeros((), jnp.float32)
        return State(data, obs, self.reward(self.achieved_goal(obs), goal), zero, {})

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        action = jnp.clip(action, -1.0, 1.0)
        if self.control == "ee":
            target = self._site_pose(data.qpos)[0] + self.ee_step * action
            ctrl = self._inverse_kinematics(target.at[2].max(0.0), data.qpos)
        else:
            ctrl = data.qpos + self.joint_step * action
        data = data.replace(ctrl=jnp.clip(ctrl, self._low, self._high))
        if self.unroll:
            for _ in range(self.n_substeps):
                data = mjx.step(self.model, data)
        else:
            data = jax.lax.fori_loop(0, self.n_substeps, lambda _, d: mjx.step(self.model, d), data)
        obs = self._observation(data)
        reward = self.reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _site_pose(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Grasp-site world position (3) and rotation matrix (3, 3) at joint angles `qpos`."""
        data = mjx.kinematics(self.model, self._data0.replace(qpos=qpos))
        return data.site_xpos[self._site], data.site_xmat[self._site]

    def _inverse_kinematics(self, target: jax.Array, qpos: jax.Array) -> jax.Array:
        """Joint angles putting the grasp site at `target` with the hand pointing down.

        Gauss-Newton with damped least squares from the current angles, a fixed number
        of iterations (no while loop). Seven joints for six residuals: the minimum-norm
        step keeps the redundant elbow motion small.
        """

        def residual(q):
            pos, rot = self._site_pose(q)
            # 0.5 sum_i R_i x D_i: rotation vector (sin-scaled) taking R onto DOWN, in world axes.
            rot_err = 0.5 * jnp.sum(jnp.cross(rot.T, DOWN.T), axis=0)
            return jnp.concatenate([pos - target, self.ik_rot_weight * rot_err])

        def update(_, q):
            r = residual(q)
            jac = jax.jacfwd(residual)(q)  # (6, 7)
            lhs = jac @ jac.T + self.ik_damping**2 * jnp.eye(6)
            return jnp.clip(q - jac.T @ jnp.linalg.solve(lhs, r), self._low, self._high)

        if self.unroll:
            q = qpos
            for i in range(self.ik_iterations):
                q = update(i, q)
            return q
        return jax.lax.fori_loop(0, self.ik_iterations, update, qpos)

    def _observation(self, data: mjx.Data) -> jax.Array:
        # Fresh kinematics at the new qpos (after mjx.step, data.site_xpos lags one substep);
        # the jvp along qvel gives the site's linear velocity.
        pos, vel = jax.jvp(lambda q: self._site_pose(q)[0], (data.qpos,), (data.qvel,))
        return jnp.concatenate([pos, vel, data.mocap_pos[0]])

    def forward_kinematics(self, joint_angles: jax.Array) -> jax.Array:
        """Grasp-site world positions `[..., 3]` for joint angles `[..., 7]`."""
        q = jnp.asarray(joint_angles)
        flat = jax.vmap(lambda x: self._site_pose(x)[0])(q.reshape(-1, 7))
        return flat.reshape(q.shape[:-1] + (3,))

    def ee_position(self, state: State) -> jax.Array:
        """Grasp-site world position of `state` (batched states too)."""
        return self.forward_kinematics(state.pipeline_state.qpos)

    def achieved_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., :3]

    def desired_goal(self, obs: jax.Array) -> jax.Array:
        return obs[..., 6:9]

    def replace_goal(self, obs: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.concatenate([obs[..., :6], goal], axis=-1)
