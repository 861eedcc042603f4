"""PandaReach: kinematics against panda-gym's model, control, the goal interface."""

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script
from mujoco import mjx
from panda_gym_reference import panda_gym_motion

from envs import goals
from envs.panda import NEUTRAL, PandaReach
from envs.panda_analytic import PandaReachAnalytic

REFERENCE = Path(__file__).parent / "reference" / "panda_fk.npz"
NEUTRAL_EE = (0.0384, 0.0, 0.1974)  # TASKS.md, rounded to 0.1 mm
# The behavioural tests run on both: MJX, and the closed-form dynamics of the same MJCF.
ENVS = {"mjx": PandaReach, "closed-form": PandaReachAnalytic}


@pytest.fixture(scope="module")
def reference():
    data = np.load(REFERENCE)
    return data["joint_angles"], data["ee_position"]


@pytest.fixture(scope="module", params=list(ENVS))
def env_class(request):
    return ENVS[request.param]


@pytest.fixture(scope="module")
def env(env_class):
    return env_class()


@pytest.fixture(scope="module")
def mjx_env():
    """For the kinematics tests: the two envs share the FK."""
    return PandaReach()


def goal_of(state):
    """The goal in the pipeline state: MJX's mocap target, or the closed form's field."""
    data = state.pipeline_state
    return data.mocap_pos[0] if isinstance(data, mjx.Data) else data.goal


@pytest.fixture(scope="module")
def reset(env):
    return jax.jit(env.reset)


@pytest.fixture(scope="module")
def start(reset):
    return reset(jax.random.PRNGKey(0))


@pytest.fixture(scope="module")
def stepping():
    """For the stepping tests: the closed form, its reset and its compiled step. It is
    the MJX env's control code on the same model's equations, and test_panda_analytic
    pins its steps to MJX's (an MJX step compiled for over a minute on CI's two cores)."""
    env = PandaReachAnalytic()
    return env, jax.jit(env.reset)(jax.random.PRNGKey(0)), jax.jit(env.step)


def test_forward_kinematics_matches_panda_gym(mjx_env, reference):
    env, (joint_angles, ee) = mjx_env, reference
    err = np.linalg.norm(np.asarray(jax.jit(env.forward_kinematics)(joint_angles)) - ee, axis=-1)
    print(f"FK float32: max error {err.max():.2e} m over {len(err)} poses")
    assert err.max() < 1e-4  # measured 2.5e-7 m: float32 rounding only


def test_forward_kinematics_float64(reference):
    # The same jax FK with x64 on, in a fresh process (x64 is process-wide).
    code = (
        "import numpy as np, jax.numpy as jnp; from envs.panda import PandaReach; "
        f"d = np.load('{REFERENCE}'); "
        "p = PandaReach().forward_kinematics(jnp.asarray(d['joint_angles'])); "
        "assert p.dtype == jnp.float64; "
        "print(np.linalg.norm(np.asarray(p) - d['ee_position'], axis=-1).max())"
    )
    err = float(run_script(code, JAX_ENABLE_X64="1"))
    print(f"FK float64: max error {err:.2e} m")
    assert err < 1e-6  # measured 6.6e-8 m: the reference's own rounding


def test_mjx_and_c_kinematics_agree(mjx_env, reference):
    """The MJCF itself (C MuJoCo, float64) and MJX's kinematics give the same grasp site."""
    env, (joint_angles, ee) = mjx_env, reference
    m, d = env.mj_model, mujoco.MjData(env.mj_model)
    site = m.site("grasp").id
    c_pos = []
    for q in joint_angles:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        c_pos.append(d.site_xpos[site].copy())
    c_pos = np.array(c_pos)

    def mjx_site(q):
        return mjx.kinematics(env.model, mjx.make_data(env.model).replace(qpos=q)).site_xpos[site]

    mjx_pos = np.asarray(jax.jit(jax.vmap(mjx_site))(jnp.asarray(joint_angles, jnp.float32)))
    ours = np.asarray(env.forward_kinematics(joint_angles))
    c_err = np.linalg.norm(c_pos - ee, axis=-1).max()
    print(f"C MuJoCo vs panda-gym {c_err:.2e} m; MJX vs C {np.abs(mjx_pos - c_pos).max():.2e} m")
    assert c_err < 1e-6
    np.testing.assert_allclose(mjx_pos, c_pos, atol=1e-5)
    np.testing.assert_allclose(ours, c_pos, atol=1e-5)


def test_reset(env, start):
    data = start.pipeline_state
    np.testing.assert_allclose(data.qpos, NEUTRAL, atol=1e-6)
    np.testing.assert_allclose(env.ee_position(start), NEUTRAL_EE, atol=1e-4)
    assert start.obs.shape == (env.observation_size,) == (9,)
    np.testing.assert_array_equal(start.obs[3:6], 0.0)
    np.testing.assert_allclose(start.obs[:3], env.ee_position(start), atol=1e-6)
    np.testing.assert_array_equal(env.desired_goal(start.obs), goal_of(start))


def test_goal_distribution(env):
    goals = jax.jit(jax.vmap(lambda k: env.reset(k).obs[6:9]))(
        jax.random.split(jax.random.PRNGKey(1), 2000)
    )
    goals = np.asarray(goals)
    low, high = np.array(env.goal_low), np.array(env.goal_high)
    assert (goals >= low).all() and (goals <= high).all()
    np.testing.assert_allclose(goals.min(0), low, atol=0.01)
    np.testing.assert_allclose(goals.max(0), high, atol=0.01)
    np.testing.assert_allclose(goals.mean(0), (low + high) / 2, atol=0.01)


def test_zero_action_holds_the_pose(stepping):
    env, start, step = stepping
    state = start
    for _ in range(env.episode_length):
        state = step(state, jnp.zeros(3))
    drift = np.linalg.norm(env.ee_position(state) - env.ee_position(start))
    print(f"ee drift after 50 zero-action steps: {drift:.2e} m")
    # Measured 3.6e-3 m; panda-gym's 1.1e-3 m. In both the target is the ee position
    # plus the action, re-read every step, so the motors' sag under gravity adds up.
    assert drift < 5e-3
    assert np.abs(state.obs[3:6]).max() < 1e-3


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_step_moves_the_ee_as_panda_gym(stepping, axis, sign):
    """A saturated action from the neutral pose moves the ee as far as panda-gym's first
    step (0.013-0.034 m: its motors close about 60% of the 0.05 m target in 0.04 s)."""
    env, start, step = stepping
    action = jnp.zeros(3).at[axis].set(sign)
    moved = np.asarray(env.ee_position(step(start, action)) - env.ee_position(start))
    theirs = panda_gym_motion()["saturated"]
    row = theirs["actions"].index(np.asarray(action).tolist())
    print(f"action {np.asarray(action)}: ee moved {moved}, panda-gym {theirs['step_m'][row][0]}")
    # Measured at most 3.2 mm apart (-z: 0.029 m against 0.026 m).
    assert abs(np.linalg.norm(moved) - theirs["step_m"][row][0]) < 0.004
    assert moved[axis] * sign > 0.6 * np.linalg.norm(moved)  # mostly along the action


def test_target_height_is_clipped_at_the_table(stepping):
    env, start, step = stepping
    state = start
    for _ in range(10):  # 0.5 m of downward commands from z = 0.197
        state = step(state, jnp.array([0.0, 0.0, -1.0]))
    z = float(env.ee_position(state)[2])
    assert -2e-3 < z < 2e-3, z


@pytest.mark.long  # 1,000 closed-form episodes
def test_scripted_policy_reaches_the_goal():
    """1,000 closed-form episodes. The MJX Panda runs 64 of the same policy in
    test_panda_analytic, which pins the two together step by step and checks its success:
    compiling this rollout for MJX too took 100 s of CI's two cores."""
    env = PandaReachAnalytic()

    @jax.jit
    def final_success(keys):
        state = jax.vmap(env.reset)(keys)

        def body(state, _):
            obs = state.obs
            action = jnp.clip((env.desired_goal(obs) - env.achieved_goal(obs)) / 0.05, -1, 1)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(body, state, None, length=env.episode_length)
        obs = state.obs
        return goals.success(env.achieved_goal(obs), env.desired_goal(obs), 0.05), state.reward

    episodes = 1000
    success, reward = final_success(jax.random.split(jax.random.PRNGKey(2), episodes))
    print(f"scripted policy: final-step success {float(success.mean()):.3f} over {episodes}")
    assert success.mean() >= 0.99
    np.testing.assert_array_equal(reward, success - 1.0)  # sparse reward agrees


def test_goal_interface_and_reward(env, env_class, start):
    obs = start.obs
    goal = jnp.array([0.1, -0.05, 0.2])
    relabelled = env.replace_goal(obs, goal)
    np.testing.assert_array_equal(env.desired_goal(relabelled), goal)
    np.testing.assert_array_equal(env.achieved_goal(relabelled), env.achieved_goal(obs))
    np.testing.assert_array_equal(relabelled[:6], obs[:6])
    np.testing.assert_array_equal(env.achieved_goal(obs), obs[:3])
    batch = jnp.stack([obs, obs])  # batched obs and goals
    np.testing.assert_array_equal(
        env.replace_goal(batch, jnp.stack([goal, goal]))[:, 6:], [goal] * 2
    )
    # a state's reward is panda-gym's own: sparse at 0.05 m
    assert env.default_threshold == 0.05
    assert float(start.reward) == float(goals.reward(obs[:3], obs[6:9], 0.05))

    achieved = jnp.zeros(3)
    near, far = jnp.array([0.03, 0.0, 0.0]), jnp.array([0.0, 0.06, 0.0])
    assert float(env.task_reward(achieved, near)) == 0.0
    assert float(env.task_reward(achieved, far)) == -1.0
    assert float(goals.reward(achieved, near, 0.02)) == -1.0
    dense = goals.reward(achieved, jnp.stack([near, far]), 0.05, dense=True)
    np.testing.assert_allclose(dense, [-0.03, -0.06])
    with pytest.raises(ValueError):
        env_class(control="torque")


@pytest.mark.long  # compiles the MJX Panda a second time, in joint control
def test_joint_control():
    """On the closed form: its joint targets and motors are the MJX env's own code, and
    test_panda_analytic pins its physics to MJX's (an MJX program of this step compiled
    for a minute on CI's two cores)."""
    env = PandaReachAnalytic(control="joints")
    assert (env.action_size, env.observation_size) == (7, 9)
    start = jax.jit(env.reset)(jax.random.PRNGKey(0))
    step = jax.jit(jax.vmap(env.step, in_axes=(None, 0)))
    actions = jnp.concatenate([jnp.zeros((1, 7)), jnp.eye(7), -jnp.eye(7)])
    moved = np.asarray(step(start, actions).pipeline_state.qpos - start.pipeline_state.qpos)
    assert np.abs(moved[0]).max() < 1e-4  # zeros hold the pose
    signed = np.concatenate([moved[1:8], -moved[8:]])
    # The motors ask each joint to close 10% of its error every 2 ms (PyBullet's
    # position gain 0.1), so 20 substeps close 1 - 0.9^20 of the 0.05 rad step unless
    # the joint's force limit binds; the others move a little through the arm's coupling.
    commanded = np.tile(np.eye(7, dtype=bool), (2, 1))
    print("joint moves along the command (rad):", signed[commanded].round(4))
    closed = 0.05 * (1 - 0.9**20)
    assert (signed[commanded] < closed + 1e-4).all() and (signed[commanded] > 0.015).all()
    # measured: joints 6 and 7 both ways; the others 0.020-0.043 rad
    assert (np.abs(signed[commanded] - closed) < 1e-4).sum() >= 4
    assert np.abs(signed[~commanded]).max() < 0.01
