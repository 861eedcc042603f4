"""Where an object task's env step goes: each part of its substeps timed on its own.

Each row is one compiled program: `substeps` repetitions (a fori_loop, as the env's
step) of MJX's forward pipeline cut after a stage, from the same batch of states (the
cube held against the closed fingers, so that their contacts are in the solve), so
that differences of rows give a part's time: collision, constraint setup, the solver,
the integration, and the arm's motor torques (the env's own JAX computation). A part
whose output the loop would not use is kept by folding a 1e-30 multiple of it into
qpos (XLA does not drop it).

    python benchmarks/solver_parts.py --env panda-push --batch 16
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import envs  # noqa: F401  (first: it keeps MJX's "Failed to import warp" line quiet)

# isort: split
import jax
import jax.numpy as jnp
import tyro
from mujoco import mjx
from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver

from benchmarks.common import time_compiled, write_results
from envs import make_env
from envs.panda_push import N_ARM
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    env: str = "panda-push"
    """An object task's env name."""
    batch: int = 16
    """Envs stepped in lockstep."""
    out: Path = Path("runs/benchmarks/solver_parts")
    """Output path stem (.json and .md are written)."""


def _smooth(m, d):
    for fn in (smooth.kinematics, smooth.com_pos, smooth.crb, smooth.factor_m):
        d = fn(m, d)
    return d


def _collision(m, d):
    return collision_driver.collision(m, _smooth(m, d))


def _constraint(m, d):
    return constraint.make_constraint(m, _collision(m, d))


def _no_solve(m, d):
    d = smooth.transmission(m, _constraint(m, d))
    d = forward.fwd_velocity(m, d)
    return forward.fwd_acceleration(m, forward.fwd_actuation(m, d))


def _solve(m, d):
    return solver.solve(m, _no_solve(m, d))


STAGES = {  # name: (m, d) -> what the stage leaves, a pytree of arrays
    "kinematics, inertia, factor_m": lambda m, d: _smooth(m, d)._impl.qLD,
    "+ collision": lambda m, d: _collision(m, d).contact.dist,
    "+ constraint setup": lambda m, d: _constraint(m, d)._impl.efc_J,
    "+ velocity, actuation, smooth acceleration": lambda m, d: _no_solve(m, d).qacc_smooth,
    "+ solver": lambda m, d: _solve(m, d).qacc,
}


def held_states(env, batch: int):
    """`batch` states at the arm's neutral pose, the cube against the closed fingers."""
    state = env.reset(jax.random.PRNGKey(0))
    data = state.pipeline_state
    ee = env._site_pose(data.qpos[:N_ARM])[0]
    start = env._object_qpos
    cube = ee + jnp.array([0.031, 0.0, 0.0])
    qpos = data.qpos.at[start : start + 3].set(cube)
    offsets = jnp.linspace(-0.004, 0.004, batch)
    return jax.vmap(lambda o: data.replace(qpos=qpos.at[start].add(o)))(offsets)


def make_loop(env, stage, n: int):
    m = env.model

    def substeps(data, ctrl):
        def body(_, d):
            d = d.replace(ctrl=ctrl)
            if stage == "mjx.step":
                return mjx.step(m, d)
            if stage == "motors":
                q, v = d.qpos[:N_ARM], d.qvel[:N_ARM]
                torques = env._motor_torques(q, v, q + 0.01)
                return d.replace(qpos=d.qpos.at[0].add(1e-30 * jnp.sum(torques)))
            out = STAGES[stage](m, d)
            total = sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(out))
            return d.replace(qpos=d.qpos.at[0].add(1e-30 * total))

        return jax.lax.fori_loop(0, n, body, data).qpos

    return jax.jit(jax.vmap(substeps))


def main(args: Args) -> None:
    env = make_env(args.env)
    data = jax.jit(lambda: held_states(env, args.batch))()
    ctrl = jnp.zeros((args.batch, env.mj_model.nu))
    rows, columns = [], ["part", "ms_per_env_step", "compile_s"]
    meta = {**provenance(), "env": args.env, "batch": args.batch, "substeps": env.n_substeps}
    for stage in [*STAGES, "mjx.step", "motors"]:
        start = time.perf_counter()
        loop = make_loop(env, stage, env.n_substeps)
        compiled = loop.lower(data, ctrl).compile()
        compile_s = time.perf_counter() - start
        seconds = time_compiled(compiled, data, ctrl)
        name = "arm motor torques (ours)" if stage == "motors" else stage
        rows.append({"part": name, "ms_per_env_step": 1e3 * seconds, "compile_s": compile_s})
        print(f"{name}: {1e3 * seconds:.2f} ms", flush=True)
        write_results(args.out, rows, columns, meta)


if __name__ == "__main__":
    main(tyro.cli(Args))
