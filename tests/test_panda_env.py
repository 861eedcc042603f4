"""PandaReach: kinematics against panda-gym's model, control, the goal interface."""

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script
from mujoco import mjx

from envs.panda import NEUTRAL, XLA_CPU_OPTIONS, PandaReach
from envs.panda_analytic import PandaReachAnalytic

REFERENCE = Path(__file__).parent / "reference" / "panda_fk.npz"
NEUTRAL_EE = (0.0384, 0.0, 0.1974)  # TASKS.md, rounded to 0.1 mm
# The behavioural tests run on both: MJX, and the closed-form dynamics of the same MJCF.
ENVS = {"mjx": PandaReach, "closed-form": PandaReachAnalytic}


def jit(fn):
    """jax.jit without XLA's new CPU fusion emitters, which run MJX 10-2000x slower.

    Per jit, as XLA_FLAGS only counts if set before the session's first compile,
    and other test modules compile at import.
    """
    return jax.jit(fn, compiler_options=XLA_CPU_OPTIONS if jax.default_backend() == "cpu" else None)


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
    return jit(env.reset)


@pytest.fixture(scope="module")
def step(env):
    return jit(env.step)


@pytest.fixture(scope="module")
def start(reset):
    return reset(jax.random.PRNGKey(0))


def test_forward_kinematics_matches_panda_gym(mjx_env, reference):
    env, (joint_angles, ee) = mjx_env, reference
    err = np.linalg.norm(np.asarray(jit(env.forward_kinematics)(joint_angles)) - ee, axis=-1)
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

    mjx_pos = np.asarray(jit(jax.vmap(mjx_site))(jnp.asarray(joint_angles, jnp.float32)))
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
    goals = jit(jax.vmap(lambda k: env.reset(k).obs[6:9]))(
        jax.random.split(jax.random.PRNGKey(1), 2000)
    )
    goals = np.asarray(goals)
    low, high = np.array(env.goal_low), np.array(env.goal_high)
    assert (goals >= low).all() and (goals <= high).all()
    np.testing.assert_allclose(goals.min(0), low, atol=0.01)
    np.testing.assert_allclose(goals.max(0), high, atol=0.01)
    np.testing.assert_allclose(goals.mean(0), (low + high) / 2, atol=0.01)


def test_zero_action_holds_the_pose(env, start, step):
    state = start
    for _ in range(env.episode_length):
        state = step(state, jnp.zeros(3))
    drift = np.linalg.norm(env.ee_position(state) - env.ee_position(start))
    print(f"ee drift after 50 zero-action steps: {drift:.2e} m")
    assert drift < 1e-3  # measured 2e-6 m (joint 7 turns 4 mrad to square the hand's yaw)
    assert np.abs(state.obs[3:6]).max() < 1e-3


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_step_moves_the_ee_about_5cm(env, start, step, axis, sign):
    action = jnp.zeros(3).at[axis].set(sign)
    moved = np.asarray(env.ee_position(step(start, action)) - env.ee_position(start)) * sign
    print(f"action {np.asarray(action)}: ee moved {moved * sign}")
    # Measured along the action 0.049 (x), 0.051 (y, z): the servos track a 0.05 m
    # target to about 1 mm within the 0.04 s step; y and z overshoot by ~1 mm, and
    # a z move drags x by 1.4 mm (coupled arm dynamics). panda-gym's PyBullet arm
    # falls short of 0.05 too. The bounds leave ~4 mm for model changes, no more.
    assert 0.045 < moved[axis] < 0.055
    assert np.abs(np.delete(moved, axis)).max() < 0.003


def test_target_height_is_clipped_at_the_table(env, start, step):
    state = start
    for _ in range(10):  # 0.5 m of downward commands from z = 0.197
        state = step(state, jnp.array([0.0, 0.0, -1.0]))
    z = float(env.ee_position(state)[2])
    assert -2e-3 < z < 2e-3, z


def test_scripted_policy_reaches_the_goal(env):
    @jit
    def final_success(keys):
        state = jax.vmap(env.reset)(keys)

        def body(state, _):
            obs = state.obs
            action = jnp.clip((env.desired_goal(obs) - env.achieved_goal(obs)) / 0.05, -1, 1)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(body, state, None, length=env.episode_length)
        obs = state.obs
        return env.success(env.achieved_goal(obs), env.desired_goal(obs)), state.reward

    success, reward = final_success(jax.random.split(jax.random.PRNGKey(2), 1000))
    print(f"scripted policy: final-step success {float(success.mean()):.3f} over 1000 episodes")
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
    assert float(start.reward) == float(env.reward(obs[:3], obs[6:9]))

    achieved = jnp.zeros(3)
    near, far = jnp.array([0.03, 0.0, 0.0]), jnp.array([0.0, 0.06, 0.0])
    assert float(env.reward(achieved, near)) == 0.0
    assert float(env.reward(achieved, far)) == -1.0
    assert float(env.reward(achieved, near, threshold=0.02)) == -1.0
    dense = env_class(reward_type="dense")
    np.testing.assert_allclose(dense.reward(achieved, jnp.stack([near, far])), [-0.03, -0.06])
    assert env_class(threshold=0.02).threshold == 0.02
    with pytest.raises(ValueError):
        env_class(control="torque")


def test_joint_control(env_class, start):
    env = env_class(control="joints")
    assert (env.action_size, env.observation_size) == (7, 9)
    step = jit(jax.vmap(env.step, in_axes=(None, 0)))
    actions = jnp.concatenate([jnp.zeros((1, 7)), jnp.eye(7), -jnp.eye(7)])
    moved = np.asarray(step(start, actions).pipeline_state.qpos - start.pipeline_state.qpos)
    assert np.abs(moved[0]).max() < 1e-4  # zeros hold the pose
    signed = np.concatenate([moved[1:8], -moved[8:]])
    # About 0.05 rad on the commanded joint (measured 0.0496-0.0499: the servos close
    # over 99% of a target step within the 0.04 s), the other joints nearly still.
    commanded = np.tile(np.eye(7, dtype=bool), (2, 1))
    print("joint moves along the command (rad):", signed[commanded].round(4))
    np.testing.assert_allclose(signed[commanded], 0.05, atol=0.003)
    assert np.abs(signed[~commanded]).max() < 0.01
