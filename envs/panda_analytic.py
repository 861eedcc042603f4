"""PandaReach with MuJoCo's dynamics for our Panda MJCF written out in plain JAX.

The same model, servos and integrator as `envs.panda` (MJX): a serial chain of seven
hinges, gravity cancelled by gravcomp, no contacts or limits, position servos, and
MuJoCo's implicitfast step. MJX's general pipeline launches about 12,000 kernels for
one 16-env step (20 substeps), so on a GPU it is launch-bound at milliseconds; here
a substep is the chain's mass matrix (composite rigid bodies), its Coriolis forces
(Newton-Euler) and an unrolled 7x7 LDL^T solve, all elementwise over the batch, so
that XLA fuses it into a few kernels. Every number comes from the compiled MjModel;
the tests check the mass matrix, forces, accelerations and steps against MuJoCo's C
library, and whole episodes against the MJX env.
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
from envs.panda import PandaReach

_DISABLE = mujoco.mjtDisableBit
_ENABLE = mujoco.mjtEnableBit
# Flags whose setting the equations below do not depend on (given the checks on them).
_HARMLESS_ENABLE = (
    _ENABLE.mjENBL_ENERGY | _ENABLE.mjENBL_FWDINV | _ENABLE.mjENBL_INVDISCRETE
    | _ENABLE.mjENBL_DIAGEXACT | _ENABLE.mjENBL_OVERRIDE
)  # fmt: skip
_REFUSED_DISABLE = {_DISABLE.mjDSBL_ACTUATION: "actuation"}


@struct.dataclass
class ArmState:
    """The pipeline state: joint angles and velocities, the servo targets of the last
    step (mjx.Data.ctrl in the MJX env) and the desired goal (its mocap_pos)."""

    qpos: jax.Array
    qvel: jax.Array
    ctrl: jax.Array
    goal: jax.Array


@dataclasses.dataclass(frozen=True)
class ArmDynamics:
    """A serial chain of hinges about local z, read from the compiled MJCF, and its
    equations: MuJoCo's forward dynamics and implicitfast step without constraints.

    Link i is jointed body i with every jointless body welded below it (the Panda's
    hand on link7). Frames: link i's origin and rotation are its parent link's, times
    the fixed `offset_pos[i]`, `offset_rot[i]`, times a turn of q_i about z (link 0's
    parent is the world). Inertias are about each link's centre of mass, link frame.
    """

    offset_pos: np.ndarray  # (n, 3)
    offset_rot: np.ndarray  # (n, 3, 3)
    mass: np.ndarray  # (n,)
    com: np.ndarray  # (n, 3)
    inertia: np.ndarray  # (n, 3, 3)
    armature: np.ndarray  # (n,)
    damping: np.ndarray  # (n,)
    servo_gain: np.ndarray  # (n,) force = gain ctrl + bias[0] + bias[1] q + bias[2] qdot
    servo_bias: np.ndarray  # (n, 3)
    ctrl_low: np.ndarray  # (n,) where MuJoCo clamps ctrl (infinite: nowhere)
    ctrl_high: np.ndarray  # (n,)
    timestep: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ArmDynamics:
        links = _check_serial_chain(model)
        _check_options(model)
        actuators = _check_servos(model, links)
        n = len(links)
        offset_pos, offset_rot = np.zeros((n, 3)), np.zeros((n, 3, 3))
        mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
        for i, body in enumerate(links):
            # the fixed part of the transform from the previous link (or the world)
            pos, rot = _body_offset(model, body)
            parent = model.body_parentid[body]
            while i == 0 and parent != 0:  # link 0 hangs from bodies welded to the world
                parent_pos, parent_rot = _body_offset(model, parent)
                pos, rot = parent_pos + parent_rot @ pos, parent_rot @ rot
                parent = model.body_parentid[parent]
            offset_pos[i], offset_rot[i] = pos, rot
            mass[i], com[i], inertia[i] = _link_inertia(model, body)
        dof = model.jnt_dofadr[model.body_jntadr[links]]
        damping = model.dof_damping[dof].copy()
        if model.opt.disableflags & _DISABLE.mjDSBL_DAMPER:
            damping[:] = 0.0
        ctrl_low, ctrl_high = ctrl_bounds(model, actuators)
        return cls(
            offset_pos=offset_pos,
            offset_rot=offset_rot,
            mass=mass,
            com=com,
            inertia=inertia,
            armature=model.dof_armature[dof].copy(),
            damping=damping,
            servo_gain=model.actuator_gainprm[actuators, 0].copy(),
            servo_bias=model.actuator_biasprm[actuators, :3].copy(),
            ctrl_low=ctrl_low,
            ctrl_high=ctrl_high,
            timestep=float(model.opt.timestep),
        )

    @property
    def n(self) -> int:
        return len(self.mass)

    def kinematics(self, q: jax.Array) -> tuple[list, list]:
        """Each link's world origin and rotation at joint angles q (n), as tuples of
        scalars (see `_dot`)."""
        origins, rotations, pos, rot = [], [], None, None
        for i in range(self.n):
            offset_pos, offset_rot = _const(self.offset_pos[i]), _const(self.offset_rot[i])
            if rot is None:  # link 0: its offset is already in world coordinates
                pos, fixed = offset_pos, offset_rot
            else:
                pos, fixed = _add(pos, _matvec(rot, offset_pos)), _matmul(rot, offset_rot)
            c, s = jnp.cos(q[i]), jnp.sin(q[i])
            # fixed @ Rz(q_i): a turn of the first two columns
            rot = tuple((c * r[0] + s * r[1], c * r[1] - s * r[0], r[2]) for r in fixed)
            origins.append(pos)
            rotations.append(rot)
        return origins, rotations

    def _bodies(self, q):
        """Joint origins and axes, centres of mass and world inertias of every link."""
        origins, rotations = self.kinematics(q)
        axes = [tuple(r[2] for r in rot) for rot in rotations]
        centres = [
            _add(o, _matvec(rot, _const(c)))
            for o, rot, c in zip(origins, rotations, self.com, strict=True)
        ]
        inertias = [
            _matmul(_matmul(rot, _const(inertia)), _transpose(rot))
            for rot, inertia in zip(rotations, self.inertia, strict=True)
        ]
        return origins, axes, centres, inertias

    def mass_matrix(self, q: jax.Array) -> list[list[jax.Array]]:
        """M(q) with armature, as nested lists of scalars: M[j][k] for j, k < n.

        Composite rigid bodies: M_jk (j <= k) is joint j's torque for the momentum of
        links k.. turning at unit rate about joint k.
        """
        return self._mass_matrix(*self._bodies(q))

    def _mass_matrix(self, origins, axes, centres, inertias):
        n = self.n
        mass, centre, inertia = [None] * n, [None] * n, [None] * n  # of links i..n-1
        for i in reversed(range(n)):
            m_i = float(self.mass[i])
            if i == n - 1:
                mass[i], centre[i], inertia[i] = m_i, centres[i], inertias[i]
                continue
            m_out = mass[i + 1]
            mass[i] = m_i + m_out
            centre[i] = _scale(
                1 / mass[i], _add(_scale(m_i, centres[i]), _scale(m_out, centre[i + 1]))
            )
            inertia[i] = _add(
                _add(inertias[i], _parallel_axis(m_i, _sub(centres[i], centre[i]))),
                _add(inertia[i + 1], _parallel_axis(m_out, _sub(centre[i + 1], centre[i]))),
            )
        matrix = [[None] * n for _ in range(n)]
        for k in range(n):
            spin = _matvec(inertia[k], axes[k])
            sweep = _cross(axes[k], _sub(centre[k], origins[k]))
            for j in range(k + 1):
                lever = _cross(axes[j], _sub(centre[k], origins[j]))
                matrix[j][k] = _dot(axes[j], spin) + mass[k] * _dot(lever, sweep)
                matrix[k][j] = matrix[j][k]
            matrix[k][k] = matrix[k][k] + float(self.armature[k])
        return matrix

    def coriolis(self, q: jax.Array, v: jax.Array) -> jax.Array:
        """Coriolis and centrifugal forces c(q, qdot) (n): MuJoCo's qfrc_bias without
        its gravity part, which the gravcomp forces in qfrc_passive cancel exactly.

        Recursive Newton-Euler in world coordinates with zero joint accelerations.
        """
        return jnp.stack(self._coriolis(*self._bodies(q), v))

    def _coriolis(self, origins, axes, centres, inertias, v):
        zero = (0.0, 0.0, 0.0)
        omega, alpha, accel = zero, zero, zero  # of the previous link (accel: its origin's)
        forces, torques = [], []
        for i in range(self.n):
            if i:  # origin i is a point of link i-1
                r = _sub(origins[i], origins[i - 1])
                accel = _add(accel, _add(_cross(alpha, r), _cross(omega, _cross(omega, r))))
            alpha = _add(alpha, _scale(v[i], _cross(omega, axes[i])))
            omega = _add(omega, _scale(v[i], axes[i]))
            d = _sub(centres[i], origins[i])
            accel_com = _add(accel, _add(_cross(alpha, d), _cross(omega, _cross(omega, d))))
            forces.append(_scale(float(self.mass[i]), accel_com))
            spin = _matvec(inertias[i], omega)
            torques.append(_add(_matvec(inertias[i], alpha), _cross(omega, spin)))
        force, torque, bias = zero, zero, [None] * self.n  # of links i+1.., about origin i+1
        for i in reversed(range(self.n)):
            torque = _add(torque, _add(torques[i], _cross(_sub(centres[i], origins[i]), forces[i])))
            if i < self.n - 1:
                torque = _add(torque, _cross(_sub(origins[i + 1], origins[i]), force))
            force = _add(forces[i], force)
            bias[i] = _dot(axes[i], torque)
        return bias

    def _force_and_matrix(self, q, v, ctrl, implicit):
        bodies = self._bodies(q)
        coriolis = self._coriolis(*bodies, v)
        force, matrix = [], self._mass_matrix(*bodies)
        for i in range(self.n):
            ctrl_i = jnp.clip(ctrl[i], float(self.ctrl_low[i]), float(self.ctrl_high[i]))
            b0, b1, b2 = (float(x) for x in self.servo_bias[i])
            servo = float(self.servo_gain[i]) * ctrl_i + b0 + b1 * q[i] + b2 * v[i]
            force.append(servo - float(self.damping[i]) * v[i] - coriolis[i])
            if implicit:
                # implicitfast: M - h d(force)/d(qdot), from the servos' kv and the joint
                # damping only (no Coriolis derivative); the stiffness kp stays explicit.
                derivative = b2 - float(self.damping[i])
                matrix[i][i] = matrix[i][i] - self.timestep * derivative
        # Materialise the matrix and force once, so that XLA cannot recompute the
        # kinematics inside each kernel of the solve (it duplicates cheap producers
        # into consumers). A guard, not a measured gain: on the CPU the substep has as
        # many fusions without it; the GPU has not been measured.
        return jax.lax.optimization_barrier((force, matrix))

    def acceleration(self, q: jax.Array, v: jax.Array, ctrl: jax.Array) -> jax.Array:
        """MuJoCo's forward dynamics qacc = M^-1 (servos - damping - Coriolis), as
        mj_forward leaves it (the explicit acceleration, not the implicit step's)."""
        return jnp.stack(_solve_spd(*self._force_and_matrix(q, v, ctrl, implicit=False)))

    def step(self, q: jax.Array, v: jax.Array, ctrl: jax.Array) -> tuple[jax.Array, jax.Array]:
        """One mj_step with implicitfast: qacc = (M - h D)^-1 force, where D is the
        force's velocity derivative; then qvel += h qacc, and qpos += h qvel (new)."""
        qacc = jnp.stack(_solve_spd(*self._force_and_matrix(q, v, ctrl, implicit=True)))
        v = v + self.timestep * qacc
        return q + self.timestep * v, v


def _body_offset(model, body):
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_quat[body])
    return model.body_pos[body].copy(), rot.reshape(3, 3)


def _link_inertia(model, link):
    """Mass, centre of mass and inertia about it (link frame) of `link` and every
    jointless body welded below it."""
    parts, stack = [], [(link, np.zeros(3), np.eye(3))]
    while stack:  # (body, its frame's origin and rotation in the link's frame)
        body, pos, rot = stack.pop()
        frame = np.zeros(9)
        mujoco.mju_quat2Mat(frame, model.body_iquat[body])
        frame = rot @ frame.reshape(3, 3)
        parts.append(
            (model.body_mass[body], pos + rot @ model.body_ipos[body],
             frame @ np.diag(model.body_inertia[body]) @ frame.T)
        )  # fmt: skip
        for child in np.flatnonzero(model.body_parentid == body):
            if child != body and not model.body_jntnum[child]:  # the next link: not welded
                child_pos, child_rot = _body_offset(model, child)
                stack.append((child, pos + rot @ child_pos, rot @ child_rot))
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(i + m * ((c - com) @ (c - com) * np.eye(3) - np.outer(c - com, c - com))
                  for m, c, i in parts)  # fmt: skip
    return float(mass), com, inertia


def _check_serial_chain(model: mujoco.MjModel) -> list[int]:
    """The jointed bodies, root first; refuse anything but a serial chain of hinges
    about local z at body origins, one per body (jointless bodies may be welded to
    it), fixed to the world, with every moving body under gravcomp 1."""
    links = [b for b in range(1, model.nbody) if model.body_jntnum[b]]
    joints_ok = model.njnt == model.nq == model.nv == len(links) > 0 and all(
        model.body_jntnum[b] == 1
        and model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_HINGE
        and np.allclose(model.jnt_axis[model.body_jntadr[b]], (0, 0, 1))
        and np.allclose(model.jnt_pos[model.body_jntadr[b]], 0)
        for b in links
    )
    # MuJoCo turns a hinge by qpos - qpos0 (the joint's ref): the equations take ref 0
    joints_ok = joints_ok and not model.qpos0.any()
    # each link's parent is the previous link; the first hangs from static bodies
    chain_ok = joints_ok and all(
        model.body_parentid[b] == a for a, b in zip(links, links[1:], strict=False)
    )
    ancestor = model.body_parentid[links[0]] if links else 0
    while chain_ok and ancestor != 0:
        chain_ok = not model.body_jntnum[ancestor]
        ancestor = model.body_parentid[ancestor]
    if not chain_ok:
        raise ValueError(
            "the closed-form Panda needs a serial chain of hinges about local z at body "
            "origins, one per body, fixed to the world, with ref 0"
        )
    moving = np.isin(model.body_weldid, links)  # bodies that move with some joint
    if not np.all(model.body_gravcomp[moving] == 1):
        raise ValueError(
            "the closed-form Panda needs gravcomp=1 on every moving body: it drops gravity "
            "and gravcomp, which then cancel exactly"
        )
    return links


def _check_options(model: mujoco.MjModel) -> None:
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        raise ValueError("the closed-form Panda needs the implicitfast integrator")
    flags = model.opt.disableflags
    no_contact = flags & _DISABLE.mjDSBL_CONTACT or flags & _DISABLE.mjDSBL_CONSTRAINT
    no_limit = (
        flags & _DISABLE.mjDSBL_LIMIT or flags & _DISABLE.mjDSBL_CONSTRAINT
        or not model.jnt_limited.any()
    )  # fmt: skip
    no_friction = flags & _DISABLE.mjDSBL_FRICTIONLOSS or not model.dof_frictionloss.any()
    no_spring = flags & _DISABLE.mjDSBL_SPRING or not model.jnt_stiffness.any()
    if not (no_contact and no_limit and no_friction and model.neq == 0 and model.ntendon == 0):
        raise ValueError(
            "the closed-form Panda has no constraint solver: it needs contacts and joint "
            "limits disabled, and no friction loss, equalities or tendons"
        )
    if not no_spring or model.opt.density or model.opt.viscosity:
        raise ValueError("the closed-form Panda needs no joint stiffness and no fluid forces")
    refused = [name for flag, name in _REFUSED_DISABLE.items() if flags & flag]
    if refused or model.opt.enableflags & ~_HARMLESS_ENABLE:
        raise ValueError(
            f"the closed-form Panda needs actuation on and no extra enable flags, "
            f"got disabled {refused}, enableflags {model.opt.enableflags}"
        )


def _check_servos(model: mujoco.MjModel, links: list[int]) -> np.ndarray:
    """The actuator on each link's joint: one affine servo per joint, gear 1."""
    joints = model.body_jntadr[links]
    ok = model.nu == len(links) and model.na == 0
    ok = ok and all(
        model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        and model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        and np.array_equal(model.actuator_gear[a], (1, 0, 0, 0, 0, 0))
        and not model.actuator_forcelimited[a]
        for a in range(model.nu)
    )
    actuators = [np.flatnonzero(model.actuator_trnid[:, 0] == j) for j in joints]
    ok = ok and all(len(a) == 1 for a in actuators) and not model.jnt_actfrclimited.any()
    if not ok:
        raise ValueError(
            "the closed-form Panda needs one position-like servo (fixed gain, affine bias, "
            "gear 1, no force limits) on each joint"
        )
    return np.concatenate(actuators)


# Vectors are tuples of 3 scalars and matrices tuples of 3 rows, each scalar an array
# of the batch's shape (or a Python float for a constant): every operation below is
# then elementwise over the batch, with no small dot_generals, slices or stacks for
# XLA to keep apart, so that a substep fuses into a few kernels. Products with a
# constant 0 are skipped (exactly: MuJoCo's 0 * x is 0 too).


def _const(x: np.ndarray):
    return tuple(_const(row) for row in x) if x.ndim else float(x)


def _sum_products(pairs):
    total = 0.0
    for a, b in pairs:
        if not (isinstance(a, float) and a == 0 or isinstance(b, float) and b == 0):
            total = total + a * b
    return total


def _dot(a, b):
    return _sum_products(zip(a, b, strict=True))


def _add(a, b):
    if isinstance(a[0], tuple):
        return tuple(_add(x, y) for x, y in zip(a, b, strict=True))
    return tuple(x + y for x, y in zip(a, b, strict=True))


def _sub(a, b):
    return tuple(x - y for x, y in zip(a, b, strict=True))


def _scale(s, a):
    return tuple(s * x for x in a)


def _cross(a, b):
    return (
        _sum_products([(a[1], b[2]), (-a[2], b[1])]),
        _sum_products([(a[2], b[0]), (-a[0], b[2])]),
        _sum_products([(a[0], b[1]), (-a[1], b[0])]),
    )


def _transpose(a):
    return tuple(zip(*a, strict=True))


def _matvec(a, v):
    return tuple(_dot(row, v) for row in a)


def _matmul(a, b):
    return tuple(tuple(_dot(row, col) for col in zip(*b, strict=True)) for row in a)


def _parallel_axis(mass, d):
    """The inertia that a point mass at offset d adds: m (|d|^2 I - d d^T)."""
    square = _dot(d, d)
    return tuple(
        tuple(mass * ((square if i == j else 0.0) - d[i] * d[j]) for j in range(3))
        for i in range(3)
    )


def _solve_spd(b: list, a: list[list]) -> list:
    """x with A x = b for a symmetric positive definite A given as scalars: LDL^T,
    unrolled, so that it stays elementwise over the batch (jnp.linalg.solve would be
    a library call per substep on a GPU, with no fusion around it)."""
    n = len(a)
    lower, diag = [[None] * n for _ in range(n)], [None] * n
    for j in range(n):
        diag[j] = a[j][j] - sum(lower[j][k] ** 2 * diag[k] for k in range(j))
        inv = 1 / diag[j]
        for i in range(j + 1, n):
            lower[i][j] = (
                a[i][j] - sum(lower[i][k] * lower[j][k] * diag[k] for k in range(j))
            ) * inv
    y = [None] * n
    for i in range(n):  # L y = b
        y[i] = b[i] - sum(lower[i][k] * y[k] for k in range(i))
    x = [None] * n
    for i in reversed(range(n)):  # D L^T x = y
        x[i] = y[i] / diag[i] - sum(lower[k][i] * x[k] for k in range(i + 1, n))
    return x


class PandaReachAnalytic(PandaReach):
    """PandaReach as `envs.panda.PandaReach`, stepped with the dynamics written out.

    Same observations, goals, resets, rewards and controls (the same IK); the
    pipeline state is an `ArmState` instead of mjx.Data.
    """

    def __init__(self, reward_type: str = "sparse", threshold: float | None = None, control="ee"):
        super().__init__(reward_type, threshold, control)
        self.arm = ArmDynamics.from_model(self.mj_model)

    @property
    def backend(self) -> str:
        return "closed-form"

    def reset_to(self, qpos: jax.Array, goal: jax.Array) -> State:
        """The state at rest at joint angles `qpos`, servos holding them, with this goal."""
        arm = ArmState(qpos=qpos, qvel=jnp.zeros_like(qpos), ctrl=qpos, goal=goal)
        obs = self._observation_of(arm.qpos, arm.qvel, goal)
        zero = jnp.zeros((), jnp.float32)
        return State(arm, obs, self.reward(self.achieved_goal(obs), goal), zero, {})

    def step(self, state: State, action: jax.Array) -> State:
        arm = state.pipeline_state
        ctrl = self._servo_targets(arm.qpos, action)

        def substep(_, qv):
            return self.arm.step(*qv, ctrl)

        q, v = jax.lax.fori_loop(0, self.n_substeps, substep, (arm.qpos, arm.qvel))
        arm = arm.replace(qpos=q, qvel=v, ctrl=ctrl)
        obs = self._observation_of(q, v, arm.goal)
        reward = self.reward(self.achieved_goal(obs), self.desired_goal(obs))
        return state.replace(pipeline_state=arm, obs=obs, reward=reward)
