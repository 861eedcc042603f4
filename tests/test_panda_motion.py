"""The Panda's ee control moves as panda-gym's: bounded at the workspace's edge, and as
far per step as PyBullet's motors move panda-gym's arm for random actions.

panda-gym's figures come from tools/panda_gym_motion.py's committed results
(PyBullet is not a test dependency); ours are measured here with the same functions.
"""

import numpy as np
import pytest
from panda_gym_reference import panda_gym_motion

from envs import make_env
from tools.panda_gym_motion import Args, measure_ours

# Over panda-gym's 10,000 random steps its ee moved at most 0.083 m, ours 0.096 m (the
# arm's speed carries over between steps); held saturated actions, 0.059 m in both.
MAX_RANDOM_STEP_M = 0.1
MAX_SATURATED_STEP_M = 0.065
# moved / commanded for random actions: panda-gym 0.638, ours 0.681 (0.684 and 0.695
# 3 cm or more above the table, where panda-gym's fingers do not touch its table).
RATIO_TOLERANCE = 0.06


@pytest.fixture(scope="module")
def motion():
    """1,000 random-action episodes and the six saturated ones, on the closed-form
    Panda: test_panda_analytic holds the MJX env to it step by step (3e-7 m), and an
    MJX program of these rollouts would compile for minutes on CI's two cores."""
    name = "panda-reach-analytic"
    return name, measure_ours(make_env(name), Args(episodes=1000, panda_gym=False))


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
