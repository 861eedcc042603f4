"""A committed exported Panda policy in panda-gym's PandaReach-v3 (PyBullet) beside our
env: the two tasks' interfaces map one to one (observation layout, action scale,
substeps, episode length, goal box, threshold, base), from the same goals the first
step's observation and displacement agree, and so do most episodes' outcomes.

panda-gym and pybullet are not dependencies of the project: without them the module
is skipped. Our side runs the closed-form Panda (the MJX Panda's dynamics, compiled
in seconds); `tools/panda_gym_transfer.py` gives the MJX env's figures over 500
episodes. The policy is one that is not at the ceiling, where a mismatch would show."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("panda_gym")

from envs import make_env  # noqa: E402
from mjxher.trained.policy import NumpyPolicy  # noqa: E402
from tools.panda_gym_transfer import (  # noqa: E402
    Args,
    PandaGym,
    compare,
    interface_matches,
    main,
    our_interface,
)

REFERENCE = Path(__file__).parent / "reference"
WEAK = REFERENCE / "policy_panda_motors_epoch3.npz"
EPISODES = 24


@pytest.fixture(scope="module")
def env():
    return make_env("panda-reach-analytic", control="ee")


@pytest.fixture(scope="module")
def sim():
    sim = PandaGym(threshold=0.05)
    yield sim
    sim.close()


def test_the_interfaces_map_one_to_one(env, sim):
    ours, theirs = our_interface(env), sim.interface()
    # panda-gym's IK target is the ee position + 0.05 m x action, on every axis
    np.testing.assert_allclose(theirs["action_scale_m"], [0.05] * 3, atol=1e-7, rtol=0)
    assert theirs["observation"] == {"observation": [6], "achieved_goal": [3],
                                     "desired_goal": [3]}  # fmt: skip
    assert theirs["substeps"] * theirs["timestep_s"] == pytest.approx(0.04)
    matches = interface_matches(ours, theirs)
    assert set(matches) >= {"action_scale_m", "base_position", "episode_steps", "goal_high",
                            "goal_low", "neutral_joints", "substeps", "threshold",
                            "timestep_s", "achieved_goal_is_observation_0_3"}  # fmt: skip
    assert all(matches.values()), matches


def test_same_goals_give_the_same_start_first_step_and_outcomes(env, sim):
    policy = NumpyPolicy.load(WEAK)
    result = compare(policy, env, sim, EPISODES, seed=0, own_resets=False)
    print({k: v for k, v in result.items() if not k.endswith("successes")})
    # The very same state: the neutral pose's ee (PyBullet's FK beside ours in float32)
    # and the goal.
    assert result["reset_obs_max_error"] < 1e-5
    first = result["first_step"]
    # The same first action moves the ee the same way: the same direction, and as far
    # to within 10% (PyBullet's multibody against MuJoCo's equations).
    assert first["displacement_median_cosine"] > 0.99
    assert 0.9 < first["displacement_median_ratio"] < 1.1
    assert first["ee_position_max_error_m"] < 0.005
    # A policy that is not at the ceiling: most episodes end the same way in both.
    assert 0.2 < result["ours_success"] < 0.9
    assert result["episodes_agreeing"] >= 0.75
    assert abs(result["same_goals_success"] - result["ours_success"]) <= 0.25


def test_a_policy_that_is_not_panda_ee_is_refused(capsys):
    reacher = REFERENCE / "exported_reacher_epoch1.npz"
    assert main(Args(policies=(reacher,), episodes=1)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "reacher" in err and len(err.splitlines()) == 1
