"""PandaPush: a scripted pusher, and the same episode stepped by C MuJoCo."""

import jax
import jax.numpy as jnp
import numpy as np

from envs.panda_push import HAND
from tools.object_tasks.episodes import CSim, jax_float, one_step_qpos_errors, run_c_episode

BEHIND = 0.045  # m from the cube's centre to the ee's, behind it, before pushing
PUSH_HEIGHT = 0.02  # the ee at the cube's centre height
CLEAR_HEIGHT = 0.1  # above the cube (top at 0.04), fingers 7 mm below the ee, overshoot
PUSH_STEP = 0.015  # m past the cube's face, at most
TAP_GAIN = 0.2  # m of tap per m left to go
CONTACT = 0.031  # m from the cube's centre to the ee's when the fingers touch it
FRICTION = 0.25  # cube-table (the mu in the slide's v^2 / (2 mu g))
STOP_SHORT = 0.02  # m: a sliding cube that would stop nearer the goal than this is left alone
DONE = 0.03  # m from the goal: lift away (the threshold is 0.05)


def scripted_action(obs: jax.Array) -> jax.Array:
    """Move behind the cube (seen from the goal), lower, push it to the goal: `[..., 3]`.

    Low and behind the cube, near the cube-goal line, it taps the cube along that
    line; while the cube slides it taps again only if the cube would stop short of the
    goal. Otherwise: low near the cube it first lifts straight up (so as not to knock
    it), then moves above the point behind the cube and lowers there. Once the cube is
    within 3 cm of the goal it lifts away.
    """
    ee, cube, goal = obs[..., 0:3], obs[..., 6:9], obs[..., 18:21]
    to_goal = (goal - cube)[..., :2]
    distance = jnp.linalg.norm(to_goal, axis=-1, keepdims=True)
    u = to_goal / jnp.maximum(distance, 1e-6)
    behind = cube[..., :2] - BEHIND * u
    offset = ee[..., :2] - behind
    along = jnp.sum(offset * u, axis=-1, keepdims=True)  # > 0: past the start point
    across = jnp.abs(offset[..., 0:1] * u[..., 1:2] - offset[..., 1:2] * u[..., 0:1])
    # low enough to push at the cube's middle (high, a push tips it over)
    low = ee[..., 2:3] < PUSH_HEIGHT + 0.007
    pushing = low & (across < 0.03) & (along > -0.04) & (along < 0.04)
    # PyBullet's motors (position gain 0.1 per 2 ms) move the ee at ~50/s x (target -
    # position): a target s past the cube's face kicks it at > 50 s m/s (soft contacts
    # rebound: up to twice that), and it slides on v^2 / (2 mu g). So tap it, in
    # proportion to what is left to go; while it slides, tap again only if it would
    # stop short, for what would be left (waiting for it to stop ran out of steps).
    velocity = obs[..., 12:14]
    speed = jnp.linalg.norm(velocity, axis=-1, keepdims=True)
    heading = jnp.sum(velocity * u, axis=-1, keepdims=True) / jnp.maximum(speed, 1e-6)
    short = distance - heading * speed**2 / (2 * FRICTION * 9.81)
    wait = (speed > 0.03) & (short < STOP_SHORT)
    step = jnp.where(wait, 0.0, jnp.clip(TAP_GAIN * jnp.maximum(short, 0.0), 0.0, PUSH_STEP))
    # from where the fingers touch the cube (their 1 cm half-width plus its 2 cm)
    push_xy = cube[..., :2] + (step - CONTACT) * u
    near_cube = jnp.linalg.norm(ee[..., :2] - cube[..., :2], axis=-1, keepdims=True) < 0.08
    lift = ~pushing & near_cube & (ee[..., 2:3] < CLEAR_HEIGHT - 0.02)
    above = jnp.linalg.norm(offset, axis=-1, keepdims=True) < 0.01
    approach = jnp.concatenate([behind, jnp.where(above, PUSH_HEIGHT, CLEAR_HEIGHT)], axis=-1)
    up = jnp.concatenate([ee[..., :2], jnp.full_like(low, CLEAR_HEIGHT, ee.dtype)], axis=-1)
    push = jnp.concatenate([push_xy, jnp.full_like(low, PUSH_HEIGHT, ee.dtype)], axis=-1)
    target = jnp.where(pushing, push, jnp.where(lift & ~above, up, approach))
    # near enough: leave the cube alone, straight up (a nudge more often knocks it past)
    target = jnp.where(distance < DONE, up, target)
    move = target - ee
    # pushing, at most PUSH_STEP per step (the ee's speed at the cube follows from it)
    norm = jnp.maximum(jnp.linalg.norm(move, axis=-1, keepdims=True), 1e-6)
    scale = jnp.minimum(1.0, PUSH_STEP / norm)
    move = jnp.where(pushing, move * scale, move)
    # lowering: at most 3 cm per step, 1.5 cm near the table, else the arm overshoots
    # into it (and the fingers, pressed on the table, shoot the cube away)
    move = move.at[..., 2].max(jnp.where(ee[..., 2] < 0.05, -0.015, -0.03))
    return jnp.clip(move / 0.05, -1.0, 1.0)


STATE_FIELDS = ("qpos", "qvel", "ctrl", "qacc_warmstart")


def c_scripted_states(env, start: np.ndarray, goal: np.ndarray) -> dict:
    """Every MuJoCo step's state of a scripted episode from rest at `start` (`start_of`),
    stepped by C MuJoCo (float64) on the env's MjModel, the control computed by the
    env's own JAX functions: qpos, qvel, ctrl (the hand's motor forces for the coming
    step) and the solver's warm start, `[T x substeps, ...]`."""
    policy = jax.jit(scripted_action)

    def act(obs, _):
        return policy(jax_float(obs))

    return run_c_episode(CSim(env), start, goal, act, STATE_FIELDS)[2]


def one_step_errors(env, states: dict, goal: np.ndarray) -> dict:
    """From each state, one mj_step (C) and one mjx.step (in JAX's precision): the
    largest differences of the cube's position and of the hand's (m) after it, one per
    state."""
    error = one_step_qpos_errors(env, states, STATE_FIELDS, goal)
    start = env._object_qpos
    return {"cube": error[:, start : start + 3].max(-1), "hand": error[:, HAND].max(-1)}


def c_episode(env, start: np.ndarray, goal: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Observations `[T + 1, 21]` of the episode from rest at `start` under these
    actions `[T, 3]`, the physics stepped by C MuJoCo (float64) on the env's MjModel and
    the control computed by the env's own JAX functions, in JAX's precision."""
    return run_c_episode(CSim(env), start, goal, lambda _, t: actions[t])[0]
