"""PandaSlide: panda-gym's Slide task in MJX: resets, the table's edge, C vs MJX, solvability.

One MJX rollout program is compiled (a 64-episode scripted striker), and one vmapped
mjx.step for the one-step comparison; the float64 comparison compiles its own in a
fresh process (x64 is process-wide), from C states this module saves. The default tier
keeps the model, the scene and the reset's draws (push's and pick-and-place's files keep
their rollouts and one-step checks there); the long tier compiles slide's.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script
from object_hand import assert_hand_is_reach_hand

from envs.panda_slide import PandaSlide
from tools.object_tasks.episodes import CSim, run_c_episode, scripted_rollout, start_of
from tools.object_tasks.slide import STATE_FIELDS, one_step_errors, scripted_action

EPISODES = 64
HALF_RANGE = 0.15  # slide.py: goal_xy_range = obj_xy_range = 0.3
GOAL_X = 0.4  # slide.py: goal_x_offset
START_Z = 0.03  # slide.py: object_size / 2, for the puck's start and the goal
REST_Z = 0.015  # the puck's half height: its centre at rest on the table
EE, PUCK, GOAL = slice(0, 3), slice(6, 9), slice(18, 21)
SCRIPTED_SUCCESS = 0.875  # measured 93.8% (test_scripted_striker_solves_the_task)


@pytest.fixture(scope="module")
def env():
    return PandaSlide()


@pytest.fixture(scope="module")
def keys():
    return jax.random.split(jax.random.PRNGKey(0), EPISODES)


@pytest.fixture(scope="module")
def scripted(env, keys):
    """The scripted striker's episodes: reset observations, the observations after each
    step `[B, T, 21]`, the actions `[B, T, 3]`."""
    return scripted_rollout(env, scripted_action, keys, timed=True)


def test_hand_is_panda_xmls_hand(env):
    assert_hand_is_reach_hand(env.mj_model)


def test_scene_is_panda_gyms(env):
    """The puck, its friction pairs (Bullet's products) and the elliptic cone."""
    m = env.mj_model
    puck = m.geom("object")
    assert puck.type == mujoco.mjtGeom.mjGEOM_CYLINDER
    np.testing.assert_allclose(puck.size[:2], [0.03, 0.015])  # radius, half height
    np.testing.assert_allclose(m.body("object").mass, 1.0)
    np.testing.assert_allclose(m.body("object").inertia, [3e-4, 3e-4, 4.5e-4])  # Bullet's
    friction = {
        frozenset((m.geom(int(a)).name, m.geom(int(b)).name)): f[0]
        for a, b, f in zip(m.pair_geom1, m.pair_geom2, m.pair_friction, strict=True)
    }
    assert friction == {
        frozenset(("table_top", "object")): pytest.approx(0.04 * 0.5),
        frozenset(("floor", "object")): pytest.approx(0.04 * 0.5),
        frozenset(("fingers_collision", "object")): pytest.approx(0.04 * 1.0),
    }
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_reset_distribution_is_panda_gyms(env):
    """Goal (0, 0, 0.03) + U([0.25, 0.55] x [-0.15, 0.15] x {0}), puck (0, 0, 0.03) +
    U([-0.15, 0.15]^2 x {0}) (slide.py), over 4096 draws."""
    draws = jax.vmap(env.sample_goal_and_object)(jax.random.split(jax.random.PRNGKey(1), 4096))
    goal, puck = (np.asarray(x) for x in draws)
    for part, centre in ((goal, GOAL_X), (puck, 0.0)):
        xy = part[:, :2] - [centre, 0.0]
        print(f"xy - centre: min {xy.min(0)}, max {xy.max(0)}, mean {xy.mean(0)}")
        assert np.all(np.abs(xy) <= HALF_RANGE + 1e-6) and np.allclose(part[:, 2], START_Z)
        # 4096 uniform draws: the extremes lie within ~7e-5 of the edges, the mean's
        # standard error is 1.4e-3
        np.testing.assert_allclose(xy.min(0), -HALF_RANGE, atol=2e-3)
        np.testing.assert_allclose(xy.max(0), HALF_RANGE, atol=2e-3)
        np.testing.assert_allclose(xy.mean(0), 0.0, atol=6e-3)
    assert abs(np.corrcoef(goal[:, 0], puck[:, 0])[0, 1]) < 0.06  # independent draws


@pytest.mark.long  # the scripted striker's rollout program
def test_the_rollouts_resets_are_those_draws(env, keys, scripted):
    obs0 = scripted[0]
    goal64, puck64 = (np.asarray(x) for x in jax.vmap(env.sample_goal_and_object)(keys))
    np.testing.assert_allclose(obs0[:, GOAL], goal64, atol=1e-6)
    np.testing.assert_allclose(obs0[:, PUCK], puck64, atol=1e-6)
    np.testing.assert_allclose(obs0[:, 9:18], 0.0, atol=1e-6)  # upright, at rest
    np.testing.assert_allclose(obs0[:, EE], [[0.0384, 0.0, 0.1974]] * EPISODES, atol=1e-4)


@pytest.mark.long  # the scripted striker's rollout program
def test_puck_drops_onto_the_table(scripted):
    """Started at z = 0.03, the puck drops to its half height 0.015 within 3 steps, as
    in panda-gym (0.0218, 0.0149 after one and two steps); so it never meets the goal's
    z, and success needs it within 4.77 cm in xy."""
    z = scripted[1][:, :, 8]
    np.testing.assert_allclose(z[:, 0], 0.0218, atol=1e-3)  # free fall for 40 ms
    np.testing.assert_allclose(z[:, 3:], REST_Z, atol=2e-3)


@pytest.mark.long  # the scripted striker's rollout program
def test_goal_interface(env, scripted):
    obs = jnp.asarray(scripted[1][:8, 10])
    goal = jnp.asarray(scripted[1][8:16, 10, GOAL])
    relabelled = env.replace_goal(obs, goal)
    np.testing.assert_array_equal(env.desired_goal(relabelled), goal)
    np.testing.assert_array_equal(env.achieved_goal(relabelled), obs[:, PUCK])
    np.testing.assert_array_equal(relabelled[:, :18], obs[:, :18])
    near = env.replace_goal(obs, obs[:, PUCK] + jnp.array([0.045, 0.0, 0.015]))
    np.testing.assert_array_equal(env.task_reward(near[:, PUCK], near[:, GOAL]), 0.0)  # 4.74 cm
    far = env.replace_goal(obs, obs[:, PUCK] + jnp.array([0.048, 0.0, 0.015]))
    np.testing.assert_array_equal(env.task_reward(far[:, PUCK], far[:, GOAL]), -1.0)  # 5.03 cm


@pytest.mark.long  # the scripted striker's rollout program
def test_scripted_striker_solves_the_task(scripted):
    """Behind the puck, lower, strike it toward the goal once, the strike scaled by the
    arm's response in that pose: the task is solvable as defined. Measured: 98.4% of
    these 64 episodes in MJX (float32; final distance median 2.3 cm, 90th percentile
    4.0 cm); 96.9% of 64 episodes of another key (PRNGKey(1); median 2.3 cm, 90th
    percentile 3.7 cm). See docs/TASKS.md."""
    obs0, obs, _ = scripted
    final = np.linalg.norm(obs[:, -1, PUCK] - obs[:, -1, GOAL], axis=-1)
    start = np.linalg.norm(obs0[:, PUCK] - obs0[:, GOAL], axis=-1)
    success = np.mean(final < 0.05)
    print(f"scripted: {success:.1%} of {EPISODES} (at reset {np.mean(start < 0.05):.1%})")
    print(f"final distance quantiles 10/50/90%: {np.quantile(final, [0.1, 0.5, 0.9])}")
    assert np.all(start > 0.1)  # the goal lies 0.1 m or more beyond every start
    assert success >= SCRIPTED_SUCCESS
    assert np.all(obs[:, :, 2] > -0.005)  # the ee: the fingers on the table hold it up


@pytest.mark.long  # a rollout of its own
def test_puck_falls_off_the_table_end(env):
    """Sent past x = 0.6, the puck leaves the table and lands on the floor (z = -0.4);
    sent at 0.3 m/s it stops on the table. C MuJoCo stepping the env's table plane."""
    sim = CSim(env)
    for speed, lands in ((1.5, -0.4 + REST_Z), (0.3, REST_Z)):
        sim.reset(start_of(env, [0.3, 0.1, REST_Z]), np.zeros(3))
        sim.d.qvel[env._object_dof] = speed
        for _ in range(20):
            sim.step(np.zeros(3))
        z = sim.d.qpos[env._object_qpos + 2]
        print(f"sent at {speed} m/s: x {sim.d.qpos[env._object_qpos]:.3f}, z {z:.4f}")
        assert abs(z - lands) < 2e-3


@pytest.fixture(scope="module")
def c_states(env, scripted):
    """Every 5 ms state of the first scripted episode's actions replayed in C MuJoCo,
    and that replay's observations."""
    obs0, _, actions = scripted
    start = start_of(env, obs0[0, PUCK])
    observed, _, states = run_c_episode(
        CSim(env), start, obs0[0, GOAL], lambda _, t: actions[0, t], STATE_FIELDS
    )
    return states, observed


def quantiles(errors):
    return np.quantile(errors, [0.5, 0.99, 1.0])


@pytest.mark.long  # the scripted striker's rollout program
def test_one_mjx_step_is_c_mujocos_float32(env, c_states):
    """From each of the episode's 400 states, one 5 ms step: MJX (float32) and C.

    Measured: puck median 1.2e-9, p99 1.0e-4, max 1.6e-4 m (float64 below: p99 2.0e-8,
    so the tail is float32's rounding through the fingers' contacts); hand max 1.1e-5 m."""
    errors = one_step_errors(env, c_states[0])
    puck, hand = quantiles(errors["puck"]), quantiles(errors["hand"])
    print(f"float32 one step: puck median / p99 / max {puck} m, hand {hand} m")
    assert puck[0] < 1e-7 and puck[1] < 3e-4 and puck[2] < 3e-4 and hand[2] < 1e-4


F64_SCRIPT = """
import json
import sys
import numpy as np
from tools.object_tasks.slide import one_step_errors
from envs.panda_slide import PandaSlide
states = dict(np.load(sys.argv[1]))
errors = one_step_errors(PandaSlide(), states)
print(json.dumps({k: np.quantile(v, [0.5, 0.99, 1.0]).tolist() for k, v in errors.items()}))
"""


@pytest.mark.long  # a fresh x64 process; the float32 check above stays
def test_one_mjx_step_is_c_mujocos_float64(c_states, tmp_path):
    """The same with x64 on, in a fresh process, from the states this test saves.
    Measured: puck median 5.6e-15, p99 2.0e-8, max 3.2e-5 m; hand max 1.1e-5 m."""
    path = tmp_path / "states.npz"
    np.savez(path, **c_states[0])
    errors = run_script(F64_SCRIPT, path, JAX_ENABLE_X64="1")
    print(f"float64 one step: puck median / p99 / max {errors['puck']} m, hand {errors['hand']} m")
    puck, hand = errors["puck"], errors["hand"]
    assert puck[0] < 1e-12 and hand[0] < 1e-12  # most steps: the same to rounding
    assert puck[1] < 1e-4 and puck[2] < 3e-4 and hand[2] < 1e-4
