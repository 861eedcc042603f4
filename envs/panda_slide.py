"""PandaSlide in MJX: panda-gym 3's PandaSlide-v3 task on our Panda MJCF, with contacts.

PandaPush's arm, control and observation; a low-friction puck, a longer table and a
goal beyond the arm's reach: the puck must be struck so that it slides to the goal.
envs/assets/panda_slide.xml says what MuJoCo changes against PyBullet.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from envs.panda_push import PandaPush, Table, _rotate

MODEL_PATH = Path(__file__).parent / "assets" / "panda_slide.xml"
# slide.py create_table(length=1.4, width=0.7, height=0.4, x_offset=-0.1): its top.
TABLE_X = (-0.8, 0.6)
TABLE_HALF_WIDTH = 0.35
DROPPED = -10.0  # z of the puck's table plane once the puck is off the table (below the floor)
# Bullet's default damping of a multibody's base (btMultiBody, 0.04 linear and angular):
# acceleration -(K1 + K2 |v|) v, torque -I (K1 + K2 |w|) w. Measured in panda-gym: the
# puck sliding at 0.3, 0.6, 1.0 m/s decelerates at 0.212, 0.242, 0.283 m/s^2, against
# mu g + 0.04 v + 0.04 v^2 = 0.212, 0.235, 0.276 (mu = 0.02).
DAMPING_K1 = 0.04
DAMPING_K2 = 0.04


class SlideTable(Table):
    """panda-gym's slide table, as the table part of `PandaSlide`: its top a plane on a
    mocap body that follows the puck (`_table_top`), and Bullet's base damping of the
    puck as applied forces (`_damping`), both set before every MJX step."""

    def __init__(self, model: mujoco.MjModel):
        joint = model.joint("object").id
        self._object_qpos = int(model.jnt_qposadr[joint])
        self._object_dof = int(model.jnt_dofadr[joint])
        self._object_body = model.body("object").id
        self._object_mass = float(model.body_mass[self._object_body])
        self._object_inertia = jnp.asarray(model.body_inertia[self._object_body])
        self._nbody = model.nbody

    def mocap_positions(self, qpos: jax.Array, goal: jax.Array) -> jax.Array:
        """The goal's marker, and the plane under the puck (see `_table_top`)."""
        return jnp.stack([goal.astype(qpos.dtype), self._table_top(qpos)])

    def inputs(self, data: mjx.Data) -> mjx.Data:
        # the table plane moves before the collision stage sees it
        return data.replace(
            xfrc_applied=self._damping(data.qpos, data.qvel),
            mocap_pos=data.mocap_pos.at[1].set(self._table_top(data.qpos)),
        )

    def _table_top(self, qpos: jax.Array) -> jax.Array:
        """Where the puck's table plane lies (3): z = 0 while the puck's centre is over
        the table and not below its top, else under the floor, so the puck falls.

        MJX has no cylinder-box test, so the table is a plane for the puck too; this
        gives it panda-gym's edges. Once fallen, the puck stays down.
        """
        x, y, z = (qpos[self._object_qpos + i] for i in range(3))
        over = (x > TABLE_X[0]) & (x < TABLE_X[1]) & (jnp.abs(y) < TABLE_HALF_WIDTH)
        on_top = over & (z > 0.0)  # a puck at rest: 0.015
        height = jnp.where(on_top, 0.0, DROPPED).astype(qpos.dtype)
        return jnp.stack([jnp.zeros_like(height), jnp.zeros_like(height), height])

    def _damping(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
        """Bullet's base damping of the puck, as applied forces `[nbody, 6]` (world
        force, then torque): MuJoCo has no speed-dependent damping of its own."""
        start = self._object_qpos
        quat = qpos[start + 3 : start + 7]
        dof = self._object_dof
        vel, spin = qvel[dof : dof + 3], qvel[dof + 3 : dof + 6]  # spin: body axes
        speed, rate = jnp.linalg.norm(vel), jnp.linalg.norm(spin)
        force = -(DAMPING_K1 + DAMPING_K2 * speed) * self._object_mass * vel
        torque = _rotate(quat, -(DAMPING_K1 + DAMPING_K2 * rate) * self._object_inertia * spin)
        applied = jnp.zeros((self._nbody, 6), qpos.dtype)
        return applied.at[self._object_body].set(jnp.concatenate([force, torque]))


class PandaSlide(PandaPush):
    """The Panda, gripper blocked closed, must slide a puck to a goal it cannot reach.

    panda-gym 3.0.7 (envs/tasks/slide.py, envs/panda_tasks.py PandaSlideEnv): a
    cylinder puck (radius 0.03, height 0.03, 1 kg, lateral friction 0.04) starts at
    rest, upright, at (0, 0, 0.03) + U([-0.15, 0.15]^2 x {0}); the goal at (0, 0, 0.03)
    + U([0.25, 0.55] x [-0.15, 0.15] x {0}); the arm at its neutral pose. The puck's
    centre rests at z = 0.015 (its half height), so it starts 1.5 cm above the table
    and drops, and the goal stays 1.5 cm above any puck at rest: success needs the
    puck within sqrt(0.05^2 - 0.015^2) = 4.77 cm of the goal in xy. Table top: x in
    [-0.8, 0.6], |y| <= 0.35; a puck whose centre leaves it falls to the floor (z =
    -0.4). Observation (21) and control as PandaPush's; the table is `SlideTable`.
    Episodes are 50 steps.
    """

    goal_low = (0.25, -0.15, 0.03)
    goal_high = (0.55, 0.15, 0.03)
    object_size = 0.06  # slide.py: the puck's radius and height are object_size / 2
    model_path = MODEL_PATH
    reference_task = "PandaSlide-v3"
    table_type = SlideTable
