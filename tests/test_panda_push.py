"""PandaPush: panda-gym's Push task in MJX: resets, observation, solvability, C vs MJX.

One MJX program per module is compiled (a 64-episode scripted rollout), plus the reset;
the float64 comparison compiles its own in a fresh process (x64 is process-wide).
"""

import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fresh_process import run_script
from object_hand import assert_hand_is_reach_hand

from envs import goals
from envs.panda_push import FINGERTIPS, PandaPush, euler_from_quaternion
from tools.object_tasks.episodes import resting_cube_motion, scripted_rollout, start_of
from tools.object_tasks.push import c_scripted_states, one_step_errors, scripted_action

REFERENCE = Path(__file__).parent / "reference"
EPISODES = 64
HALF_RANGE = 0.15  # push.py: obj_xy_range = goal_xy_range = 0.3, centred on (0, 0)
# Observation slices (panda-gym's order): ee, ee velocity, object, euler, v, omega, goal.
EE, OBJECT = slice(0, 3), slice(6, 9)


@pytest.fixture(scope="module")
def env():
    return PandaPush()


@pytest.fixture(scope="module")
def scripted(env):
    """The scripted pusher's episodes: reset observations, the observations after each
    step `[B, T, 21]`, the actions `[B, T, 3]`."""
    keys = jax.random.split(jax.random.PRNGKey(0), EPISODES)
    return scripted_rollout(env, scripted_action, keys)


@pytest.fixture(scope="module")
def resets(env):
    keys = jax.random.split(jax.random.PRNGKey(1), 4096)
    return np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).obs))(keys))


def test_hand_is_panda_xmls_hand(env):
    assert_hand_is_reach_hand(env.mj_model)


@pytest.mark.long  # the closed-form arm and the hand compiled apart
def test_hand_follows_the_closed_form_arm(env):
    """Under random actions, the cube far away, the hand is where the closed-form arm's
    grasp site is (the hand's motors reach it every 5 ms step) but for the table (the
    hand stops FINGERTIPS above it) and the motors' force limit."""

    def episode(key):
        state = env.reset_to(env._neutral, jnp.zeros(3), jnp.array([5.0, 5.0, 0.02]))

        def body(state, k):
            action = jax.random.uniform(k, (3,), minval=-1.0, maxval=1.0)
            state = env.step(state, action)
            site = env._site_pose(state.pipeline_state.userdata[:7])[0]
            return state, (state.obs[EE], site)

        return jax.lax.scan(body, state, jax.random.split(key, 50))[1]

    hand, site = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(3), 32))
    site = np.asarray(site).copy()
    site[..., 2] = np.maximum(site[..., 2], FINGERTIPS)
    gap = np.linalg.norm(np.asarray(hand) - site, axis=-1)
    print(f"hand against the arm's site: median {np.median(gap):.1e}, p99 "
          f"{np.quantile(gap, 0.99):.1e}, max {gap.max():.1e} m")  # fmt: skip
    # measured: median 0, p99 9.3e-10, max 1.5e-2 m (a step whose acceleration needs
    # more than the motors' 400 N)
    assert np.median(gap) < 1e-6 and np.quantile(gap, 0.99) < 1e-3 and np.mean(gap > 1e-3) < 0.01


def test_euler_is_pybullets():
    """Our quaternion-to-Euler conversion gives PyBullet's angles, at pitch +-90 degrees
    too (tests/reference/pybullet_euler.npz, made by tools/make_euler_reference.py)."""
    reference = np.load(REFERENCE / "pybullet_euler.npz")
    ours = np.asarray(euler_from_quaternion(jnp.asarray(reference["quat"], jnp.float32)))
    np.testing.assert_allclose(ours, reference["euler"], atol=2e-5)


def test_reset_distribution_is_panda_gyms(resets):
    """Object and goal: (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}), both filling the square;
    the cube at rest and upright, the ee at the neutral pose's (TASKS.md)."""
    for part in (OBJECT, slice(18, 21)):
        xy, z = resets[:, part][:, :2], resets[:, part][:, 2]
        print(f"xy min {xy.min(0)}, max {xy.max(0)}, mean {xy.mean(0)}")
        assert np.all(np.abs(xy) <= HALF_RANGE) and np.allclose(z, 0.02)
        # 4096 uniform draws: the extremes lie within ~7e-5 of the edges, the mean's
        # standard error is 1.4e-3
        np.testing.assert_allclose(xy.min(0), -HALF_RANGE, atol=2e-3)
        np.testing.assert_allclose(xy.max(0), HALF_RANGE, atol=2e-3)
        np.testing.assert_allclose(xy.mean(0), 0.0, atol=6e-3)
    # goal and object drawn independently
    assert abs(np.corrcoef(resets[:, 6], resets[:, 18])[0, 1]) < 0.06
    np.testing.assert_allclose(resets[:, 9:18], 0.0, atol=1e-6)  # euler, velocities
    np.testing.assert_allclose(resets[:, EE], [[0.0384, 0.0, 0.1974]] * len(resets), atol=1e-4)
    np.testing.assert_allclose(resets[:, 3:6], 0.0, atol=1e-6)


def test_goal_interface(env, resets):
    obs = jnp.asarray(resets[:8])
    goal = jnp.asarray(resets[8:16, 18:21])
    relabelled = env.replace_goal(obs, goal)
    np.testing.assert_array_equal(env.desired_goal(relabelled), goal)
    np.testing.assert_array_equal(env.achieved_goal(relabelled), obs[:, OBJECT])
    np.testing.assert_array_equal(relabelled[:, :18], obs[:, :18])
    at_goal = env.replace_goal(obs, obs[:, OBJECT] + 0.04 * jnp.array([1.0, 0.0, 0.0]))
    reward = env.task_reward(env.achieved_goal(at_goal), env.desired_goal(at_goal))
    np.testing.assert_array_equal(reward, 0.0)  # 0.04 < 0.05
    far = env.replace_goal(obs, obs[:, OBJECT] + 0.06)
    np.testing.assert_array_equal(env.task_reward(far[:, OBJECT], far[:, 18:21]), -1.0)
    dense = goals.reward(far[:, OBJECT], far[:, 18:21], env.default_threshold, dense=True)
    np.testing.assert_allclose(dense, -0.06 * np.sqrt(3), rtol=1e-5)


def test_scripted_pusher_solves_the_task(scripted):
    """Behind the cube, down, tap it toward the goal: the task is solvable as defined.

    Measured: 95.3% of these 64 episodes in MJX (float32), as on the whole-arm model
    before. The bound leaves room for episodes that float32 rounding tips either way: in
    a batch of another size, the same tasks have given up to 5 points more or less."""
    obs0, obs, _ = scripted
    final = np.linalg.norm(obs[:, -1, OBJECT] - obs[:, -1, 18:21], axis=-1)
    start = np.linalg.norm(obs0[:, OBJECT] - obs0[:, 18:21], axis=-1)
    success = np.mean(final < 0.05)
    print(f"scripted: {success:.1%} of {EPISODES} (at reset {np.mean(start < 0.05):.1%})")
    assert success >= 0.875
    assert np.all(obs[:, :, 8] > 0.0)  # the cube stayed on the table
    assert np.all(obs[:, :, 2] > -0.005)  # the ee: the fingers on the table hold it up


def test_resting_cube_stays_put(scripted):
    """Until the arm comes near, each cube rests where it was set: it sinks into the
    soft table (0.1 mm at most, settling from its reset) and does not drift."""
    obs0, obs, _ = scripted
    sink, drift, steps = resting_cube_motion(obs0, obs, EE, OBJECT, 0.02)
    print(f"resting cube over {steps} steps: sink {sink:.2e} m, drift {drift:.2e} m")
    assert steps >= 2 * EPISODES  # the first two steps at least, in every episode
    assert 0.0 <= sink < 5e-4 and drift < 1e-5  # measured 2.3e-4 (its settling at 5 ms steps)


@pytest.fixture(scope="module")
def c_states(env, scripted):
    """Every 5 ms state of a scripted episode in C MuJoCo (the first of the batch's)."""
    obs0 = scripted[0]
    return c_scripted_states(env, start_of(env, obs0[0, OBJECT]), obs0[0, 18:21]), obs0[0, 18:21]


def quantiles(errors):
    return np.quantile(errors, [0.5, 0.99, 1.0])


def test_one_mjx_step_is_c_mujocos_float32(env, c_states):
    """From each of the episode's 400 states, one 5 ms step: MJX (float32) and C.

    The largest gap is the first step: C does not count the cube's contact at distance 0
    (its reset, the cube on the table) and lets it fall g h^2 = 2.45e-4 m; MJX holds it."""
    states, goal = c_states
    errors = one_step_errors(env, states, goal)
    cube, hand = quantiles(errors["cube"]), quantiles(errors["hand"])
    print(f"float32 one step: cube median / p99 / max {cube} m, hand {hand} m")
    assert cube[0] < 1e-7 and cube[1] < 1e-4 and cube[2] < 3e-4 and hand[2] < 1e-4


F64_SCRIPT = """
import json, sys
import numpy as np
from tools.object_tasks.push import c_scripted_states, one_step_errors
from envs.panda_push import PandaPush
env = PandaPush()
start, goal = (np.asarray(x) for x in json.loads(sys.argv[1]))
errors = one_step_errors(env, c_scripted_states(env, start, goal), goal)
print(json.dumps({k: np.quantile(v, [0.5, 0.99, 1.0]).tolist() for k, v in errors.items()}))
"""


@pytest.mark.slow  # a fresh x64 process; slide's and pick-and-place's float64 checks stay in
def test_one_mjx_step_is_c_mujocos_float64(scripted):
    """The same with x64 on."""
    obs0 = scripted[0]
    start = start_of(PandaPush(), obs0[0, OBJECT])
    case = json.dumps([start.tolist(), obs0[0, 18:21].tolist()])
    errors = run_script(F64_SCRIPT, case, JAX_ENABLE_X64="1")
    print(f"float64 one step: cube median / p99 / max {errors['cube']} m, hand {errors['hand']} m")
    cube, hand = errors["cube"], errors["hand"]
    assert cube[0] < 1e-12 and hand[0] < 1e-12  # most steps: the same to rounding
    assert cube[1] < 1e-4 and cube[2] < 3e-4 and hand[2] < 1e-4


LIBRARY_SCRIPT = """
import json, time
import jax
from envs import make_env
env = make_env("panda-push")
state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 16))
step, action = jax.jit(jax.vmap(env.step)), jax.numpy.zeros((16, 3))
jax.block_until_ready(step(state, action))
start = time.perf_counter()
for _ in range(5):
    state = step(state, action)
jax.block_until_ready(state)
print(json.dumps({"ms": (time.perf_counter() - start) / 5 * 1e3}))
"""


@pytest.mark.long  # a fresh process compiles the step again
def test_a_library_user_gets_the_fast_cpu_path():
    """`from envs import make_env`, then jax.jit(jax.vmap(env.step)), in a process that
    imports nothing else (no flag of mjxher's entry points): a 16-env push step takes
    milliseconds (8 ms measured on 2 cores, jaxlib 0.11.2), not seconds (8.8 s with
    jaxlib 0.10's default CPU emitters)."""
    flags = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split() if "emitters" not in f)
    out = run_script(LIBRARY_SCRIPT, XLA_FLAGS=flags)
    print(f"a 16-env push step from the library alone: {out['ms']:.1f} ms")
    assert out["ms"] < 200
