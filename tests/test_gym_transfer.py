"""The committed exported Reacher policies in Gymnasium's own Reacher-v5 (MuJoCo's C
library) beside our env: from the same start states the two agree episode by episode,
and from Gymnasium's own resets the policy succeeds as often as in ours.

Our side runs the closed-form Reacher (the MJX Reacher's model and physics, equal to
it and to Gymnasium to 1.7e-7 in float64: test_reacher_env.py), which compiles in
seconds; `tools/gym_transfer.py` gives the MJX env's figures. One policy is at
the ceiling (epoch 3) and one is not (epoch 1), where a mismatch of observation
layout, action scale, frame skip or reset distribution would show."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest

from mjxher.trained.policy import NumpyPolicy
from tools.gym_transfer import SparseGoalReacher, compare

REFERENCE = Path(__file__).parent / "reference"
EPISODES = 200


@pytest.fixture(scope="module")
def transfer() -> dict:
    results = {}
    for epoch in (1, 3):
        policy = NumpyPolicy.load(REFERENCE / f"exported_reacher_epoch{epoch}.npz")
        results[epoch] = compare(policy, EPISODES, seed=0, ours_env="reacher-analytic")
    return results


def test_same_start_states_give_the_same_episodes(transfer):
    for epoch, result in transfer.items():
        print(epoch, {k: v for k, v in result.items() if not k.endswith("successes")})
        assert result["reset_obs_max_error"] < 1e-6  # the very same start states
        assert result["first_step_obs_max_error"] < 1e-3  # float32 beside float64
        assert result["episodes_agreeing"] >= 0.98
        assert result["same_starts_success"] >= 0.95 * result["ours_success"]


def test_gymnasiums_own_resets_give_at_least_90_percent_of_our_success(transfer):
    assert 0.4 <= transfer[1]["ours_success"] <= 0.8  # not at the ceiling
    assert transfer[3]["ours_success"] >= 0.97
    for result in transfer.values():
        assert result["own_resets_success"] >= 0.9 * result["ours_success"]


def test_sparse_goal_wrapper_rewards_the_fingertip_within_the_threshold():
    env = SparseGoalReacher(gymnasium.make("Reacher-v5"), threshold=0.015)
    # Arm straight along x: the fingertip is at (0.21, 0).
    for target, reward in (((0.21, 0.0), 0.0), ((0.21, 0.02), -1.0), ((0.0, 0.1), -1.0)):
        obs = env.reset_to(np.array([0.0, 0.0, *target]), np.zeros(4))
        np.testing.assert_allclose(obs[4:6], target)
        obs, got, terminated, truncated, info = env.step(np.zeros(2))
        assert got == reward and info["is_success"] == (reward == 0.0)
        assert info["distance"] == pytest.approx(np.linalg.norm(obs[8:10]))
