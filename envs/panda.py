"""PandaReach in MJX: panda-gym's PandaReach-v3 task on our own Panda MJCF."""

from __future__ import annotations

import copy
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.arm import ArmDynamics, ldl, ldl_solve
from envs.base import CONTROLS, GoalEnv, layout_slices

MODEL_PATH = Path(__file__).parent / "assets" / "panda.xml"
NEUTRAL = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79)
# The first parts of every Panda task's observation: (name, width, meaning).
EE_PARTS = (
    ("ee_position", 3, "the end effector (grasp point) in world m"),
    ("ee_velocity", 3, "end-effector linear velocity in m/s"),
)
# Hand pointing down, as panda-gym's IK target: grasp-frame x -> +x, y -> -y, z -> -z.
DOWN = np.diag([1.0, -1.0, -1.0]).astype(np.float32)
# Full float32 products: on GPU, default-precision f32 matmuls may run as TF32 (10-bit
# mantissa), which would cost the FK its sub-millimetre accuracy.
HIGHEST = jax.lax.Precision.HIGHEST


def arm_alone(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of `model` with contacts disabled: the arm's chain, as ArmDynamics reads it."""
    arm = copy.copy(model)
    arm.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return arm


def _rotz(angle: jax.Array) -> jax.Array:
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack(
        [jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])]
    )


class PandaReach(GoalEnv):
    """Franka Panda whose grasp target must reach a goal in a 0.3 m box above the table.

    Observation (9): ee position, ee linear velocity, desired goal; achieved goal =
    ee position. One env step = 20 MuJoCo steps of 2 ms. Control as panda-gym's: an
    action sets joint targets once per env step, and in each 2 ms step torque motors
    (panda-gym's force limits) drive the joints toward them as PyBullet's
    position-control motors do (`ArmDynamics.motor_torques`).
    control "ee": the target is the ee position + 0.05 m x action (z >= 0), the
    position as PyBullet last computed it, 2 ms behind the joints (panda-gym's);
    the joint targets are PyBullet's inverse kinematics for it (hand pointing down,
    `_inverse_kinematics`), from the current angles, clipped to the joint ranges.
    control "joints": joint targets = current angles + 0.05 rad x action.
    Episodes are 50 steps and never end early.
    """

    goal_size = 3
    default_threshold = 0.05
    n_substeps = 20
    ee_step = 0.05  # m per unit action
    joint_step = 0.05  # rad per unit action
    goal_low = (-0.15, -0.15, 0.0)
    goal_high = (0.15, 0.15, 0.3)
    reference_task = "PandaReach-v3"  # panda-gym's task with this observation and action
    achieved_part = "ee_position"  # the part of the observation that is the achieved goal
    # PyBullet's calculateInverseKinematics as panda-gym calls it: 20 damped
    # least-squares iterations, J^T (J J^T + 0.5 I)^-1 on the residual (position, m;
    # orientation, rad; equal weights). Over 200 of panda-gym's states, 20 such
    # iterations from the same angles give its joint targets to 1.4e-7 rad.
    ik_iterations = 20
    ik_damping = 0.5  # lambda^2 of the damped least squares
    ik_rot_weight = 1.0  # weight of the orientation residual (rad) against position (m)
    # PyBullet's POSITION_CONTROL defaults (positionGain 0.1, velocityGain 1), and the
    # projected Gauss-Seidel sweeps that give its motor torques (ArmDynamics.motor_torques).
    position_gain = 0.1
    motor_sweeps = 5

    def __init__(self, control: str = "ee"):
        if control not in CONTROLS:
            raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
        self.control = control
        self.mj_model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.model = mjx.put_model(self.mj_model)
        # The motors see the arm alone: its dynamics without the fingers' contact with
        # the table, which acts through MJX's contact solver.
        self.arm = ArmDynamics.from_model(arm_alone(self.mj_model))
        self._low = jnp.asarray(self.mj_model.jnt_range[:, 0], jnp.float32)
        self._high = jnp.asarray(self.mj_model.jnt_range[:, 1], jnp.float32)
        self._neutral = jnp.asarray(NEUTRAL, jnp.float32)
        self._chain = self._read_chain(self.mj_model, self.mj_model.site("grasp").id)
        self._fingers = self._read_fingers(self.mj_model)

    @staticmethod
    def _read_fingers(m: mujoco.MjModel):
        """The fingers' collision box in the grasp site's frame: centre, rotation, half sizes
        (both on the hand body)."""
        geom, site = m.geom("fingers_collision"), m.site("grasp")
        assert geom.bodyid == site.bodyid
        site_rot, geom_rot = np.zeros(9), np.zeros(9)
        mujoco.mju_quat2Mat(site_rot, site.quat)
        mujoco.mju_quat2Mat(geom_rot, geom.quat)
        site_rot = site_rot.reshape(3, 3)
        centre = site_rot.T @ (geom.pos - site.pos)
        return centre, site_rot.T @ geom_rot.reshape(3, 3), geom.size.copy()

    @staticmethod
    def _read_chain(m: mujoco.MjModel, site: int):
        """Fixed transforms from the world to `site`, and the qpos index after each.

        The arm is a serial chain of hinges at body origins about local z, so a few
        3x3 products give the site pose: a much smaller graph than mjx.kinematics
        (which computes every body, geom and site), so IK compiles and runs faster.
        """
        bodies, body = [], m.site_bodyid[site]
        while body != 0:
            bodies.append(body)
            body = m.body_parentid[body]
        links = []
        for body in reversed(bodies):
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, m.body_quat[body])
            joint = None
            if m.body_jntnum[body]:
                joint = m.body_jntadr[body]
                assert m.body_jntnum[body] == 1 and m.jnt_type[joint] == mujoco.mjtJoint.mjJNT_HINGE
                assert np.allclose(m.jnt_axis[joint], (0, 0, 1)) and np.allclose(
                    m.jnt_pos[joint], 0
                )
                joint = int(m.jnt_qposadr[joint])
            links.append((m.body_pos[body].copy(), rot.reshape(3, 3), joint))
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.site_quat[site])
        # float64 numpy constants: jax computes in float32 unless x64 is on.
        return links, (m.site_pos[site].copy(), rot.reshape(3, 3))

    @property
    def observation_size(self) -> int:
        return 9

    @property
    def action_size(self) -> int:
        return 3 if self.control == "ee" else 7

    def reset(self, rng: jax.Array) -> State:
        low, high = jnp.asarray(self.goal_low), jnp.asarray(self.goal_high)
        goal = jax.random.uniform(rng, (3,), minval=low, maxval=high)
        return self.reset_to(self._neutral, goal)

    def reset_to(self, qpos: jax.Array, goal: jax.Array) -> State:
        """The state at rest at joint angles `qpos`, with this goal (ctrl, the motors'
        torques of the last 2 ms step, is zero: none has run yet)."""
        return self._at_rest(qpos, goal)

    def _at_rest(self, qpos: jax.Array, goal: jax.Array) -> State:
        """The state at rest at the model's generalised positions `qpos`, no torque yet,
        with this goal (tasks with more bodies than the arm pass all of theirs)."""
        # The goal is the mocap target's position: it lives in the MJX state, as
        # Reacher's target does, and shows in renders.
        data = mjx.make_data(self.model).replace(
            qpos=qpos,
            qvel=jnp.zeros(self.mj_model.nv, qpos.dtype),
            ctrl=jnp.zeros(self.mj_model.nu, qpos.dtype),
            mocap_pos=goal[None].astype(qpos.dtype),  # the goal's marker
        )
        data = mjx.forward(self.model, data)
        obs = self._observation(data)
        zero = jnp.zeros((), jnp.float32)
        return State(data, obs, self.task_reward(self.achieved_goal(obs), goal), zero, {})

    def step(self, state: State, action: jax.Array) -> State:
        data = state.pipeline_state
        target = self._joint_targets(data.qpos, data.qvel, action)

        def substep(_, d):
            return mjx.step(self.model, d.replace(ctrl=self._motor_torques(d.qpos, d.qvel, target)))

        # A loop, not 20 unrolled steps: same run time, far shorter compile on CPU.
        data = jax.lax.fori_loop(0, self.n_substeps, substep, data)
        obs = self._observation(data)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=data, obs=obs, reward=reward)

    def _joint_targets(
        self, qpos: jax.Array, qvel: jax.Array, action: jax.Array, start: jax.Array | None = None
    ) -> jax.Array:
        """The joint targets that `action` asks for from joint angles `qpos`, speeds `qvel`;
        `start`: the ee position the action moves from, if not the arm's own."""
        action = jnp.clip(action, -1.0, 1.0)
        if self.control == "ee":
            # panda-gym adds the action to the ee position that PyBullet computed at the
            # start of its last 2 ms step, before it moved the joints: there the joints
            # were at qpos - h qvel (semi-implicit Euler's last position update).
            if start is None:
                start = self._site_pose(qpos - self.mj_model.opt.timestep * qvel)[0]
            target = start + self.ee_step * action
            joints = self._inverse_kinematics(target.at[2].max(0.0), qpos)
        else:
            joints = qpos + self.joint_step * action
        return jnp.clip(joints, self._low, self._high)

    def _motor_torques(self, qpos, qvel, target, dynamics=None) -> jax.Array:
        """The motors' torques (ctrl) for one 2 ms step toward the joint targets."""
        return self.arm.motor_torques(
            qpos, qvel, target, self.position_gain, self.motor_sweeps, dynamics
        )

    def _site_pose(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Grasp-site world position (3) and rotation matrix (3, 3) at joint angles `qpos`."""
        links, (site_pos, site_rot) = self._chain
        pos, rot = jnp.zeros(3, qpos.dtype), jnp.eye(3, dtype=qpos.dtype)
        for body_pos, body_rot, joint in links:
            pos = pos + jnp.matmul(rot, body_pos, precision=HIGHEST)
            rot = jnp.matmul(rot, body_rot, precision=HIGHEST)
            if joint is not None:
                rot = jnp.matmul(rot, _rotz(qpos[joint]), precision=HIGHEST)
        site = jnp.matmul(rot, site_pos, precision=HIGHEST)
        return pos + site, jnp.matmul(rot, site_rot, precision=HIGHEST)

    def _inverse_kinematics(self, target: jax.Array, qpos: jax.Array) -> jax.Array:
        """Joint angles toward the grasp site at `target` with the hand pointing down,
        as PyBullet's damped least squares leaves them after `ik_iterations`.

        PyBullet re-linearises at every iteration; this linearises once, at `qpos`.
        There iteration k leaves the residual (lambda^2 B)^k r, B = (J J^T + lambda^2
        I)^-1, so the iterations add up to J^T sum_k lambda^2k B^(k+1) r: one Jacobian
        and one factorisation, then a solve per iteration. Over panda-gym's states the
        ee positions of the two agree to 0.5 mm (median; 2.2 mm at most). Near the edge
        of reach the damping bounds the step (the joint change of the directions that
        J barely moves vanishes with their singular value), so the arm slows there.
        """

        def residual(q):
            pos, rot = self._site_pose(q)
            # 0.5 sum_i r_i x d_i over the frame axes: the rotation vector (sin-scaled)
            # that turns the hand onto DOWN, in world axes.
            rot_err = 0.5 * jnp.sum(jnp.cross(rot.T, DOWN.T), axis=0)
            r = jnp.concatenate([pos - target, self.ik_rot_weight * rot_err])
            return r, r

        jac, r = jax.jacfwd(residual, has_aux=True)(qpos)  # (6, 7), (6,)
        lhs = jnp.matmul(jac, jac.T, precision=HIGHEST) + self.ik_damping * jnp.eye(6)
        factors = ldl([[lhs[i, j] for j in range(6)] for i in range(6)])
        step = ldl_solve(*factors, [r[i] for i in range(6)])
        total = step
        for _ in range(self.ik_iterations - 1):
            step = ldl_solve(*factors, [self.ik_damping * x for x in step])
            total = [a + b for a, b in zip(total, step, strict=True)]
        return qpos - jnp.matmul(jac.T, jnp.stack(total), precision=HIGHEST)

    def _observation(self, data: mjx.Data) -> jax.Array:
        # From the new qpos: after mjx.step, data.site_xpos is one substep old.
        return self._observation_of(data.qpos, data.qvel, data.mocap_pos[0])

    def _observation_of(self, qpos: jax.Array, qvel: jax.Array, goal: jax.Array) -> jax.Array:
        """ee position and velocity, goal: whatever computed the state (MJX or not)."""
        # The jvp along qvel gives the site's linear velocity.
        pos, vel = jax.jvp(lambda q: self._site_pose(q)[0], (qpos,), (qvel,))
        return jnp.concatenate([pos, vel, goal])

    def table_clearance(self, joint_angles: jax.Array) -> jax.Array:
        """Height (m) of the fingers' collision box's lowest corner above the table top
        (z = 0), `[...]` for joint angles `[..., 7]`: where it is negative the MJX env's
        fingers touch the table; the closed form's pass through it."""
        centre, rot, size = self._fingers

        def lowest(q):
            pos, site_rot = self._site_pose(q)
            box_rot = jnp.matmul(site_rot, rot, precision=HIGHEST)
            z = pos[2] + jnp.dot(site_rot[2], centre, precision=HIGHEST)
            return z - jnp.sum(jnp.abs(box_rot[2]) * size)

        q = jnp.asarray(joint_angles)
        return jax.vmap(lowest)(q.reshape(-1, 7)).reshape(q.shape[:-1])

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

    def observation_parts(self) -> tuple[tuple[str, int, str], ...]:
        """The observation's parts in order, (name, width, meaning); the goal comes last."""
        return (*EE_PARTS, ("desired_goal", 3, "the goal in world m"))

    def observation_layout(self, steps: int, threshold: float) -> dict:
        parts = self.observation_parts()
        observed = ", ".join(name for name, _, _ in parts[:-1]).replace("_", " ")
        return {
            "observation": layout_slices(parts),
            "desired_goal": ["desired_goal"],
            "achieved_goal": [self.achieved_part],
            "frame": "world, m: the arm's base at (-0.6, 0, 0), the table's top at z = 0",
            "action": {"low": -1.0, "high": 1.0, **self.action_layout(), "control": self.control},
            "episode_steps": steps,
            "substeps": self.n_substeps,
            "timestep": float(self.mj_model.opt.timestep),
            "reference": f"panda-gym {self.reference_task}: concatenate obs['observation'] "
            f"({observed}) and obs['desired_goal']",
            "success": f"|achieved - desired| < {threshold} after the last step",
        }

    def action_layout(self) -> dict:
        """What an action does under this control: its size, meaning and scale."""
        if self.control == "ee":
            return {
                "size": 3,
                "meaning": f"end-effector displacement: target = ee position + {self.ee_step} "
                "m x action (target z clipped to >= 0), reached by inverse kinematics with the "
                "hand pointing down and position-control motors",
                "scale": self.ee_step,
            }
        return {
            "size": 7,
            "meaning": f"joint target change: target angles = current + {self.joint_step} "
            "rad x action, driven by position-control motors",
            "scale": self.joint_step,
        }
