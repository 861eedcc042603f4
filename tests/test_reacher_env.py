"""The Reacher (MJX, and in closed form) against Gymnasium's Reacher-v5 trajectories,
and its goal interface."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fresh_process import run_script

from envs.reacher import MODEL_PATH

REFERENCE = Path(__file__).parent / "reference" / "reacher_v5_traj.npz"
PARITY_SCRIPT = """
import json, sys
import jax, jax.numpy as jnp, numpy as np
from envs import make_env
ref = np.load(sys.argv[1])
env = make_env(sys.argv[2])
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
    "obs": float(np.abs(np.asarray(obs) - ref["observations"]).max()),
    "fingertip": float(np.abs(np.asarray(fingertip) - ref["fingertip_xy"]).max()),
}))
"""


def parity_errors(env_name: str, x64: bool) -> dict:
    return run_script(PARITY_SCRIPT, REFERENCE, env_name, JAX_ENABLE_X64="1" if x64 else "0")


@pytest.mark.parametrize("env_name", ["reacher", "reacher-analytic"])
def test_observations_match_gymnasium_reacher_v5(env_name):
    """All 64 reference episodes, every step, in float64 (the model's own precision)."""
    errors = parity_errors(env_name, x64=True)
    print("float64 max errors", errors)
    assert errors["obs"] < 1e-4 and errors["fingertip"] < 1e-4


@pytest.mark.parametrize("env_name", ["reacher", "reacher-analytic"])
def test_observations_float32_stay_close(env_name):
    """Training runs in float32: velocities (up to 31 rad/s) drift most, by ~1e-4."""
    errors = parity_errors(env_name, x64=False)
    print("float32 max errors", errors)
    assert errors["obs"] < 2e-3 and errors["fingertip"] < 1e-4


def mujoco_c_errors(frame_skip: int, iterations: int | None, ls_iterations: int | None):
    """Our MJCF stepped by MuJoCo's C library from the reference starts and actions:
    each episode's max observation error and max dense-reward error. None keeps the
    MJCF's own solver setting."""
    import mujoco

    ref = np.load(REFERENCE)
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    if iterations is not None:
        model.opt.iterations = iterations
    if ls_iterations is not None:
        model.opt.ls_iterations = ls_iterations
    data = mujoco.MjData(model)
    fingertip = model.body("fingertip").id
    obs_errors, reward_errors = [], []
    for episode in range(len(ref["qpos0"])):
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = ref["qpos0"][episode], ref["qvel0"][episode]
        obs_error = reward_error = 0.0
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
        obs_errors.append(obs_error)
        reward_errors.append(reward_error)
    return np.array(obs_errors), np.array(reward_errors)


@pytest.mark.parametrize(
    "solver, iterations, tolerance",
    [("mjcf", (None, None), 1e-6), ("mujoco-default", (100, 50), 1e-12)],
)
def test_mjcf_in_mujoco_c_reproduces_the_reference_and_its_dense_reward(
    reacher, solver, iterations, tolerance
):
    """Our MJCF stepped by MuJoCo's C library: the model itself, apart from MJX.

    With MuJoCo's default solver settings (those of the reference) it matches to
    rounding; with the MJCF's own, to the solver's tolerance. Also pins what the reference's
    dense reward is: -|fingertip - target| - |a|^2 with the fingertip after the step.
    """
    obs_errors, reward_errors = mujoco_c_errors(reacher.frame_skip, *iterations)
    obs_error, reward_error = obs_errors.max(), reward_errors.max()
    print(f"MuJoCo C max errors: observations {obs_error:.1e}, dense reward {reward_error:.1e}")
    assert obs_error < tolerance and reward_error < tolerance


def assert_joint_limit_episodes_leave_the_reference(obs_errors, setting: str) -> None:
    """At least a quarter of the episodes (those driving into joint1's limit) end far
    from the reference."""
    diverged = int((obs_errors > 1e-3).sum())
    print(f"{setting}: {diverged} of {len(obs_errors)} episodes off by > 1e-3, "
          f"max error {obs_errors.max():.2f}")  # fmt: skip
    assert diverged >= len(obs_errors) // 4 and obs_errors.max() > 1.0


@pytest.mark.parametrize("ls_iterations", [1, 50])
def test_one_newton_iteration_is_not_enough(reacher, ls_iterations):
    """Why the MJCF keeps 2 solver iterations: with 1 (where MJX would drop its solver
    loop) the joint-limit episodes leave the reference, whatever the line search."""
    obs_errors, _ = mujoco_c_errors(reacher.frame_skip, 1, ls_iterations)
    setting = f"1 iteration, {ls_iterations} line-search steps"
    assert_joint_limit_episodes_leave_the_reference(obs_errors, setting)


@pytest.mark.parametrize("ls_iterations", [1, 2])
def test_mujoco_4_1_needs_three_line_search_steps(reacher, ls_iterations):
    """Why the MJCF says ls_iterations="3": from MuJoCo 4.1 on, C's line search with 1
    or 2 steps (at the MJCF's 2 iterations) leaves the reference on the joint-limit
    episodes. MuJoCo 4.0 matched with 1."""
    import mujoco

    if tuple(int(part) for part in mujoco.__version__.split(".")[:2]) < (4, 1):
        pytest.skip(f"MuJoCo {mujoco.__version__} predates 4.1's line search")
    obs_errors, _ = mujoco_c_errors(reacher.frame_skip, None, ls_iterations)
    setting = f"{ls_iterations} line-search steps"
    assert_joint_limit_episodes_leave_the_reference(obs_errors, setting)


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
    obs = reacher.reset(jax.random.PRNGKey(3)).obs
    goal = jnp.array([0.05, -0.12])
    moved = reacher.replace_goal(obs, goal)
    np.testing.assert_allclose(reacher.desired_goal(moved), goal)
    np.testing.assert_allclose(reacher.achieved_goal(moved), reacher.achieved_goal(obs), atol=1e-7)
    np.testing.assert_array_equal(moved[:4], obs[:4])
    np.testing.assert_array_equal(moved[6:8], obs[6:8])


def test_rewards(reacher):
    achieved = jnp.array([[0.0, 0.0], [0.0, 0.0]])
    desired = jnp.array([[0.01, 0.0], [0.02, 0.0]])
    np.testing.assert_array_equal(reacher.reward(achieved, desired), [0.0, -1.0])
    np.testing.assert_array_equal(reacher.reward(achieved, desired, 0.05), [0.0, 0.0])
    from envs import make_env

    dense = make_env("reacher", reward_type="dense")
    np.testing.assert_allclose(dense.reward(achieved, desired), [-0.01, -0.02])
    # a traced flag (one per vmapped run) picks the reward whatever the env's type
    flags = jnp.array([True, False])
    traced = jax.vmap(reacher.reward, (0, 0, None, 0))(achieved, desired, 0.015, flags)
    np.testing.assert_allclose(traced, [-0.01, -1.0])


def test_unknown_env_and_reward_are_refused():
    from envs import make_env

    with pytest.raises(ValueError, match="unknown env"):
        make_env("hopper")
    with pytest.raises(ValueError, match="reward_type"):
        make_env("reacher", reward_type="shaped")


def test_mjx_runs_one_line_search_step_where_the_mjcf_keeps_three(reacher):
    """Each MJX line-search step is a conditional, a host round trip on a GPU: the env
    lowers the MJCF's 3 (what MuJoCo C 4.1 needs) to the 1 that MJX needs."""
    import mujoco

    assert mujoco.MjModel.from_xml_path(str(MODEL_PATH)).opt.ls_iterations == 3
    assert int(reacher.model.opt.ls_iterations) == reacher.mjx_ls_iterations == 1
