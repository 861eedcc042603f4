"""PandaPickAndPlace: panda-gym's PickAndPlace in MJX: model, resets, solvability, C vs MJX.

One scripted MJX rollout program is compiled (64 episodes, their resets included); the
C-vs-MJX checks compile one vmapped mjx.step, and the float64 check its own in a fresh
process (x64 is process-wide). Resets' draws are checked on `sample_task` alone, which
compiles in a second.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script
from object_hand import assert_hand_is_reach_hand

from envs import goals
from envs.panda import MODEL_PATH as REACH_MODEL_PATH
from envs.panda_pick_and_place import FINGERS, HELD_FINGER, PandaPickAndPlace
from mjxher.core.rollout import rollout, training_reset
from tools.object_tasks.episodes import resting_cube_motion, scripted_rollout, start_of
from tools.object_tasks.pick_and_place import c_episode, one_step_errors, scripted_action

EPISODES = 64
HALF_RANGE = 0.15  # pick_and_place.py: goal_xy_range = obj_xy_range = 0.3, centred on (0, 0)
# Observation slices (panda-gym's order): ee, ee velocity, finger width, object, euler,
# v, omega, goal.
EE, WIDTH, OBJECT, GOAL = slice(0, 3), 6, slice(7, 10), slice(19, 22)


@pytest.fixture(scope="module")
def env():
    return PandaPickAndPlace()


def episode_keys():
    return jax.random.split(jax.random.PRNGKey(0), EPISODES)


@pytest.fixture(scope="module")
def scripted(env):
    """The scripted picker's episodes: reset observations, the observations after each
    step `[B, T, 22]`, the actions `[B, T, 4]`."""
    return scripted_rollout(env, scripted_action, episode_keys())


def test_model_is_the_hand_with_free_fingers(env):
    """The hand is panda.xml's (mass, centre of mass); hand and fingers at width 0 have
    its welded hand's inertia (world axes, the hand pointing down); fingers 0-0.04 m with
    170 N motors."""
    ours = env.mj_model
    assert_hand_is_reach_hand(ours)
    reach = mujoco.MjModel.from_xml_path(str(REACH_MODEL_PATH))
    d_reach, d_ours = mujoco.MjData(reach), mujoco.MjData(ours)
    mujoco.mj_forward(reach, d_reach)
    mujoco.mj_forward(ours, d_ours)

    def world_inertia(m, d, bodies, rot):
        """Mass and inertia about the centre of mass (axes `rot` @ world) of these bodies."""
        mass = sum(m.body_mass[b] for b in bodies)
        com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
        inertia = np.zeros((3, 3))
        for b in bodies:
            frame, r = rot @ d.ximat[b].reshape(3, 3), rot @ (d.xipos[b] - com)
            inertia += frame @ np.diag(m.body_inertia[b]) @ frame.T
            inertia += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        return mass, inertia

    hand = [ours.body(n).id for n in ("ee", "left_finger", "right_finger")]
    # panda.xml's hand in its own frame; ours in the hand's frame (pointing down)
    reach_hand = reach.body("hand").id
    expected = world_inertia(reach, d_reach, [reach_hand], d_reach.xmat[reach_hand].reshape(3, 3).T)
    mass, inertia = world_inertia(ours, d_ours, hand, np.diag([1.0, -1.0, -1.0]))
    # panda.xml rounds the welded hand's centre of mass to 0.1 mm, its inertia to 6 digits
    np.testing.assert_allclose(mass, expected[0], rtol=1e-12)
    np.testing.assert_allclose(inertia, expected[1], rtol=1e-4, atol=1e-8)
    np.testing.assert_allclose(ours.jnt_range[FINGERS], [[0.0, 0.04]] * 2)
    np.testing.assert_allclose(ours.actuator_ctrlrange[FINGERS], [[-170.0, 170.0]] * 2)
    assert env.observation_size == 22 and env.action_size == 4
    assert PandaPickAndPlace(control="joints").action_size == 8


def test_sample_task_is_panda_gyms(env):
    """100,000 draws: the cube at (0, 0, 0.02) + U([-0.15, 0.15]^2 x {0}); the goal at
    (0, 0, 0.02) + U([-0.15, 0.15]^2 x [0, 0.2]), on the table (z = 0.02) 30% of the
    time (pick_and_place.py _sample_goal, _sample_object). Measured: on the table
    29.95%; in the air z min 0.02000, max 0.22000, mean 0.11999."""
    keys = jax.random.split(jax.random.PRNGKey(1), 100_000)
    goal, cube = (np.asarray(x) for x in jax.jit(jax.vmap(env.sample_task))(keys))
    for xy in (goal[:, :2], cube[:, :2]):
        assert np.all(np.abs(xy) <= HALF_RANGE)
        # the extremes lie within ~3e-6 of the edges; the mean's standard error 2.7e-4
        np.testing.assert_allclose(xy.min(0), -HALF_RANGE, atol=1e-4)
        np.testing.assert_allclose(xy.max(0), HALF_RANGE, atol=1e-4)
        np.testing.assert_allclose(xy.mean(0), 0.0, atol=1.5e-3)
    np.testing.assert_array_equal(cube[:, 2], np.float32(0.02))
    on_table = goal[:, 2] == np.float32(0.02)
    air = goal[~on_table, 2]
    print(f"goal on the table {on_table.mean():.4f}; in the air z min {air.min():.5f}, "
          f"max {air.max():.5f}, mean {air.mean():.5f}")  # fmt: skip
    # binomial standard error 1.4e-3
    assert abs(on_table.mean() - 0.3) < 0.01
    assert np.all((air > 0.02) & (air <= 0.22))
    # 70,000 uniform draws on [0.02, 0.22]: mean's standard error 2.2e-4
    assert abs(air.mean() - 0.12) < 1.5e-3 and air.min() < 0.0201 and air.max() > 0.2199
    assert abs(np.mean(air < 0.12) - 0.5) < 0.01
    # goal and object drawn independently
    assert abs(np.corrcoef(goal[:, 0], cube[:, 0])[0, 1]) < 0.02


def test_reset_state(env, scripted):
    """The rollout's resets: sample_task's goal and cube for the same keys; the cube at
    rest and upright, the fingers closed, the ee at the neutral pose's."""
    obs0 = scripted[0]
    goal, cube = (np.asarray(x) for x in jax.jit(jax.vmap(env.sample_task))(episode_keys()))
    assert obs0.shape == (EPISODES, 22)
    np.testing.assert_allclose(obs0[:, GOAL], goal, atol=1e-7)
    np.testing.assert_allclose(obs0[:, OBJECT], cube, atol=1e-7)
    np.testing.assert_allclose(obs0[:, 10:19], 0.0, atol=1e-6)  # euler, velocities
    np.testing.assert_allclose(obs0[:, WIDTH], 0.0, atol=1e-7)
    np.testing.assert_allclose(obs0[:, EE], [[0.0384, 0.0, 0.1974]] * EPISODES, atol=1e-4)
    np.testing.assert_allclose(obs0[:, 3:6], 0.0, atol=1e-6)


def test_resting_cube_stays_put(scripted):
    """Until the arm comes near, each cube rests where it was set: it sinks into the
    soft table by a fraction of a millimetre and does not drift (as panda-push's)."""
    obs0, obs, _ = scripted
    sink, drift, steps = resting_cube_motion(obs0, obs, EE, OBJECT, 0.02)
    print(f"resting cube over {steps} steps: sink {sink:.2e} m, drift {drift:.2e} m")
    assert steps >= 2 * EPISODES  # the first two steps at least, in every episode
    assert 0.0 <= sink < 5e-4 and drift < 1e-5  # measured 2.3e-4 (settling at 5 ms), 6.9e-8


def test_goal_interface(env, scripted):
    obs = jnp.asarray(scripted[1][:8, 10])
    goal = jnp.asarray(scripted[1][8:16, 10, GOAL])
    relabelled = env.replace_goal(obs, goal)
    np.testing.assert_array_equal(env.desired_goal(relabelled), goal)
    np.testing.assert_array_equal(env.achieved_goal(relabelled), obs[:, OBJECT])
    np.testing.assert_array_equal(relabelled[:, :19], obs[:, :19])
    at_goal = env.replace_goal(obs, obs[:, OBJECT] + 0.04 * jnp.array([0.0, 0.0, 1.0]))
    reward = env.task_reward(env.achieved_goal(at_goal), env.desired_goal(at_goal))
    np.testing.assert_array_equal(reward, 0.0)  # 0.04 < 0.05
    far = env.replace_goal(obs, obs[:, OBJECT] + 0.06)
    np.testing.assert_array_equal(env.task_reward(far[:, OBJECT], far[:, GOAL]), -1.0)
    dense = goals.reward(far[:, OBJECT], far[:, GOAL], env.default_threshold, dense=True)
    np.testing.assert_allclose(dense, -0.06 * np.sqrt(3), rtol=1e-5)


def test_scripted_picker_solves_the_task(scripted):
    """Open, over the cube, down, close, carry it to the goal: the task is solvable as
    defined, goals in the air included (the cube is lifted and held there).

    Measured: 64 of 64 in MJX (float32), goals in the air 44 of 44; the width reads
    0.0395-0.0397 m while the cube is lifted."""
    obs0, obs, actions = scripted
    final = np.linalg.norm(obs[:, -1, OBJECT] - obs[:, -1, GOAL], axis=-1)
    air = obs0[:, GOAL][:, 2] > 0.03
    success = final < 0.05
    print(f"scripted: {success.mean():.1%} of {EPISODES}; goals in the air "
          f"{success[air].sum()} of {air.sum()}, on the table {success[~air].sum()} of "
          f"{(~air).sum()}")  # fmt: skip
    assert success.mean() >= 0.9 and success[air].mean() >= 0.85
    # the cube was lifted in the air episodes: held above the table, not pushed
    assert np.all(obs[air][success[air], -1, 9] > 0.03)
    # the fingers: opened to both range ends, closed on the cube at about its width,
    # never outside 0-0.08 m
    width = obs[:, :, WIDTH]
    # no limit rows: the motors alone stop each finger at its range, within 3 mm (5 ms steps)
    assert width.max() < 0.084 and width.min() > -3e-3
    assert np.all(width.max(1) > 0.079)
    lifted = (actions[:, :, 3] < 0) & (obs[:, :, 9] > 0.03)
    print(f"width, cube lifted: {np.quantile(width[lifted], [0, 0.5, 1])}")
    assert np.all(np.abs(width[lifted] - 0.04) < 0.002)
    assert np.all(obs[:, :, 2] > -0.01)  # the ee: the fingers on the table hold it up


@pytest.fixture(scope="module")
def c_replay(env, scripted):
    """Episode 0's MJX actions replayed with C MuJoCo stepping the physics (float64):
    its observations and every 5 ms state."""
    obs0, _, actions = scripted
    states = {}
    c_obs, _ = c_episode(env, start_of(env, obs0[0, OBJECT]), obs0[0, GOAL], actions[0], states)
    return c_obs, states


def quantiles(errors):
    return np.quantile(errors, [0.5, 0.99, 1.0])


F64_SCRIPT = """
import json, sys
import numpy as np
from tools.object_tasks.pick_and_place import one_step_errors
from envs.panda_pick_and_place import PandaPickAndPlace
states = dict(np.load(sys.argv[1]))
errors = one_step_errors(PandaPickAndPlace(), states, states.pop("goal"))
print(json.dumps({k: np.quantile(v, [0.5, 0.99, 1.0]).tolist() for k, v in errors.items()}))
"""


def test_one_mjx_step_is_c_mujocos_float32(env, scripted, c_replay):
    """From each of the replayed episode's 400 states, one 5 ms step: MJX (float32) and
    C (float64).

    Measured (median, p99, max): cube 4.6e-9, 1.7e-5, 2.45e-4 m, hand max 1.9e-6 m,
    fingers max 8.1e-6 m."""
    errors = one_step_errors(env, c_replay[1], scripted[0][0, GOAL])
    cube, hand, fingers = (quantiles(errors[k]) for k in ("cube", "hand", "fingers"))
    print(f"float32 one step: median / p99 / max: cube {cube} m, hand {hand} m, "
          f"fingers {fingers} m")  # fmt: skip
    # the largest: the first step, C letting the cube at distance 0 fall g h^2 = 2.45e-4 m
    assert cube[0] < 1e-7 and cube[1] < 5e-5 and cube[2] < 3e-4
    assert hand[2] < 1e-4 and fingers[2] < 1e-4


@pytest.mark.long  # a fresh x64 process; the float32 check above stays
def test_one_mjx_step_is_c_mujocos_float64(scripted, c_replay, tmp_path):
    """The same with x64 on, in a fresh process, from the states this test saves.
    Measured: cube 1.4e-10, 5.9e-8, 2.7e-7 m, hand max 9.1e-8 m, fingers max 3.5e-7 m."""
    path = tmp_path / "states.npz"
    np.savez(path, goal=scripted[0][0, GOAL], **c_replay[1])
    errors = run_script(F64_SCRIPT, path, JAX_ENABLE_X64="1")
    print(f"float64 one step: median / p99 / max: cube {errors['cube']} m, hand "
          f"{errors['hand']} m, fingers {errors['fingers']} m")  # fmt: skip
    cube, hand, fingers = errors["cube"], errors["hand"], errors["fingers"]
    # not 0 as in panda-push: with the cube in the fingers most of the episode, the
    # solver runs every step and stops at its tolerance by its own path in each
    assert cube[0] < 1e-8 and cube[1] < 1e-6 and cube[2] < 1e-5
    assert hand[2] < 1e-4 and fingers[2] < 1e-5


@pytest.mark.long  # the held start's IK, compiled for a traced share
def test_training_reset_starts_the_asked_share_held_with_resets_goal_and_cube(env):
    keys = jax.random.split(jax.random.PRNGKey(3), 128)
    # one compiled program: the share traced, as a sweep's runs have it
    starts = jax.jit(lambda keys, share: jax.vmap(training_reset(env, share))(keys).obs)
    plain = np.asarray(starts(keys, 0.0))
    np.testing.assert_array_equal(plain, np.asarray(jax.jit(jax.vmap(env.reset))(keys).obs))
    for share in (0.0, 0.5, 1.0):
        obs = np.asarray(starts(keys, share))
        held = np.abs(obs[:, WIDTH] - 2 * HELD_FINGER) < 1e-6
        assert abs(held.mean() - share) < 0.1
        np.testing.assert_array_equal(obs[~held], plain[~held])
        # the same goal and the cube over the same spot, held in the air at the grasp site
        np.testing.assert_array_equal(obs[held][:, GOAL], plain[held][:, GOAL])
        np.testing.assert_allclose(obs[held][:, OBJECT][:, :2], plain[held][:, OBJECT][:, :2],
                                   atol=1e-3)  # fmt: skip
        np.testing.assert_array_equal(obs[held][:, OBJECT], obs[held][:, EE])
        heights = obs[held][:, OBJECT][:, 2]
        assert np.all((heights > env.goal_low[2] - 1e-3) & (heights < env.goal_high[2] + 1e-3))


@pytest.mark.long
def test_a_held_start_keeps_the_cube_while_the_fingers_close_and_drops_it_when_they_open(env):
    """A grasped start is a grasp: closing holds the cube through an episode, opening lets
    it fall to the table."""
    key = jax.random.PRNGKey(4)

    @jax.jit  # one program, the grip an argument
    def episodes(grip):
        policy = lambda obs, _k: jnp.zeros((obs.shape[0], 4)).at[:, 3].set(grip)  # noqa: E731
        return rollout(env, policy, key, 32, env.episode_length, training_reset(env, 1.0))[0]

    held, dropped = (np.asarray(episodes(jnp.float32(grip))) for grip in (-1.0, 1.0))
    gap = np.linalg.norm(held[:, -1, OBJECT] - held[:, -1, EE], axis=-1)
    assert np.all(gap < 0.03), gap.max()  # slid down the fingers by 2 cm at most
    assert np.allclose(dropped[:, -1, OBJECT][:, 2], env.object_size / 2, atol=2e-3)
