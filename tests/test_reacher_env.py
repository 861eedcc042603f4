"""The Reacher (MJX, and in closed form) against Gymnasium's Reacher-v5 trajectories,
and its goal interface."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fresh_process import run_script
from reacher_reference import EPISODES, REFERENCES, load_references

from envs import goals
from envs.reacher import MODEL_PATH

PARITY_SCRIPT = """
import json, sys
import jax, jax.numpy as jnp, numpy as np
from envs import make_env
files = [np.load(path) for path in sys.argv[2:]]
ref = {k: np.concatenate([f[k] for f in files]) for k in ("qpos0", "qvel0", "actions",
       "observations", "fingertip_xy")}
env = make_env(sys.argv[1])
dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
def episode(qpos, qvel, actions):
    state = env.reset_to(qpos, qvel)
    def step(state, action):
        state = env.step(state, action)
        return state, (state.obs, env.fingertip(state))
    _, (obs, fingertip) = jax.lax.scan(step, state, actions)
    return jnp.concatenate([state.obs[None], obs]), fingertip
obs, fingertip = jax.jit(jax.vmap(episode))(
    *(jnp.asarray(ref[name], dtype) for name in ("qpos0", "qvel0", "actions")))
print(json.dumps({
    "episodes": len(ref["qpos0"]),
    "obs": float(np.abs(np.asarray(obs) - ref["observations"]).max()),
    "fingertip": float(np.abs(np.asarray(fingertip) - ref["fingertip_xy"]).max()),
}))
"""


def parity_errors(env_name: str, x64: bool) -> dict:
    """All 576 episodes as one vmapped program: one compile."""
    errors = run_script(PARITY_SCRIPT, env_name, *REFERENCES, JAX_ENABLE_X64="1" if x64 else "0")
    assert errors["episodes"] == EPISODES
    return errors


# MJX's float64 run is slow: its float32 twin below (what training runs) and the closed
# form's float64 run here stay in
@pytest.mark.parametrize(
    "env_name", [pytest.param("reacher", marks=pytest.mark.slow), "reacher-analytic"]
)
def test_observations_match_gymnasium_reacher_v5(env_name):
    """Every step of the 576 reference episodes in float64 (the model's own precision):
    within the reference's own solver tolerance (its warm-started solver stops up to
    4.4e-7 rad/s short of the exact constraint solution that both envs compute)."""
    errors = parity_errors(env_name, x64=True)
    print("float64 max errors", errors)
    assert errors["obs"] < 1e-6 and errors["fingertip"] < 1e-7


@pytest.mark.parametrize(
    "env_name", [pytest.param("reacher", marks=pytest.mark.long), "reacher-analytic"]
)  # the MJX Reacher's own float32 episode compiles for a minute; its reset and goals stay
def test_observations_float32_stay_close(env_name):
    """Training runs in float32: over the 576 episodes the velocities (up to 43 rad/s)
    drift most, by ~2e-4, the fingertip by ~5e-6 m. With MuJoCo's warm-started solver
    MJX left the reference at joint1's limit by 2.8e-3 and 2.0e-4 m."""
    errors = parity_errors(env_name, x64=False)
    print("float32 max errors", errors)
    assert errors["obs"] < 5e-4 and errors["fingertip"] < 2e-5


def c_model(solver: tuple | None = None):
    """Our MJCF in MuJoCo's C library; `solver` = (iterations, line-search steps, warm
    start, tolerance) replaces the MJCF's own settings."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    if solver is not None:
        iterations, ls_iterations, warmstart, tolerance = solver
        model.opt.iterations, model.opt.ls_iterations = iterations, ls_iterations
        model.opt.tolerance = tolerance
        flag = int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
        model.opt.disableflags = (
            model.opt.disableflags & ~flag if warmstart else model.opt.disableflags | flag
        )
    return model


# What Gymnasium's Reacher-v5 runs: MuJoCo's defaults.
MUJOCO_DEFAULT = (100, 50, True, 1e-8)
# The exact constraint solution: MuJoCo's solver iterated until nothing improves.
EXACT = (100, 50, False, 0.0)


def mujoco_c_errors(frame_skip: int, solver: tuple | None):
    """Our MJCF stepped by MuJoCo's C library from the reference starts and actions:
    the max observation error and max dense-reward error over all episodes."""
    import mujoco

    ref = load_references()
    model = c_model(solver)
    data = mujoco.MjData(model)
    fingertip = model.body("fingertip").id
    obs_error = reward_error = 0.0
    for episode in range(len(ref["qpos0"])):
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = ref["qpos0"][episode], ref["qvel0"][episode]
        for t, action in enumerate(ref["actions"][episode]):
            data.ctrl[:] = action
            for _ in range(frame_skip):
                mujoco.mj_step(model, data)
            tip = data.xpos[fingertip, :2]
            obs = np.concatenate([np.cos(data.qpos[:2]), np.sin(data.qpos[:2]), data.qpos[2:],
                                  data.qvel[:2], tip - data.qpos[2:]])  # fmt: skip
            reward = -np.linalg.norm(tip - data.qpos[2:]) - np.sum(action**2)
            obs_error = max(obs_error, np.abs(obs - ref["observations"][episode, t + 1]).max())
            reward_error = max(reward_error, abs(reward - ref["dense_reward"][episode, t]))
    return obs_error, reward_error


@pytest.mark.parametrize("solver, tolerance", [(None, 1e-6), (MUJOCO_DEFAULT, 1e-12)])
def test_mjcf_in_mujoco_c_reproduces_the_reference_and_its_dense_reward(reacher, solver, tolerance):
    """Our MJCF stepped by MuJoCo's C library: the model itself, apart from MJX.

    With MuJoCo's default solver settings (those of the reference) it matches to
    rounding; with the MJCF's own, to the reference solver's tolerance. Also pins what
    the reference's dense reward is: -|fingertip - target| - |a|^2 with the fingertip
    after the step.
    """
    obs_error, reward_error = mujoco_c_errors(reacher.frame_skip, solver)
    print(f"MuJoCo C max errors: observations {obs_error:.1e}, dense reward {reward_error:.1e}")
    assert obs_error < tolerance and reward_error < tolerance


@pytest.fixture(scope="module")
def limit_states():
    """Every MuJoCo step of the reference episodes that starts with joint1 past its
    limit, as MuJoCo's defaults (Gymnasium's) reach it: qpos, qvel, ctrl and the warm
    start (the previous step's acceleration), rounded to float32; and the exact
    accelerations (C, float64) at those rounded states."""
    import mujoco

    ref = load_references()
    simulator, exact = c_model(MUJOCO_DEFAULT), c_model(EXACT)
    data, probe = mujoco.MjData(simulator), mujoco.MjData(exact)
    states = []
    for episode in range(len(ref["qpos0"])):
        mujoco.mj_resetData(simulator, data)
        data.qpos[:], data.qvel[:] = ref["qpos0"][episode], ref["qvel0"][episode]
        for action in np.repeat(ref["actions"][episode], 2, axis=0):
            data.ctrl[:] = action
            if abs(data.qpos[1]) > 3:
                states.append(
                    np.concatenate([data.qpos, data.qvel, data.ctrl, data.qacc_warmstart])
                )
            mujoco.mj_step(simulator, data)
    states = np.array(states).astype(np.float32)
    qacc = []
    for state in states.astype(np.float64):
        probe.qpos[:], probe.qvel[:], probe.ctrl[:] = state[:4], state[4:8], state[8:10]
        mujoco.mj_forward(exact, probe)
        qacc.append(probe.qacc[:2].copy())
    return states, np.array(qacc)


def acceleration_errors(model, states) -> np.ndarray:
    """|qacc - exact| of both arm joints, per state, with MJX in float32."""
    from mujoco import mjx

    states, exact = states
    mjx_model = mjx.put_model(model)

    def forward(state):
        data = mjx.make_data(mjx_model).replace(
            qpos=state[:4], qvel=state[4:8], ctrl=state[8:10], qacc_warmstart=state[10:14]
        )
        return mjx.forward(mjx_model, data).qacc[:2]

    return np.abs(np.asarray(jax.jit(jax.vmap(forward))(jnp.asarray(states))) - exact)


def test_one_newton_step_from_the_unconstrained_acceleration_is_exact(limit_states):
    """Why the MJCF runs 1 iteration, no line-search steps and no warm start: with one
    scalar constraint, the limit is active at the unconstrained acceleration exactly
    where it is at the solution, so MuJoCo's first Newton step is the solution.
    From a warm start (the previous step's acceleration), 1 iteration is not enough."""
    import mujoco

    states, exact = limit_states
    worst = {}
    for name, solver in (("mjcf", None), ("warm start, 1 iteration", (1, 50, True, 1e-8))):
        model = c_model(solver)
        data = mujoco.MjData(model)
        error = 0.0
        for state, qacc in zip(states.astype(np.float64), exact, strict=True):
            data.qpos[:], data.qvel[:], data.ctrl[:] = state[:4], state[4:8], state[8:10]
            data.qacc_warmstart[:] = state[10:14]
            mujoco.mj_forward(model, data)
            error = max(
                error, float(np.max(np.abs(data.qacc[:2] - qacc) / np.maximum(1, np.abs(qacc))))
            )
        worst[name] = error
    print(f"{len(states)} limit states, max relative acceleration error {worst}")
    assert len(states) > 10_000
    assert worst["mjcf"] < 1e-12 and worst["warm start, 1 iteration"] > 1e-2


@pytest.mark.long  # compiles MJX's solver per iteration cap
def test_mjx_float32_solves_the_limit_as_precisely_as_float32_allows(reacher, limit_states):
    """Where MJX's float32 step lost the reference: at joint1's limit, started from the
    warm start, its first Newton step stops at the minimum along a line through the
    wrong active set; the next step's cost decrease is below the cost's float32
    rounding, so MJX rejects it (whatever the iterations), leaving the shoulder's
    acceleration off by up to 0.7 rad/s^2. Without a warm start: one exact step."""
    scale = np.maximum(1.0, np.abs(limit_states[1]))  # relative, absolute below 1 rad/s^2
    ours = acceleration_errors(reacher.mj_model, limit_states)
    warm = acceleration_errors(c_model(MUJOCO_DEFAULT), limit_states)
    print(f"float32 MJX at {len(scale)} limit states, max relative acceleration error: "
          f"ours {(ours / scale).max():.1e}, MuJoCo's defaults {(warm / scale).max():.1e}; "
          f"shoulder {ours[:, 0].max():.1e} and {warm[:, 0].max():.2f} rad/s^2")  # fmt: skip
    assert (ours / scale).max() < 5e-4 and ours[:, 0].max() < 1e-3
    assert (warm / scale).max() > 2e-3 and warm[:, 0].max() > 0.1


def test_reset_draws_targets_uniformly_on_the_disc(reacher):
    states = jax.jit(jax.vmap(reacher.reset))(jax.random.split(jax.random.PRNGKey(0), 20_000))
    target = np.asarray(reacher.desired_goal(states.obs))
    radius = np.linalg.norm(target, axis=-1)
    assert radius.max() < 0.2
    # Uniform on the disc: P(r < x) = (x / 0.2)^2.
    for x in (0.05, 0.1, 0.15):
        assert abs((radius < x).mean() - (x / 0.2) ** 2) < 0.015
    qpos = np.asarray(states.pipeline_state.qpos)
    qvel = np.asarray(states.pipeline_state.qvel)
    assert np.abs(qpos[:, :2]).max() <= 0.1 and np.abs(qvel[:, :2]).max() <= 0.005
    np.testing.assert_array_equal(qvel[:, 2:], 0)


def test_goal_interface_follows_listing_2(reacher):
    obs = jax.jit(reacher.reset)(jax.random.PRNGKey(3)).obs  # eager MJX: many small compiles
    goal = jnp.array([0.05, -0.12])
    moved = reacher.replace_goal(obs, goal)
    np.testing.assert_allclose(reacher.desired_goal(moved), goal)
    np.testing.assert_allclose(reacher.achieved_goal(moved), reacher.achieved_goal(obs), atol=1e-7)
    np.testing.assert_array_equal(moved[:4], obs[:4])
    np.testing.assert_array_equal(moved[6:8], obs[6:8])


def test_rewards(reacher):
    achieved = jnp.array([[0.0, 0.0], [0.0, 0.0]])
    desired = jnp.array([[0.01, 0.0], [0.02, 0.0]])
    np.testing.assert_array_equal(reacher.task_reward(achieved, desired), [0.0, -1.0])
    np.testing.assert_array_equal(goals.reward(achieved, desired, 0.015), [0.0, -1.0])
    np.testing.assert_array_equal(goals.reward(achieved, desired, 0.05), [0.0, 0.0])
    dense = goals.reward(achieved, desired, 0.015, dense=True)
    np.testing.assert_allclose(dense, [-0.01, -0.02])
    # a traced flag (one per vmapped run) picks the reward
    flags = jnp.array([True, False])
    traced = jax.vmap(goals.reward, (0, 0, None, 0))(achieved, desired, 0.015, flags)
    np.testing.assert_allclose(traced, [-0.01, -1.0])


def test_unknown_env_is_refused_and_an_env_takes_no_training_settings():
    from envs import make_env

    with pytest.raises(ValueError, match="unknown env"):
        make_env("hopper")
    with pytest.raises(TypeError):  # reward and threshold are the run's (envs.goals)
        make_env("reacher", reward_type="dense")


def test_mjx_step_has_no_solver_loop(reacher):
    """Each solver iteration and line-search step is a loop or a conditional in MJX, a
    host round trip on a GPU: the MJCF's settings leave MJX's step without either."""
    import mujoco

    opt = mujoco.MjModel.from_xml_path(str(MODEL_PATH)).opt
    assert opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART
    assert (opt.iterations, opt.ls_iterations) == (1, 0)
    state = jax.eval_shape(reacher.reset, jax.random.PRNGKey(0))
    action = jax.ShapeDtypeStruct((2,), jnp.float32)
    program = jax.jit(reacher.step).lower(state, action).as_text()
    assert "stablehlo.while" not in program
