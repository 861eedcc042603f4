"""The object tasks' (push, slide, pick and place) episodes: a scripted policy's MJX
rollout, episodes and single steps in C MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from envs.panda import NEUTRAL
from mjxher.core.rollout import rollout_from


def resting_cube_motion(obs0, obs, ee, cube, rest_z: float) -> tuple[float, float, int]:
    """How far each cube sank below `rest_z` and drifted in xy, over the steps before
    the ee first came below 8 cm (fingertips 7 mm lower: above any upright cube's top
    at 4 cm): the largest over the batch, (sink, drift) m, and the steps counted."""
    high = np.cumprod(obs[:, :, ee][..., 2] > 0.08, axis=1).astype(bool)
    z, xy = obs[:, :, cube][..., 2], obs[:, :, cube][..., :2]
    sink = np.where(high, rest_z - z, -np.inf).max()
    drift = np.where(high, np.linalg.norm(xy - obs0[:, None, cube][..., :2], axis=-1), 0.0)
    return sink, drift.max(), int(high.sum())


def jax_float(a) -> np.ndarray:
    """`a` in JAX's precision (float64 with x64 on, else float32), as numpy: a jitted
    function takes it as it is (jnp.asarray costs 0.1 ms a call, C episodes make 10^5)."""
    return np.asarray(a, jax.dtypes.canonicalize_dtype(np.float64))


def scripted_rollout(env, policy, keys, timed=False) -> tuple[np.ndarray, ...]:
    """A scripted policy over a batch of episodes from resets of `keys`, one compiled
    program (`rollout_from`): reset observations, the observations after each step `[B,
    T, obs]`, the actions `[B, T, act]`. `policy(obs)`, or with `timed` `policy(obs, t)`
    at step `t`."""

    def episodes(keys):
        act = policy if timed else lambda obs, _: policy(obs)
        state = jax.vmap(env.reset)(keys)
        _, obs, actions = rollout_from(env, act, state, jnp.arange(env.episode_length))
        return obs[:, 0], obs[:, 1:], actions

    return tuple(np.asarray(x) for x in jax.jit(episodes)(keys))


def start_of(env, object_pos, fingers=None) -> np.ndarray:
    """A reset's state as one vector: the model's qpos, then its userdata (the arm's joint
    angles and speeds), the arm at its neutral pose and the object at `object_pos`."""
    extra = () if fingers is None else (jnp.asarray(fingers),)
    qpos, userdata = jax.jit(env.start_state)(jnp.asarray(NEUTRAL), jnp.asarray(object_pos), *extra)
    return np.concatenate([qpos, userdata]).astype(np.float64)


class CSim:
    """An episode's physics in C MuJoCo (float64) on the env's MjModel, the control
    computed by the env's own JAX functions in JAX's precision: an action's plan (the
    closed-form arm's env step and the hand's targets, `env._plan`) once per env step,
    each MuJoCo step's inputs (`env._inputs`: the motors' forces, a task's applied forces
    and mocaps) from C's state before it."""

    def __init__(self, env):
        self.env, self.m = env, env.mj_model
        self.d = mujoco.MjData(self.m)
        self._observe = jax.jit(env._observation_of)
        self._plan = jax.jit(env._plan)
        self._mocap = jax.jit(env._mocap_positions)

        def inputs(qpos, qvel, mocap, target):
            data = mjx.make_data(env.model).replace(qpos=qpos, qvel=qvel, mocap_pos=mocap)
            data = env._inputs(data, target)
            return data.ctrl, data.xfrc_applied, data.mocap_pos

        self._inputs = jax.jit(inputs)

    def reset(self, start: np.ndarray, goal: np.ndarray):
        """At rest at `start` (qpos, then userdata: `start_of`), the goal's mocap at `goal`
        and the others where the env's reset puts them."""
        m, x = self.m, jax_float
        self.d = mujoco.MjData(m)
        self.d.qpos[:], self.d.userdata[:] = start[: m.nq], start[m.nq :]
        self.d.mocap_pos[:] = np.asarray(self._mocap(x(self.d.qpos), x(goal)))
        mujoco.mj_forward(m, self.d)

    def obs(self) -> np.ndarray:
        d, x = self.d, jax_float
        return np.asarray(self._observe(x(d.qpos), x(d.qvel), x(d.mocap_pos[0])))

    def step(self, action, record=None):
        """One env step (frame_skip MuJoCo steps); `record`: a dict of lists that
        gets each MuJoCo step's state of those mjData fields (the inputs set) before it."""
        d, x = self.d, jax_float
        userdata, targets = self._plan(x(d.qpos), x(d.qvel), x(d.userdata), x(action))
        d.userdata[:] = userdata
        leaves, tree = jax.tree.flatten(targets)
        leaves = [np.asarray(leaf) for leaf in leaves]
        for j in range(self.env.frame_skip):
            target = jax.tree.unflatten(tree, [leaf[j] for leaf in leaves])
            ctrl, applied, mocap = self._inputs(x(d.qpos), x(d.qvel), x(d.mocap_pos), target)
            d.ctrl[:], d.xfrc_applied[:], d.mocap_pos[:] = ctrl, applied, mocap
            if record is not None:
                for name, values in record.items():
                    values.append(getattr(d, name).copy())
            self.substep()

    def substep(self):
        """One MuJoCo step in C (a subclass may read the solver's statistics after it)."""
        mujoco.mj_step(self.m, self.d)


def run_c_episode(sim: CSim, start: np.ndarray, goal: np.ndarray, act, fields=()):
    """An episode from rest at `start` (`start_of`) in `sim`, `act(obs, t)` giving step
    `t`'s action: observations `[T + 1, obs]`, actions `[T, act]`, and every MuJoCo
    step's state of these mjData `fields` before its step `[T x substeps, ...]`."""
    sim.reset(start, goal)
    states = {name: [] for name in fields}
    out, taken = [sim.obs()], []
    for t in range(sim.env.episode_length):
        action = act(out[-1], t)
        taken.append(np.asarray(action))
        sim.step(action, states)
        out.append(sim.obs())
    return np.stack(out), np.stack(taken), {k: np.stack(v) for k, v in states.items()}


# Vmapped MJX steps here go in chunks of CHUNK states: one compiled program for any
# number of states.
CHUNK = 32


def in_chunks(fn, arrays: list[np.ndarray]) -> list[np.ndarray]:
    """`fn` (jitted, vmapped) over `arrays` (`[N, ...]` each) CHUNK rows at a time, the
    last chunk padded: one compiled program for any N. Its outputs, numpy `[N, ...]`."""
    n, out = len(arrays[0]), []
    for start in range(0, n, CHUNK):
        chunk = [a[start : start + CHUNK] for a in arrays]
        pad = CHUNK - len(chunk[0])
        chunk = [jax_float(np.concatenate([a, np.repeat(a[-1:], pad, 0)])) for a in chunk]
        out.append([np.asarray(x)[: CHUNK - pad] for x in jax.tree.leaves(fn(*chunk))])
    return [np.concatenate(parts) for parts in zip(*out, strict=True)]


def one_step_qpos_errors(env, states: dict, fields, goal=None) -> np.ndarray:
    """From each recorded state (these mjData `fields`, `[N, ...]` each), one mj_step (C)
    and one mjx.step (in JAX's precision): |MJX - C| of qpos after it `[N, nq]`. `goal`:
    the goal's mocap position in every state, where `fields` leave mocap_pos out."""
    m = env.mj_model
    d = mujoco.MjData(m)
    c_qpos = []
    for i in range(len(states["qpos"])):
        for name in fields:
            getattr(d, name)[:] = states[name][i]
        if goal is not None:
            d.mocap_pos[0] = goal
        mujoco.mj_step(m, d)
        c_qpos.append(d.qpos.copy())

    def mjx_step(*values):
        goal_mocap = {} if goal is None else {"mocap_pos": jax_float(goal)[None]}
        data = mjx.make_data(env.model).replace(
            **dict(zip(fields, values, strict=True)), **goal_mocap
        )
        return mjx.step(env.model, data).qpos

    batch = [np.stack(states[k]) for k in fields]
    (mjx_qpos,) = in_chunks(jax.jit(jax.vmap(mjx_step)), batch)
    return np.abs(mjx_qpos - np.stack(c_qpos))


# An env step's state as MJX's env.step reads it: it recomputes ctrl (and slide's applied
# forces and table plane) in each MuJoCo step from these; userdata is the arm's state.
ENV_STEP_FIELDS = ("qpos", "qvel", "qacc_warmstart", "mocap_pos", "userdata")


def c_env_steps(sim: CSim, start: np.ndarray, goal: np.ndarray, act) -> tuple[dict, np.ndarray]:
    """An episode from rest at `start` in `sim`, `act(obs, t)` giving step `t`'s action:
    the state (ENV_STEP_FIELDS) at each env step's start and at the episode's end, `[T +
    1, ...]` each, with the observations `obs` `[T + 1, obs]`; the actions `[T, act]`."""
    sim.reset(start, goal)
    states = {name: [] for name in (*ENV_STEP_FIELDS, "obs")}
    taken = []
    for t in range(sim.env.episode_length + 1):
        for name in ENV_STEP_FIELDS:
            states[name].append(getattr(sim.d, name).copy())
        states["obs"].append(sim.obs())
        if t < sim.env.episode_length:
            taken.append(np.asarray(act(states["obs"][-1], t)))
            sim.step(taken[-1])
    return {k: np.stack(v) for k, v in states.items()}, np.stack(taken)


class MjxEnvSteps:
    """The env's own step (`env.step`: the arm's plan, then its MJX steps) in MJX from
    states given as ENV_STEP_FIELDS arrays, vmapped, in chunks (`in_chunks`)."""

    def __init__(self, env):
        self.env = env
        zero = jnp.zeros(())

        def step(qpos, qvel, warmstart, mocap, userdata, action):
            data = mjx.make_data(env.model).replace(
                qpos=qpos, qvel=qvel, qacc_warmstart=warmstart, mocap_pos=mocap, userdata=userdata
            )
            obs = jnp.zeros(env.observation_size, qpos.dtype)
            out = env.step(State(data, obs, zero, zero, {}, {}), action).pipeline_state
            return out.qpos, out.qvel, out.qacc_warmstart, out.mocap_pos, out.userdata

        self._step = jax.jit(jax.vmap(step))
        self._observe = jax.jit(jax.vmap(lambda q, v, m: env._observation_of(q, v, m[0])))

    def __call__(self, states: dict, actions: np.ndarray) -> dict:
        """One env step from each state (`[N, ...]` arrays) under its action `[N, act]`:
        the states after it (ENV_STEP_FIELDS and `obs`), numpy `[N, ...]`."""
        inputs = [np.asarray(states[k]) for k in ENV_STEP_FIELDS] + [np.asarray(actions)]
        out = in_chunks(self._step, inputs)
        after = dict(zip(ENV_STEP_FIELDS, out, strict=True))
        after["obs"] = self.observe(after)
        return after

    def observe(self, states: dict) -> np.ndarray:
        """The observations of states (ENV_STEP_FIELDS arrays) `[N, obs]`."""
        fields = ("qpos", "qvel", "mocap_pos")
        return np.asarray(self._observe(*(jax_float(states[k]) for k in fields)))
