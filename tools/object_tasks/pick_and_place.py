"""PandaPickAndPlace: a scripted picker, and episodes stepped by C MuJoCo."""

import jax
import jax.numpy as jnp
import numpy as np

from envs.panda_pick_and_place import FINGERS
from envs.panda_push import HAND
from tools.object_tasks.episodes import CSim, jax_float, one_step_qpos_errors, run_c_episode

HOVER = 0.05  # m of the ee above the cube's centre before lowering (fingertips 7 mm below it)
NEAR_XY = 0.006  # m: the ee over the cube's centre, to lower onto it
AT_CUBE = 0.008  # m: the ee this close to the cube's centre, to close the fingers
HOLDING = (0.03, 0.045)  # m: fingers closed on the cube (0.04 wide, less the contacts' give)
# m: the cube's centre this close to the ee while held, in x and z; in y (the fingers'
# axis) up to 2.5 cm: both finger motors push at their 170 N limit, so fingers and
# cube slide together along it (one finger opens as the other closes)
IN_HAND = 0.015
IN_HAND_Y = 0.025
CARRY_STEP = 0.03  # m per step at most while carrying (faster, the cube lags behind)
CARRY_HEIGHT = 0.05  # m: the cube at least this high while far from the goal
LOWER_STEP = 0.015  # m per step at most when lowering (faster, the arm overshoots)


def scripted_action(obs: jax.Array) -> jax.Array:
    """Open, move above the cube, lower, close, then carry it to the goal: `[..., 4]`.

    Stateless, from the observation alone: with the cube between the fingers and the
    fingers closed on it, carry it (the ee moves by the cube's displacement to the goal,
    at most CARRY_STEP a step, lifted while far from the goal), squeezing; with the ee
    at the cube's centre and the fingers open, close them; elsewhere open them, go to
    HOVER over the cube and lower onto it.
    """
    ee, width, cube, goal = obs[..., 0:3], obs[..., 6:7], obs[..., 7:10], obs[..., 19:22]
    offset = ee - cube
    horizontal = jnp.linalg.norm(offset[..., :2], axis=-1, keepdims=True)
    over = horizontal < NEAR_XY
    at_cube = over & (jnp.abs(offset[..., 2:3]) < AT_CUBE)
    closed_on_cube = (width > HOLDING[0]) & (width < HOLDING[1])
    near = jnp.abs(offset) < jnp.array([IN_HAND, IN_HAND_Y, IN_HAND])
    in_hand = closed_on_cube & jnp.all(near, axis=-1, keepdims=True)
    # carry: lifted to CARRY_HEIGHT while more than 3 cm from the goal sideways
    to_goal = goal - cube
    far = jnp.linalg.norm(to_goal[..., :2], axis=-1, keepdims=True) > 0.03
    lift = jnp.maximum(CARRY_HEIGHT - cube[..., 2:3], to_goal[..., 2:3])
    carry = jnp.concatenate([to_goal[..., :2], jnp.where(far, lift, to_goal[..., 2:3])], axis=-1)
    norm = jnp.maximum(jnp.linalg.norm(carry, axis=-1, keepdims=True), 1e-6)
    carry = carry * jnp.minimum(1.0, CARRY_STEP / norm)
    # approach: above the cube, then down to its centre once over it; low beside the
    # cube, up first, so as not to knock it
    height = jnp.where(over, cube[..., 2:3], cube[..., 2:3] + HOVER)
    approach = jnp.concatenate([cube[..., :2], height], axis=-1) - ee
    beside = ~over & (horizontal < 0.05) & (offset[..., 2:3] < HOVER - 0.01)
    up = jnp.zeros_like(approach).at[..., 2].set(HOVER)
    approach = jnp.where(beside, up, approach).at[..., 2].max(-LOWER_STEP)
    move = jnp.where(in_hand, carry, jnp.where(at_cube, 0.0, approach))
    grip = jnp.where(at_cube | in_hand, -1.0, 1.0)
    return jnp.concatenate([jnp.clip(move / 0.05, -1.0, 1.0), grip], axis=-1)


STATE_FIELDS = ("qpos", "qvel", "ctrl", "qacc_warmstart")


def c_episode(env, start: np.ndarray, goal: np.ndarray, actions=None, states=None):
    """Observations `[T + 1, 22]` and actions `[T, 4]` of an episode from rest at `start`
    (`start_of`), the physics stepped by C MuJoCo (float64) on the env's MjModel, the control
    computed by the env's own JAX functions in JAX's precision: these `actions`, or the
    scripted picker's. `states`: a dict to fill with every MuJoCo step's state (qpos, qvel, ctrl,
    the solver's warm start) before its step."""
    policy = jax.jit(scripted_action)

    def act(obs, t):
        return np.clip(policy(jax_float(obs)) if actions is None else actions[t], -1.0, 1.0)

    fields = () if states is None else STATE_FIELDS
    obs, taken, recorded = run_c_episode(CSim(env), start, goal, act, fields)
    if states is not None:
        states.update(recorded)
    return obs, taken


def one_step_errors(env, states: dict, goal: np.ndarray) -> dict:
    """From each state, one mj_step (C) and one mjx.step (in JAX's precision): the
    largest differences after it of the cube's, the hand's and the fingers' positions
    (m), one per state."""
    error = one_step_qpos_errors(env, states, STATE_FIELDS, goal)
    start = env._object_qpos
    return {
        "cube": error[:, start : start + 3].max(-1),
        "hand": error[:, HAND].max(-1),
        "fingers": error[:, FINGERS].max(-1),
    }
