"""The object tasks' (push, slide, pick and place) episodes: a scripted policy's MJX
rollout, episodes and single steps in C MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs.panda import XLA_CPU_OPTIONS
from envs.panda_push import N_ARM


def resting_cube_motion(obs0, obs, ee, cube, rest_z: float) -> tuple[float, float, int]:
    """How far each cube sank below `rest_z` and drifted in xy, over the steps before
    the ee first came below 8 cm (fingertips 7 mm lower: above any upright cube's top
    at 4 cm): the largest over the batch, (sink, drift) m, and the steps counted."""
    high = np.cumprod(obs[:, :, ee][..., 2] > 0.08, axis=1).astype(bool)
    z, xy = obs[:, :, cube][..., 2], obs[:, :, cube][..., :2]
    sink = np.where(high, rest_z - z, -np.inf).max()
    drift = np.where(high, np.linalg.norm(xy - obs0[:, None, cube][..., :2], axis=-1), 0.0)
    return sink, drift.max(), int(high.sum())


def jit(fn):
    """jax.jit without XLA's new CPU fusion emitters (envs/panda.py says why)."""
    return jax.jit(fn, compiler_options=XLA_CPU_OPTIONS if jax.default_backend() == "cpu" else None)


def jax_float(a) -> jax.Array:
    """`a` in JAX's precision: float64 with x64 on, else float32."""
    return jnp.asarray(a, jnp.zeros(()).dtype)


def scripted_rollout(env, policy, keys, timed=False) -> tuple[np.ndarray, ...]:
    """A scripted policy over a batch of episodes, one compiled program: reset
    observations, the observations after each step `[B, T, obs]`, the actions `[B, T,
    act]`. `policy(obs)`, or with `timed` `policy(obs, t)` at step `t`."""

    def rollout(keys):
        state = jax.vmap(env.reset)(keys)

        def body(state, t):
            action = policy(state.obs, t) if timed else policy(state.obs)
            state = jax.vmap(env.step)(state, action)
            return state, (state.obs, action)

        steps = jnp.arange(env.episode_length) if timed else None
        _, (obs, actions) = jax.lax.scan(body, state, steps, env.episode_length)
        return state.obs, jnp.swapaxes(obs, 0, 1), jnp.swapaxes(actions, 0, 1)

    return tuple(np.asarray(x) for x in jit(rollout)(keys))


class CSim:
    """An episode's physics in C MuJoCo (float64) on the env's MjModel, the control
    computed by the env's own JAX functions in JAX's precision: an action sets the
    arm's joint targets, each 2 ms step's ctrl is the motors' torques toward them. A
    task's subclass changes `targets` and `set_inputs` where its control differs."""

    def __init__(self, env):
        self.env, self.m = env, env.mj_model
        self.d = mujoco.MjData(self.m)
        self._observe = jit(env._observation_of)
        self._joint_targets, self._torques = jit(env._joint_targets), jit(env._motor_torques)

    def reset(self, qpos: np.ndarray, goal: np.ndarray):
        """At rest at `qpos`, the goal's mocap at `goal`."""
        self.d = mujoco.MjData(self.m)
        self.d.qpos[:], self.d.mocap_pos[0] = qpos, goal
        self.place_scene()
        mujoco.mj_forward(self.m, self.d)

    def place_scene(self):
        """What else the env sets at a reset, before the forward pass (none here)."""

    def obs(self) -> np.ndarray:
        d, x = self.d, jax_float
        return np.asarray(self._observe(x(d.qpos), x(d.qvel), x(d.mocap_pos[0])))

    def targets(self, action):
        """The step's targets for `action`: the arm's joint targets."""
        d, x = self.d, jax_float
        return self._joint_targets(x(d.qpos[:N_ARM]), x(d.qvel[:N_ARM]), x(action))

    def set_inputs(self, targets):
        """One 2 ms step's inputs toward `targets`: the motors' torques."""
        d, x = self.d, jax_float
        d.ctrl[:] = self._torques(x(d.qpos[:N_ARM]), x(d.qvel[:N_ARM]), targets)

    def step(self, action, record=None):
        """One env step (n_substeps 2 ms steps); `record`: a dict of lists that gets each
        2 ms step's state of those mjData fields (the inputs set) before its step."""
        targets = self.targets(action)
        for _ in range(self.env.n_substeps):
            self.set_inputs(targets)
            if record is not None:
                for name, values in record.items():
                    values.append(getattr(self.d, name).copy())
            self.substep()

    def substep(self):
        """One 2 ms step of C MuJoCo (a subclass may read the solver's statistics after it)."""
        mujoco.mj_step(self.m, self.d)


def run_c_episode(sim: CSim, qpos: np.ndarray, goal: np.ndarray, act, fields=()):
    """An episode from rest at `qpos` in `sim`, `act(obs, t)` giving step `t`'s action:
    observations `[T + 1, obs]`, actions `[T, act]`, and every 2 ms step's state of
    these mjData `fields` before its step `[T x substeps, ...]`."""
    sim.reset(qpos, goal)
    states = {name: [] for name in fields}
    out, taken = [sim.obs()], []
    for t in range(sim.env.episode_length):
        action = act(out[-1], t)
        taken.append(np.asarray(action))
        sim.step(action, states)
        out.append(sim.obs())
    return np.stack(out), np.stack(taken), {k: np.stack(v) for k, v in states.items()}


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

    batch = (jax_float(np.stack(states[k])) for k in fields)
    return np.abs(np.asarray(jit(jax.vmap(mjx_step))(*batch)) - np.stack(c_qpos))
