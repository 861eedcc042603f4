"""PandaSlide: a scripted striker, and episodes stepped by C MuJoCo."""

import copy

import jax
import jax.numpy as jnp
import numpy as np

from envs.panda_push import HAND
from envs.panda_slide import DAMPING_K1, DAMPING_K2
from tools.object_tasks.episodes import CSim, one_step_qpos_errors, run_c_episode

FRICTION = 0.02  # puck-table: Bullet's product of the puck's 0.04 and the table's 0.5
G = 9.81
CONTACT = 0.0405  # m from the puck's centre to the fingers' capsule axis at contact
CAP_OFFSET = 0.0095  # the capsule's half length: its axis ends at world y +- this from the ee
GAP = 0.001  # m between the fingers and the puck before a strike
STRIKE_HEIGHT = 0.012  # ee z: the capsule's axis (3.3 mm above the ee) at the puck's middle
CLEAR_HEIGHT = 0.07  # above the puck (top at 0.03), the fingers 7 mm below the ee
# The puck's speed after a strike of s m (the ee target s ahead) from rest GAP behind
# it: calibrate_strike in C MuJoCo (float64), the mean of three strikes (0, -18 and 45
# degrees from x, from different puck positions); 0.05 m extrapolated. Over six poses
# a 3 cm strike gives 0.51 to 0.69 m/s: the arm's response differs with its pose.
STRIKE_S = (0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.05)
STRIKE_V = (0.0, 0.068, 0.177, 0.323, 0.459, 0.557, 0.663, 0.785, 0.902, 1.1)
STRIKE_TRAVEL = 0.026  # s: the puck's travel within the strike's step over its speed after it
# The striker waits at the strike point until the strike needs this speed: the later the
# strike, the less a speed error moves the puck's final position.
STRIKE_SPEED = 0.7
# The arm's response to a strike, its puck speed over STRIKE_V's, depends on the pose:
# weaker the farther the ee is from the arm's base (ARM_BASE, panda-gym's
# base_position) and the more the strike points away from it (presumably: the motors
# saturate, and near the edge of reach the IK's damping bounds the step). A
# least-squares fit of RESPONSE[0] + RESPONSE[1] r + RESPONSE[2] cos(angle), r the ee's
# distance from the base, over the first strikes of the earlier striker (one strike,
# 87% of the speed, then a top-up) in the test's 64 episodes (MJX float32): the ratio
# ran 0.52 to 1.09, the fit leaves 3.7% (std). Checked on 64 episodes of another key
# (docs/TASKS.md). Then times 1.16 for the hand model (the arm in closed form, the hand
# in MJX: its strikes are harder; 1.16 brings the puck's travel over the needed one to
# a median of 1.003 on the test's 64 episodes, from 1.19).
ARM_BASE = (-0.6, 0.0)
RESPONSE = (3.104, -1.716, -1.221)
RESPONSE_RANGE = (0.4, 1.3)  # bounds on the fit outside its data (0.52 to 1.09)


def slide_table(v_max=2.5, n_v=251, n_steps=60, substeps=20) -> tuple[np.ndarray, np.ndarray]:
    """Distance a free puck slides after n env steps `[n_v, n_steps + 1]` from each
    start speed `[n_v]`: friction mu g and Bullet's damping (K1 + K2 v) v, 2 ms steps."""
    speeds = np.linspace(0.0, v_max, n_v)
    v, x = speeds.copy(), np.zeros(n_v)
    out = [x.copy()]
    for _ in range(n_steps):
        for _ in range(substeps):
            a = FRICTION * G + (DAMPING_K1 + DAMPING_K2 * v) * v
            v_new = np.maximum(v - 0.002 * a, 0.0)
            x += 0.002 * v_new
            v = v_new
        out.append(x.copy())
    return speeds, np.stack(out, axis=1)


# float32 numpy, not jax arrays: importing this module starts no JAX backend
SPEEDS, SLID = (a.astype(np.float32) for a in slide_table())


def needed_speed(distance: jax.Array, steps_left: jax.Array) -> jax.Array:
    """The start speed at which a puck is at `distance` after `steps_left` steps, or
    stops there if it can in that time (the smaller of the two)."""
    column = jnp.take(SLID, jnp.clip(steps_left, 0, SLID.shape[1] - 1), axis=1)
    return jnp.interp(distance, column, SPEEDS)


def strike_distance(speed: jax.Array) -> jax.Array:
    """The strike (m of ee target ahead) that sends the puck off at `speed`."""
    return jnp.interp(speed, jnp.asarray(STRIKE_V), jnp.asarray(STRIKE_S))


def contact_normal(ee_xy: jax.Array, puck_xy: jax.Array) -> jax.Array:
    """The direction in which the fingers' capsule (its axis along world y, half length
    CAP_OFFSET, centred at the ee) pushes the puck: from the axis' nearest point."""
    nearest = ee_xy.at[..., 1].add(
        jnp.clip(puck_xy[..., 1] - ee_xy[..., 1], -CAP_OFFSET, CAP_OFFSET)
    )
    offset = puck_xy - nearest
    return offset / jnp.maximum(jnp.linalg.norm(offset, axis=-1, keepdims=True), 1e-6)


def _strike_point(obs: jax.Array):
    """Unit direction puck to goal `[..., 2]`, its distance `[..., 1]`, and where the ee
    stands to strike along it `[..., 2]`: the capsule's nearest axis point on the
    puck-goal line, CONTACT + GAP behind the puck's centre (the strike's direction is
    the contact normal)."""
    puck, goal = obs[..., 6:8], obs[..., 18:20]
    distance = jnp.linalg.norm(goal - puck, axis=-1, keepdims=True)
    u = (goal - puck) / jnp.maximum(distance, 1e-6)
    behind = puck - (CONTACT + GAP) * u
    return u, distance, behind.at[..., 1:2].add(-jnp.sign(u[..., 1:2]) * CAP_OFFSET)


def ready_to_strike(obs: jax.Array) -> jax.Array:
    """The ee still at the strike point and height, the puck at rest on the table."""
    _, _, behind = _strike_point(obs)
    error = jnp.linalg.norm(obs[..., 0:2] - behind, axis=-1, keepdims=True)
    low = jnp.abs(obs[..., 2:3] - STRIKE_HEIGHT) < 0.004
    ee_still = jnp.linalg.norm(obs[..., 3:6], axis=-1, keepdims=True) < 0.02
    puck_still = jnp.linalg.norm(obs[..., 12:15], axis=-1, keepdims=True) < 0.01
    return low & ee_still & puck_still & (error < 0.0015) & (obs[..., 8:9] < 0.016)


def strike_response(ee_xy: jax.Array, u: jax.Array) -> jax.Array:
    """The puck's speed after a strike from the ee at `ee_xy` along the unit `u`, over
    STRIKE_V's (which were measured at one pose): `[..., 1]`, RESPONSE's fit."""
    radial = ee_xy - jnp.asarray(ARM_BASE)
    r = jnp.linalg.norm(radial, axis=-1, keepdims=True)
    outward = jnp.sum(u * radial, axis=-1, keepdims=True) / r
    return jnp.clip(RESPONSE[0] + RESPONSE[1] * r + RESPONSE[2] * outward, *RESPONSE_RANGE)


def scripted_action(obs: jax.Array, t: jax.Array) -> jax.Array:
    """Move behind the puck (seen from the goal), lower, strike it toward the goal once,
    with the speed that brings it there by the episode's end (step `t` of 50), the
    strike scaled by the arm's response in that pose: `[..., 3]`. While the puck moves
    (or lies within 1.5 cm of the goal) the ee lifts away."""
    ee, puck = obs[..., 0:3], obs[..., 6:9]
    u, distance, behind = _strike_point(obs)
    error = jnp.linalg.norm(ee[..., :2] - behind, axis=-1, keepdims=True)
    moving = jnp.linalg.norm(obs[..., 12:14], axis=-1, keepdims=True) > 0.02
    # the strike: the speed for the steps left after this one, less what the puck
    # travels within the strike's own step
    steps_left = 49 - jnp.asarray(t)
    speed = needed_speed(distance[..., 0], steps_left)
    speed = needed_speed(distance[..., 0] - STRIKE_TRAVEL * speed, steps_left)[..., None]
    size = strike_distance(speed / strike_response(ee[..., :2], u))
    strike = jnp.concatenate([ee[..., :2] + size * u, jnp.full_like(distance, STRIKE_HEIGHT)], -1)
    # the approach: above the strike point, then down onto it; away from the puck low
    near_puck = jnp.linalg.norm(ee[..., :2] - puck[..., :2], axis=-1, keepdims=True) < 0.075
    above = error < 0.01
    height = jnp.where(above, STRIKE_HEIGHT, CLEAR_HEIGHT)
    height = jnp.where(near_puck | above, height, jnp.maximum(STRIKE_HEIGHT, 0.04))
    approach = jnp.concatenate([behind, height], axis=-1)
    up = jnp.concatenate([ee[..., :2], jnp.full_like(distance, CLEAR_HEIGHT)], axis=-1)
    # low by the puck but not above the strike point: up first, so as not to knock it
    lift = near_puck & ~above & (ee[..., 2:3] < CLEAR_HEIGHT - 0.03)
    late = needed_speed(distance[..., 0], steps_left - 1)[..., None] > STRIKE_SPEED
    strike_now = ready_to_strike(obs) & (late | (steps_left < 2))
    target = jnp.where(strike_now, strike, jnp.where(lift, up, approach))
    target = jnp.where(moving | (distance < 0.015), up, target)
    move = target - ee
    # lowering: at most 3 cm per step, 1.5 cm near the table (else the arm overshoots)
    move = move.at[..., 2].max(jnp.where(ee[..., 2] < 0.05, -0.015, -0.03))
    return jnp.clip(move / 0.05, -1.0, 1.0)


STATE_FIELDS = ("qpos", "qvel", "ctrl", "xfrc_applied", "mocap_pos", "qacc_warmstart")


def c_scripted_episode(env, start: np.ndarray, goal: np.ndarray, record=False):
    """The scripted striker's episode from rest at `start` in C MuJoCo: observations
    `[T + 1, 21]`, and with `record` every MuJoCo step's state `[T x 8, ...]` (for the
    striker's success in C: benchmarks/slide_scripted.py, about 30 s an episode)."""
    policy = jax.jit(scripted_action)

    def act(obs, t):
        return np.asarray(policy(jnp.asarray(obs), t))

    fields = STATE_FIELDS if record else ()
    obs, _, states = run_c_episode(CSim(env), start, goal, act, fields)
    return obs, states if record else None


def one_step_errors(env, states: dict) -> dict:
    """From each recorded state, one mj_step (C) and one mjx.step (in JAX's precision):
    the largest differences of the puck's position and the hand's (m)."""
    error = one_step_qpos_errors(env, states, STATE_FIELDS)
    start = env._object_qpos
    return {"puck": error[:, start : start + 3].max(-1), "hand": error[:, HAND].max(-1)}


def calibrate_strike(env, start, goal, strikes=STRIKE_S, settle=8):
    """The puck's speed and travel after one strike of each size (m), struck from where
    the scripted striker stands ready, `settle` steps after it first does, in the
    episode from `start` toward `goal` (the goal far enough that it waits there)."""
    sim, policy = CSim(env), jax.jit(scripted_action)
    sim.reset(start, goal)
    waited = 0
    for t in range(env.episode_length):
        obs = sim.obs()
        waited += int(ready_to_strike(jnp.asarray(obs))[0])
        if waited > settle:
            break
        sim.step(np.asarray(policy(jnp.asarray(obs), t)))
    ready = copy.deepcopy(sim.d)
    u = (obs[18:20] - obs[6:8]) / np.linalg.norm(obs[18:20] - obs[6:8])
    rows = []
    for s in strikes:
        sim.d = copy.deepcopy(ready)
        sim.step(np.array([*(s * u), 0.0]) / 0.05)
        after = sim.obs()
        rows.append((s, np.linalg.norm(after[12:14]), np.linalg.norm(after[6:8] - obs[6:8])))
    return t, rows
