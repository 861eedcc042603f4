"""The Panda's ee control moves as panda-gym's: bounded at the workspace's edge, as far
per step as PyBullet's motors move panda-gym's arm for random actions, and stopped by
the table under held -z.

panda-gym's figures come from tools/panda_gym_motion.py's committed results
(PyBullet is not a test dependency); ours are measured here with the same functions.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from panda_gym_reference import panda_gym_motion

from envs import make_env
from envs.panda import PandaReach
from tools.panda_gym_motion import DOWN, EPISODE_LENGTH, SATURATED, Args, measure_ours

# Over panda-gym's 10,000 random steps its ee moved at most 0.083 m, ours 0.096 m (the
# arm's speed carries over between steps); held saturated actions, 0.059 m in both.
MAX_RANDOM_STEP_M = 0.1
MAX_SATURATED_STEP_M = 0.065
# moved / commanded for random actions: panda-gym 0.638, ours 0.681 (0.684 and 0.695
# 3 cm or more above the table, where panda-gym's fingers do not touch its table).
RATIO_TOLERANCE = 0.06
# 1,000 closed-form and one MJX episode compiled: the long tier. test_panda_env and
# test_panda_analytic hold the default tier's motion checks.
pytestmark = pytest.mark.long


@pytest.fixture(scope="module")
def motion():
    """1,000 random-action episodes and the six saturated ones, on the closed-form
    Panda: test_panda_analytic holds the MJX env to it step by step (3e-7 m), and an
    MJX program of these rollouts would compile for minutes on CI's two cores."""
    name = "panda-reach-analytic"
    return name, measure_ours(make_env(name), Args(episodes=1000, panda_gym=False, scripted=False))


def test_no_step_runs_away_and_nothing_is_nan(motion):
    name, ours = motion
    assert not ours["saturated"]["any_nan"] and not ours["random"]["any_nan"], name
    assert ours["saturated"]["max_step_m"] < MAX_SATURATED_STEP_M, name
    assert ours["random"]["max_step_m"] < MAX_RANDOM_STEP_M, name


def test_moves_as_far_per_step_as_panda_gym(motion):
    name, ours = motion
    theirs = panda_gym_motion()["random"]
    for key in ("moved_over_commanded_mean", "moved_over_commanded_mean_away_from_table"):
        assert abs(ours["random"][key] - theirs[key]) < RATIO_TOLERANCE, (name, key)


def test_slows_down_at_the_edge_of_reach_as_panda_gym(motion):
    """Held +x from the neutral pose: panda-gym's steps fall from 0.027 m to 0.005 m by
    step 10; ours follow the same profile (the old control jumped by up to 1 m)."""
    name, ours = motion
    step_ours = np.array(ours["saturated"]["step_m"][0])
    step_theirs = np.array(panda_gym_motion()["saturated"]["step_m"][0])
    assert np.abs(step_ours[:20] - step_theirs[:20]).max() < 0.005, name
    assert (np.diff(step_ours[:20]) < 1e-4).all(), name  # never speeds up at the edge


def test_held_down_stops_on_the_table_as_panda_gym():
    """Held -z from the neutral pose, on the MJX env (the closed form has no table):
    panda-gym's fingers land on its table at step 4 and rest there, the ee at z = 3.9 mm
    (Bullet lets them 4.4 mm into it), sliding +x by 1 mm a step under the clipped target
    (tools/panda_gym_motion.py's committed results). Ours land at step 4 too and rest with
    the ee at 7.1 mm (the fingers' box reaches 7.2 mm past the grasp target; MuJoCo's soft
    contact lets it 0.1 mm in, 6.6 mm on landing); before the table our ee passed through it
    to z = -6.7 cm and ended 15 cm from panda-gym's."""
    env = PandaReach()
    start = env.reset(jax.random.PRNGKey(0))

    def step(state, _):
        state = env.step(state, jnp.asarray(SATURATED[DOWN], jnp.float32))
        return state, state.obs[:3]

    episode = jax.jit(lambda state: jax.lax.scan(step, state, None, length=EPISODE_LENGTH)[1])
    ours = np.concatenate([np.asarray(start.obs[None, :3]), np.asarray(episode(start))])
    theirs = np.array(panda_gym_motion()["saturated"]["down_ee_m"])
    gap = np.linalg.norm(ours - theirs, axis=-1)
    step_gap = np.abs(np.linalg.norm(np.diff(ours, axis=0), axis=-1)
                      - np.linalg.norm(np.diff(theirs, axis=0), axis=-1))  # fmt: skip
    print(f"held -z: lowest z {ours[:, 2].min():.4f} m (panda-gym {theirs[:, 2].min():.4f}), "
          f"ends at {np.round(ours[-1], 4)} (panda-gym {np.round(theirs[-1], 4)}), "
          f"{gap[-1]:.4f} m apart; per-step displacement gap {step_gap.max():.4f} m")  # fmt: skip
    assert ours[:, 2].min() > -0.002  # the ee stays above the table (measured -0.2 mm)
    assert np.abs(ours[10:, 2] - theirs[10:, 2]).max() < 0.005  # at rest: measured 3.2 mm
    assert gap[-1] < 0.012  # measured 8.8 mm, most of it along x (the slide)
    assert step_gap.max() < 0.004  # measured 2.8 mm (the first step, as in test_panda_env)
