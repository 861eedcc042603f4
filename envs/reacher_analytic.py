"""Reacher-v5 with MuJoCo's dynamics written out in closed form.

The same model, integrator and constraint as `envs.reacher` (MJX), computed as a
few dozen elementwise operations per step instead of MJX's general pipeline. On a
GPU the MJX step is bound by kernel launches (several thousand small kernels and
8 solver loops for 16 envs), while this one fuses into a handful: the difference
between milliseconds and microseconds per batched step for the report's 16 envs.
Every number comes from the MJCF that MuJoCo compiles; the tests check the
accelerations against MuJoCo's C library and the trajectories against Gymnasium.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from flax import struct

from envs.clamping import ctrl_bounds
from envs.reacher import Reacher

# MuJoCo's RK4 tableau: each stage's offset from the start, and the final weights.
_RK4_STAGE = (0.5, 0.5, 1.0)
_RK4_WEIGHT = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


@struct.dataclass
class ArmState:
    """The pipeline state: joint positions (arm angles, target xy), velocities, and
    the fingertip's xy where MuJoCo last computed it (see `ReacherAnalytic.step`)."""

    qpos: jax.Array
    qvel: jax.Array
    tip: jax.Array


@dataclasses.dataclass(frozen=True)
class ArmParameters:
    """What the two-link arm's equations need, read from the compiled MJCF.

    Link 0 is body0 about joint0; link 1 is body1 with the fingertip body it
    carries, about joint1. Inertias are about the joint axis (z).
    """

    inertia0: float  # link 0 about joint0
    inertia1: float  # link 1 about joint1
    mass1: float
    elbow: np.ndarray  # joint1's position in body0's frame (xy)
    com1: np.ndarray  # link 1's centre of mass in body1's frame (xy)
    tip: np.ndarray  # the fingertip body's origin in body1's frame (xy)
    armature: np.ndarray  # (2,)
    damping: np.ndarray  # (2,)
    gear: np.ndarray  # (2,)
    ctrl_low: np.ndarray  # (2,) where MuJoCo clamps ctrl (infinite: nowhere)
    ctrl_high: np.ndarray  # (2,)
    limit_low: float  # joint1's range
    limit_high: float
    limit_invweight: float  # MuJoCo's diagonal estimate for the limit row
    solref: np.ndarray  # (timeconst, dampratio)
    solimp: np.ndarray  # (dmin, dmax, width, midpoint, power)
    timestep: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ArmParameters:
        body0, body1, tip = (model.body(name).id for name in ("body0", "body1", "fingertip"))
        joint0, joint1 = model.joint("joint0").id, model.joint("joint1").id
        _check_planar_arm(model, (body0, body1, tip), (joint0, joint1))
        dof = model.jnt_dofadr[[joint0, joint1]]
        mass0, com0, spin0 = _body_inertia(model, body0)
        mass_b1, com_b1, spin_b1 = _body_inertia(model, body1)
        mass_tip, com_tip, spin_tip = _body_inertia(model, tip)
        tip_pos = model.body_pos[tip, :2]
        mass1 = mass_b1 + mass_tip
        com1 = (mass_b1 * com_b1 + mass_tip * (tip_pos + com_tip)) / mass1
        inertia1 = (
            spin_b1 + mass_b1 * com_b1 @ com_b1
            + spin_tip + mass_tip * (tip_pos + com_tip) @ (tip_pos + com_tip)
        )  # fmt: skip
        ctrl_low, ctrl_high = ctrl_bounds(model, np.arange(model.nu))
        return cls(
            inertia0=float(spin0 + mass0 * com0 @ com0),
            inertia1=float(inertia1),
            mass1=float(mass1),
            elbow=model.body_pos[body1, :2].copy(),
            com1=com1,
            tip=tip_pos.copy(),
            armature=model.dof_armature[dof].copy(),
            damping=model.dof_damping[dof].copy(),
            gear=model.actuator_gear[:, 0].copy(),
            ctrl_low=ctrl_low,
            ctrl_high=ctrl_high,
            limit_low=float(model.jnt_range[joint1, 0]),
            limit_high=float(model.jnt_range[joint1, 1]),
            limit_invweight=float(model.dof_invweight0[dof[1]]),
            solref=model.jnt_solref[joint1].copy(),
            solimp=model.jnt_solimp[joint1].copy(),
            timestep=float(model.opt.timestep),
        )


def _body_inertia(model: mujoco.MjModel, body: int) -> tuple[float, np.ndarray, float]:
    """A body's mass, centre of mass (xy, body frame) and inertia about z at the centre."""
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.body_iquat[body])
    rotation = rotation.reshape(3, 3)
    spin = (rotation @ np.diag(model.body_inertia[body]) @ rotation.T)[2, 2]
    return float(model.body_mass[body]), model.body_ipos[body, :2].copy(), float(spin)


def _check_planar_arm(model: mujoco.MjModel, bodies, joints) -> None:
    """Refuse a model that the closed form does not describe."""
    body0, body1, tip = bodies
    chain_ok = model.body_parentid[body1] == body0 and model.body_parentid[tip] == body1
    frames_ok = all(np.allclose(model.body_quat[b], (1, 0, 0, 0)) for b in bodies)
    frames_ok &= np.allclose(model.body_pos[body0, :2], 0)  # body0 above the origin
    axes_ok = all(
        model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        and np.allclose(model.jnt_axis[j], (0, 0, 1))
        and np.allclose(model.jnt_pos[j], 0)
        for j in joints
    )
    # body1 carries the fingertip body alone, and the fingertip carries nothing
    children_ok = (
        int((model.body_parentid == body1).sum()) == 1 and not (model.body_parentid == tip).any()
    )
    limits_ok = not model.jnt_limited[joints[0]] and model.jnt_limited[joints[1]]
    if not (chain_ok and frames_ok and axes_ok and children_ok and limits_ok):
        raise ValueError("the closed-form Reacher needs Gymnasium's planar two-link arm")
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4 or model.nu != 2:
        raise ValueError("the closed-form Reacher needs RK4 and two motors")
    dmin, dmax, width = model.jnt_solimp[joints[1], :3]
    if not (0 < dmin <= dmax < 1 and width > 0 and model.jnt_solref[joints[1], 0] > 0):
        # MuJoCo clamps or special-cases such settings; the closed form does not
        raise ValueError("the closed-form Reacher needs a standard solref/solimp on joint1")


class ReacherAnalytic(Reacher):
    """Gymnasium's Reacher-v5 as `envs.reacher.Reacher`, stepped in closed form.

    Same observations, goals, resets and rewards; the physics is MuJoCo's
    equations of motion for this arm: mass matrix and Coriolis terms of two
    planar links, armature, damping, motors, and joint1's soft limit solved
    exactly (one scalar constraint), integrated with MuJoCo's RK4.
    """

    def __init__(self):
        super().__init__()
        self.arm = ArmParameters.from_model(self.mj_model)

    @property
    def backend(self) -> str:
        return "closed-form"

    def reset_to(self, qpos: jax.Array, qvel: jax.Array) -> State:
        arm = ArmState(qpos=qpos, qvel=qvel, tip=self._tip(qpos[:2]))
        obs = self._observation(arm)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return State(arm, obs, reward, jnp.zeros((), qpos.dtype), {})

    def step(self, state: State, action: jax.Array) -> State:
        arm = state.pipeline_state
        torque = self.arm.gear * jnp.clip(action, self.arm.ctrl_low, self.arm.ctrl_high)
        q, v = arm.qpos[:2], arm.qvel[:2]
        for _ in range(self.frame_skip):
            q, v, q_last_stage = self._rk4(q, v, torque)
        # MuJoCo's RK4 leaves the kinematics (data.xpos) of its last stage, at
        # q + h v_3, not of the new q: Gymnasium's observation, and MJX's, read the
        # fingertip from there. The target's slide joints feel no force: it stays put.
        arm = ArmState(
            qpos=arm.qpos.at[:2].set(q), qvel=arm.qvel.at[:2].set(v), tip=self._tip(q_last_stage)
        )
        obs = self._observation(arm)
        reward = self.task_reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=arm, obs=obs, reward=reward)

    def _rk4(self, q, v, torque):
        """One MuJoCo RK4 step: stages at h/2, h/2 and h, weights 1/6, 1/3, 1/3, 1/6.

        Returns the new positions and velocities, and the last stage's positions.
        """
        h = self.arm.timestep
        velocities, accelerations = [v], [self.acceleration(q, v, torque)]
        for offset in _RK4_STAGE:
            q_stage = q + h * offset * velocities[-1]
            v_stage = v + h * offset * accelerations[-1]
            velocities.append(v_stage)
            accelerations.append(self.acceleration(q_stage, v_stage, torque))
        q_new = q + h * sum(w * vel for w, vel in zip(_RK4_WEIGHT, velocities, strict=True))
        v_new = v + h * sum(w * acc for w, acc in zip(_RK4_WEIGHT, accelerations, strict=True))
        return q_new, v_new, q_stage

    def acceleration(self, q: jax.Array, v: jax.Array, torque: jax.Array) -> jax.Array:
        """Joint accelerations (2,) of the arm: M(q) a = torque - damping v - bias + limit."""
        p = self.arm
        cos1, sin1 = jnp.cos(q[1]), jnp.sin(q[1])
        # d = m1 * elbow . R(q1) com1, the coupling of the two links; dd = its q1 derivative.
        rotated = jnp.stack([p.com1[0] * cos1 - p.com1[1] * sin1,
                             p.com1[0] * sin1 + p.com1[1] * cos1])  # fmt: skip
        d = p.mass1 * (p.elbow[0] * rotated[0] + p.elbow[1] * rotated[1])
        dd = p.mass1 * (-p.elbow[0] * rotated[1] + p.elbow[1] * rotated[0])
        m00 = p.inertia0 + p.inertia1 + p.mass1 * (p.elbow @ p.elbow) + 2 * d + p.armature[0]
        m01 = p.inertia1 + d
        m11 = p.inertia1 + p.armature[1]
        bias = jnp.stack([dd * (2 * v[0] * v[1] + v[1] ** 2), -dd * v[0] ** 2])
        force = torque - p.damping * v - bias
        det = m00 * m11 - m01**2
        smooth = jnp.stack([m11 * force[0] - m01 * force[1], m00 * force[1] - m01 * force[0]]) / det
        # M^-1 J^T for J = (0, 1): the limit's force moves both joints.
        response = jnp.stack([-m01, m00]) / det
        return smooth + self._limit_force(q[1], v[1], smooth[1], response[1]) * response

    def _limit_force(self, angle, speed, smooth_acc, response):
        """Joint1's limit force along J = +-(0, 1), zero where the limit is inactive.

        MuJoCo's soft constraint: impedance from solimp, reference acceleration from
        solref, regulariser R = (1 - imp) / imp * invweight; with one scalar row, the
        convex problem that its solvers iterate on has the closed-form minimiser
        f = -(J a_smooth - a_ref) / (J M^-1 J^T + R), when that is positive.
        """
        p = self.arm
        lower = angle - p.limit_low < p.limit_high - angle
        sign = jnp.where(lower, 1.0, -1.0)  # J = (0, sign)
        distance = jnp.where(lower, angle - p.limit_low, p.limit_high - angle)
        imp = _impedance(p.solimp, distance)
        timeconst = max(p.solref[0], 2 * p.timestep)  # MuJoCo's refsafe
        dmax = p.solimp[1]
        stiffness = 1 / (dmax**2 * timeconst**2 * p.solref[1] ** 2)
        damping = 2 / (dmax * timeconst)
        reference = -damping * sign * speed - stiffness * imp * distance
        regulariser = jnp.maximum((1 - imp) / imp * p.limit_invweight, mujoco.mjMINVAL)
        residual = sign * smooth_acc - reference
        force = jnp.where((distance < 0) & (residual < 0), -residual / (response + regulariser), 0)
        return sign * force

    def _observation(self, arm: ArmState) -> jax.Array:
        return self._observation_of(arm.qpos, arm.qvel, arm.tip)

    def _tip(self, angles: jax.Array) -> jax.Array:
        """The fingertip body's world xy at arm angles (2,) (body0 sits at the origin)."""

        def rotate(angle, xy):
            c, s = jnp.cos(angle), jnp.sin(angle)
            return jnp.stack([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])

        return rotate(angles[0], self.arm.elbow + rotate(angles[1], self.arm.tip))

    def fingertip(self, state: State) -> jax.Array:
        return state.pipeline_state.tip


def _impedance(solimp: np.ndarray, distance: jax.Array) -> jax.Array:
    """MuJoCo's constraint impedance: dmin to dmax over `width`, a power sigmoid."""
    dmin, dmax, width, midpoint, power = (float(x) for x in solimp)
    x = jnp.minimum(jnp.abs(distance) / width, 1.0)
    below = x**power / midpoint ** (power - 1)
    above = 1 - (1 - x) ** power / (1 - midpoint) ** (power - 1)
    y = jnp.where(x <= midpoint, below, above)
    return dmin + y * (dmax - dmin)
