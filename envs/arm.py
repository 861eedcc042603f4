"""A serial arm's MuJoCo dynamics written out in plain JAX, and PyBullet's joint motors.

`ArmDynamics` reads a chain of hinges from a compiled MjModel and computes what MuJoCo
computes for it (mass matrix, Coriolis and gravity forces, the actuators' forces, the
implicitfast step), elementwise over a batch so that XLA fuses it into a few kernels.
`ArmDynamics.motor_torques` is the joint controller of both Panda envs: the torques of
PyBullet's position-control motors, which panda-gym drives its arm with.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.clamping import ctrl_bounds

_DISABLE = mujoco.mjtDisableBit
_ENABLE = mujoco.mjtEnableBit
# Flags whose setting the equations below do not depend on (given the checks on them).
_HARMLESS_ENABLE = (
    _ENABLE.mjENBL_ENERGY | _ENABLE.mjENBL_FWDINV | _ENABLE.mjENBL_INVDISCRETE
    | _ENABLE.mjENBL_DIAGEXACT | _ENABLE.mjENBL_OVERRIDE
)  # fmt: skip
_REFUSED_DISABLE = {_DISABLE.mjDSBL_ACTUATION: "actuation"}
_BIASES = (mujoco.mjtBias.mjBIAS_AFFINE, mujoco.mjtBias.mjBIAS_NONE)  # servos, motors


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
    gravity: np.ndarray  # (3,) the gravity that acts: MuJoCo's, less what gravcomp cancels
    timestep: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ArmDynamics:
        links, gravcomp = _check_serial_chain(model)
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
        # gravcomp (the same on every moving body) cancels that share of gravity; with
        # gravity disabled there is neither
        gravity = (1.0 - gravcomp) * model.opt.gravity
        if model.opt.disableflags & _DISABLE.mjDSBL_GRAVITY:
            gravity = np.zeros(3)
        affine = model.actuator_biastype[actuators] == mujoco.mjtBias.mjBIAS_AFFINE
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
            servo_bias=np.where(affine[:, None], model.actuator_biasprm[actuators, :3], 0.0),
            ctrl_low=ctrl_low,
            ctrl_high=ctrl_high,
            gravity=np.array(gravity, dtype=float),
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

    def _composites(self, centres, inertias):
        """Mass, centre of mass and inertia about it of links i..n-1, for every i."""
        n = self.n
        mass, centre, inertia = [None] * n, [None] * n, [None] * n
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
        return mass, centre, inertia

    def mass_matrix(self, q: jax.Array) -> list[list[jax.Array]]:
        """M(q) with armature, as nested lists of scalars: M[j][k] for j, k < n.

        Composite rigid bodies: M_jk (j <= k) is joint j's torque for the momentum of
        links k.. turning at unit rate about joint k.
        """
        origins, axes, centres, inertias = self._bodies(q)
        return self._mass_matrix(origins, axes, self._composites(centres, inertias))

    def _mass_matrix(self, origins, axes, composites):
        mass, centre, inertia = composites
        n = self.n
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

    def gravity_force(self, q: jax.Array) -> jax.Array:
        """Gravity's part of MuJoCo's qfrc_bias less the gravcomp forces that cancel it
        (n): for joint j, minus the torque of the weight of links j.. about its axis."""
        origins, axes, centres, inertias = self._bodies(q)
        return jnp.stack(self._gravity(origins, axes, self._composites(centres, inertias)))

    def _gravity(self, origins, axes, composites):
        mass, centre, _ = composites
        weight = _const(self.gravity)
        return [
            -_dot(axes[j], _cross(_sub(centre[j], origins[j]), _scale(mass[j], weight)))
            for j in range(self.n)
        ]

    def coriolis(self, q: jax.Array, v: jax.Array) -> jax.Array:
        """Coriolis and centrifugal forces c(q, qdot) (n): MuJoCo's qfrc_bias without
        its gravity part.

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

    def dynamics(self, q: jax.Array, v: jax.Array) -> tuple[list[list], list]:
        """M(q) (nested lists of scalars) and the bias forces c(q, qdot) + gravity (a
        list), from one kinematics pass: what `step` and `motor_torques` both need at
        a state, so a substep that calls both can compute it once and pass it on.

        Materialised: else XLA copies the kinematics into each of the many fusions
        that read them (it duplicates cheap producers into consumers).
        """
        origins, axes, centres, inertias = self._bodies(q)
        composites = self._composites(centres, inertias)
        coriolis = self._coriolis(origins, axes, centres, inertias, v)
        gravity = self._gravity(origins, axes, composites)
        bias = [c + g for c, g in zip(coriolis, gravity, strict=True)]
        return jax.lax.optimization_barrier((self._mass_matrix(origins, axes, composites), bias))

    def _force_and_matrix(self, q, v, ctrl, implicit, dynamics=None):
        matrix, bias = self.dynamics(q, v) if dynamics is None else dynamics
        matrix = [list(row) for row in matrix]  # a copy: the implicit term edits it
        force = []
        for i in range(self.n):
            ctrl_i = jnp.clip(ctrl[i], float(self.ctrl_low[i]), float(self.ctrl_high[i]))
            b0, b1, b2 = (float(x) for x in self.servo_bias[i])
            servo = float(self.servo_gain[i]) * ctrl_i + b0 + b1 * q[i] + b2 * v[i]
            force.append(servo - float(self.damping[i]) * v[i] - bias[i])
            if implicit:
                # implicitfast: M - h d(force)/d(qdot), from the servos' kv and the joint
                # damping only (no Coriolis derivative); the stiffness kp stays explicit.
                derivative = b2 - float(self.damping[i])
                matrix[i][i] = matrix[i][i] - self.timestep * derivative
        return force, matrix

    def acceleration(self, q: jax.Array, v: jax.Array, ctrl: jax.Array) -> jax.Array:
        """MuJoCo's forward dynamics qacc = M^-1 (servos - damping - bias), as
        mj_forward leaves it (the explicit acceleration, not the implicit step's)."""
        return jnp.stack(_solve_spd(*self._force_and_matrix(q, v, ctrl, implicit=False)))

    def step(
        self, q: jax.Array, v: jax.Array, ctrl: jax.Array, dynamics=None
    ) -> tuple[jax.Array, jax.Array]:
        """One mj_step with implicitfast: qacc = (M - h D)^-1 force, where D is the
        force's velocity derivative; then qvel += h qacc, and qpos += h qvel (new).
        `dynamics`: `self.dynamics(q, v)` if the caller has it already."""
        force, matrix = self._force_and_matrix(q, v, ctrl, implicit=True, dynamics=dynamics)
        qacc = jnp.stack(_solve_spd(force, matrix))
        v = v + self.timestep * qacc
        return q + self.timestep * v, v

    def motor_torques(
        self,
        q: jax.Array,
        v: jax.Array,
        target: jax.Array,
        position_gain: float,
        sweeps: int,
        dynamics=None,
    ) -> jax.Array:
        """The torques (n) of PyBullet's position-control motors for this step, each
        within its actuator's ctrl range: the motors' forces of `setJointMotorControl`
        with `POSITION_CONTROL` (velocity gain 1, target velocity 0), as panda-gym's arm.

        Bullet makes each motor a velocity constraint: joint i should end the step at
        `position_gain (target_i - q_i) / h`, with an impulse of at most its maximum
        force times h; all joints together, through the arm's inverse mass matrix, that
        is a box-constrained linear complementarity problem, which Bullet solves by
        projected Gauss-Seidel from zero, and so does this, for `sweeps` sweeps. The
        torques are exact for an arm with no damping and actuators of no velocity term
        (the Panda's motors); other arms get them as a controller would.
        `dynamics`: `self.dynamics(q, v)` if the caller has it already.
        """
        n, h = self.n, self.timestep
        matrix, bias = self.dynamics(q, v) if dynamics is None else dynamics
        # Vectors over the joints from here on (rows of M^-1, the velocities): a few
        # dozen array operations, which XLA compiles far faster than the same
        # arithmetic on scalars.
        inverse = jax.lax.optimization_barrier(_inverse_spd_rows(matrix))  # (n, n)
        velocity = v - h * jnp.sum(inverse * jnp.stack(bias), axis=-1)  # with no torque
        wanted = position_gain * (target - q) / h
        inverse_diagonal = 1 / jnp.diagonal(inverse)
        low, high = self.ctrl_low * h, self.ctrl_high * h
        impulse = [0.0] * n
        for _ in range(sweeps):
            for i in range(n):
                new = impulse[i] + (wanted[i] - velocity[i]) * inverse_diagonal[i]
                new = jnp.clip(new, float(low[i]), float(high[i]))
                velocity = velocity + inverse[i] * (new - impulse[i])  # M^-1 is symmetric
                impulse[i] = new
        # Materialised, so that XLA does not fuse the motors into the step that applies
        # their torques (one fusion of both compiled several times slower on the CPU).
        return jax.lax.optimization_barrier(jnp.stack(impulse) / h)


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


def _check_serial_chain(model: mujoco.MjModel) -> tuple[list[int], float]:
    """The jointed bodies, root first, and the gravcomp of the moving bodies; refuse
    anything but a serial chain of hinges about local z at body origins, one per body
    (jointless bodies may be welded to it), fixed to the world, with one gravcomp on
    every moving body."""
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
    gravcomp = model.body_gravcomp[moving]
    if not np.all(gravcomp == gravcomp[0]) or model.jnt_actgravcomp.any():
        raise ValueError(
            "the closed-form Panda needs the same gravcomp on every moving body, applied "
            "as a passive force (not through the actuators)"
        )
    return links, float(gravcomp[0])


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
    """The actuator on each link's joint: one per joint, fixed gain, affine or no bias
    (a position servo or a motor), gear 1."""
    joints = model.body_jntadr[links]
    ok = model.nu == len(links) and model.na == 0
    ok = ok and all(
        model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        and model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and any(model.actuator_biastype[a] == bias for bias in _BIASES)
        and np.array_equal(model.actuator_gear[a], (1, 0, 0, 0, 0, 0))
        and not model.actuator_forcelimited[a]
        for a in range(model.nu)
    )
    actuators = [np.flatnonzero(model.actuator_trnid[:, 0] == j) for j in joints]
    ok = ok and all(len(a) == 1 for a in actuators) and not model.jnt_actfrclimited.any()
    if not ok:
        raise ValueError(
            "the closed-form Panda needs one motor or position-like servo (fixed gain, affine "
            "or no bias, gear 1, no force limits: a ctrl range instead) on each joint"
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


def ldl(a: list[list]) -> tuple[list[list], list]:
    """A = L D L^T of a symmetric positive definite A given as nested lists of scalars:
    the unit lower triangle L (lower[i][j], j < i) and the diagonal D. Unrolled, so that
    it stays elementwise over the batch (jnp.linalg.solve would be a library call on a
    GPU, with no fusion around it, and an LU loop of scatters on a CPU)."""
    n = len(a)
    lower, diag = [[None] * n for _ in range(n)], [None] * n
    for j in range(n):
        diag[j] = a[j][j] - sum(lower[j][k] ** 2 * diag[k] for k in range(j))
        inv = 1 / diag[j]
        for i in range(j + 1, n):
            lower[i][j] = (
                a[i][j] - sum(lower[i][k] * lower[j][k] * diag[k] for k in range(j))
            ) * inv
    return lower, diag


def ldl_solve(lower: list[list], diag: list, b: list) -> list:
    """x with L D L^T x = b, from `ldl`'s factors."""
    n = len(diag)
    y = [None] * n
    for i in range(n):  # L y = b
        y[i] = b[i] - _sum_products((lower[i][k], y[k]) for k in range(i))
    x = [None] * n
    for i in reversed(range(n)):  # D L^T x = y
        x[i] = y[i] / diag[i] - _sum_products((lower[k][i], x[k]) for k in range(i + 1, n))
    return x


def _solve_spd(b: list, a: list[list]) -> list:
    """x with A x = b for a symmetric positive definite A given as scalars."""
    return ldl_solve(*ldl(a), b)


def _column(x):
    """A scalar (of the batch's shape) as one to broadcast over the last axis."""
    return jnp.asarray(x)[..., None]


def _inverse_spd_rows(a: list[list]) -> jax.Array:
    """A^-1 `[..., n, n]` of a symmetric positive definite A given as scalars: `ldl`,
    then the solves for all n unit vectors at once, each unknown a vector over them."""
    lower, diag = ldl(a)
    n = len(diag)
    unit = np.eye(n, dtype=np.float32)
    y = [None] * n
    for i in range(n):  # L Y = I, row by row
        y[i] = unit[i] - _sum_products((_column(lower[i][k]), y[k]) for k in range(i))
    x = [None] * n
    for i in reversed(range(n)):  # D L^T X = Y
        x[i] = y[i] / _column(diag[i]) - _sum_products(
            (_column(lower[k][i]), x[k]) for k in range(i + 1, n)
        )
    return jnp.stack(x, axis=-2)
