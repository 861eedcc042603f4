"""For the PandaPush tests: a scripted pusher, and the same episode stepped by C MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.panda import XLA_CPU_OPTIONS
from envs.panda_push import N_ARM

BEHIND = 0.055  # m from the cube's centre to the ee's, behind it, before pushing
PUSH_HEIGHT = 0.02  # the ee at the cube's centre height
CLEAR_HEIGHT = 0.1  # above the cube (top at 0.04), fingers 7 mm below the ee, overshoot
PUSH_STEP = 0.02  # m per step while pushing
CONTACT = 0.031  # m from the cube's centre to the ee's when the fingers touch it


def jit(fn):
    """jax.jit without XLA's new CPU fusion emitters (envs/panda.py says why)."""
    return jax.jit(fn, compiler_options=XLA_CPU_OPTIONS if jax.default_backend() == "cpu" else None)


def scripted_action(obs: jax.Array) -> jax.Array:
    """Move behind the cube (seen from the goal), lower, push it to the goal: `[..., 3]`.

    Low and behind the cube, near the cube-goal line, it pushes toward a point on that
    line, slower near the goal (a cube let go at speed slides on). Otherwise: low near
    the cube it first lifts straight up (so as not to knock it), then moves above the
    point behind the cube and lowers there.
    """
    ee, cube, goal = obs[..., 0:3], obs[..., 6:9], obs[..., 18:21]
    to_goal = (goal - cube)[..., :2]
    distance = jnp.linalg.norm(to_goal, axis=-1, keepdims=True)
    u = to_goal / jnp.maximum(distance, 1e-6)
    behind = cube[..., :2] - BEHIND * u
    offset = ee[..., :2] - behind
    along = jnp.sum(offset * u, axis=-1, keepdims=True)  # > 0: past the start point
    across = jnp.abs(offset[..., 0:1] * u[..., 1:2] - offset[..., 1:2] * u[..., 0:1])
    low = ee[..., 2:3] < PUSH_HEIGHT + 0.015
    pushing = low & (across < 0.03) & (along > -0.04) & (along < 0.04)
    # from where the fingers touch the cube (their 1 cm half-width plus its 2 cm)
    # the cube slides on v^2 / (2 mu g) (mu 0.25): push only what that leaves to go
    slide = jnp.sum(obs[..., 12:14] ** 2, axis=-1, keepdims=True) / (2 * 0.25 * 9.81)
    # (less 5 mm for the arm's own lag; negative: back off, so the arm stops short)
    step = jnp.clip(0.3 * (distance - slide) - 0.005, -0.01, PUSH_STEP)
    push_xy = cube[..., :2] + (step - CONTACT) * u
    near_cube = jnp.linalg.norm(ee[..., :2] - cube[..., :2], axis=-1, keepdims=True) < 0.08
    lift = ~pushing & near_cube & (ee[..., 2:3] < CLEAR_HEIGHT - 0.02)
    above = jnp.linalg.norm(offset, axis=-1, keepdims=True) < 0.01
    approach = jnp.concatenate([behind, jnp.where(above, PUSH_HEIGHT, CLEAR_HEIGHT)], axis=-1)
    up = jnp.concatenate([ee[..., :2], jnp.full_like(low, CLEAR_HEIGHT, ee.dtype)], axis=-1)
    push = jnp.concatenate([push_xy, jnp.full_like(low, PUSH_HEIGHT, ee.dtype)], axis=-1)
    target = jnp.where(pushing, push, jnp.where(lift & ~above, up, approach))
    # there: leave the cube alone, straight up
    target = jnp.where(distance < 0.015, up, target)
    move = target - ee
    # pushing, at most 2 cm per step (0.5 m/s): a faster cube slides on for > 5 cm
    scale = jnp.minimum(1.0, PUSH_STEP / jnp.maximum(jnp.linalg.norm(move, axis=-1, keepdims=True), 1e-6))
    move = jnp.where(pushing, move * scale, move)
    # lowering: at most 3 cm per step, else the arm overshoots into the table
    move = move.at[..., 2].max(-0.03)
    return jnp.clip(move / 0.05, -1.0, 1.0)


def c_episode(env, qpos: np.ndarray, goal: np.ndarray, actions: np.ndarray):
    """Observations `[T + 1, 21]` of the episode from rest at `qpos` (14) under these
    actions `[T, 3]`, the physics stepped by C MuJoCo (float64) on the env's MjModel and
    the control computed by the env's own JAX functions, in JAX's precision."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.mocap_pos[0] = qpos, goal
    mujoco.mj_forward(m, d)
    targets, torques = jit(env._joint_targets), jit(env._motor_torques)
    observe = jit(env._observation_of)
    dtype = jnp.zeros(()).dtype  # float64 with x64 on

    def obs():
        return np.asarray(observe(*(jnp.asarray(x, dtype) for x in (d.qpos, d.qvel, goal))))

    out = [obs()]
    for action in actions:
        target = targets(*(jnp.asarray(x, dtype) for x in (d.qpos[:N_ARM], d.qvel[:N_ARM], action)))
        for _ in range(env.n_substeps):
            d.ctrl[:] = torques(jnp.asarray(d.qpos[:N_ARM], dtype), jnp.asarray(d.qvel[:N_ARM], dtype), target)
            mujoco.mj_step(m, d)
        out.append(obs())
    return np.stack(out)
