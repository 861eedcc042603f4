"""The object tasks against panda-gym's own PyBullet envs (PandaPush-v3, PandaSlide-v3,
PandaPickAndPlace-v3, ee control): the same scripted policies and random actions.

panda-gym's side is `tests/reference/panda_gym_objects.json` (PyBullet is not a test
dependency; `python -m tools.make_panda_gym_object_reference` made it). Ours runs from
the reference's resets (each episode's goal and object start, panda-gym's seeded draws)
and the same random actions, all of a task's episodes in one compiled program (both
policies in one batch). The goals the project set: scripted final-step success within 5
percentage points of panda-gym's and the object's mean xy travel within 10%; for random
actions the same 10% on the object's travel and on the ee's mean motion per step, and the
share of episodes whose object moved more than 1 cm within 10 points. A goal a task does
not meet is a strict xfail whose reason has the numbers measured when it was set (200
paired episodes, CPU, jax 0.11.2): a run that meets it fails as XPASS, so that the mark
goes (docs/TASKS.md#against-panda-gyms-own-envs).
"""

import functools
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from envs import make_env
from tools.make_panda_gym_object_reference import (
    TASKS,
    episode_summary,
    our_episodes,
    random_actions,
)

REFERENCE = json.loads((Path(__file__).parent / "reference" / "panda_gym_objects.json").read_text())
SUCCESS_POINTS = 0.05  # the project's goals
TRAVEL_RATIO = 0.10
EE_STEP_RATIO = 0.10
MOVED_POINTS = 0.10

pytestmark = pytest.mark.long  # three MJX rollout programs, 1.5-2 minutes each to compile
# Slide's gap, from panda-gym's first 20 episodes: lowering toward the strike point (1 mm
# behind the puck) knocks the puck in 13 (at step 7 to 9; 10 never stand ready to strike
# again); where it strikes as planned (7), the puck goes 1-22% farther than the goal's
# distance (the response fit is ours) and stops 4-10.5 cm from it.
SLIDE_SCRIPTED = "the scripted striker is fitted to our puck: in panda-gym the approach "


def tasks(gaps: dict[str, str]) -> list:
    """TASKS' names as parameters, a strict xfail (its AssertionError) on each of `gaps`,
    its reason the measured gap."""
    return [
        pytest.param(name, marks=pytest.mark.xfail(raises=AssertionError, strict=True,
                                                   reason=gaps[name]))
        if name in gaps else name
        for name in TASKS
    ]  # fmt: skip


@pytest.fixture(scope="module")
def ours():
    """Our episodes' summaries of a task, `ours(name)`, its program compiled once."""
    return functools.cache(_ours)


def _ours(name: str) -> dict:
    """Our episodes' summaries ({"scripted", "random"}) from the reference's resets."""
    entry, task = REFERENCE["tasks"][name], TASKS[name]
    goals, objects = np.asarray(entry["goals"]), np.asarray(entry["objects"])
    seed = int(REFERENCE["meta"]["reset_seeds"].split()[0])
    actions = random_actions(seed, len(goals), task.action_size)
    episodes = our_episodes(name, goals, objects, actions)
    return {policy: episode_summary(task, *episodes[policy]) for policy in episodes}


def theirs(name: str, policy: str) -> dict:
    return REFERENCE["tasks"][name][policy]


@pytest.mark.parametrize("name", TASKS)
def test_the_reference_and_our_layout_agree(name):
    """Our observation is panda-gym's flat one (observation, then desired goal) where the
    policies and the summaries read it; the reference is what its tool says it is."""
    env, task = make_env(name), TASKS[name]
    assert env.observation_size == task.goal_slice.stop
    assert env.action_size == task.action_size
    obs = jnp.arange(env.observation_size, dtype=jnp.float32)
    np.testing.assert_array_equal(env.achieved_goal(obs), obs[task.object_slice])
    np.testing.assert_array_equal(env.desired_goal(obs), obs[task.goal_slice])
    meta, entry = REFERENCE["meta"], REFERENCE["tasks"][name]
    assert meta["panda_gym"]["panda-gym"] == "3.0.7"
    assert (meta["control_type"], meta["reward_type"]) == ("ee", "sparse")
    assert entry["panda_gym_id"] == env.reference_task
    assert len(entry["goals"]) == len(entry["objects"]) == meta["episodes"]
    assert theirs(name, "scripted")["episodes"] == meta["episodes"]


def _check(measured: float, reference: float, tolerance: float, what: str):
    assert abs(measured - reference) <= tolerance, (
        f"{what}: ours {measured:.4f}, panda-gym {reference:.4f}, goal within {tolerance}"
    )


def _mean_ratio(ours, name: str, policy: str, measure: str) -> float:
    """Our mean of a summary's `measure` over panda-gym's, for one task and policy."""
    return ours(name)[policy][measure]["mean"] / theirs(name, policy)[measure]["mean"]


SCRIPTED_SUCCESS_GAPS = {
    "panda-slide": "ours 90.0%, panda-gym 14.0%: " + SLIDE_SCRIPTED + "knocks the puck in "
    "13 of 20 episodes and a strike sends it 1-22% too far",
}
SCRIPTED_TRAVEL_GAPS = {
    "panda-slide": "mean travel ours 44.2 cm, panda-gym 30.1 cm (1.47 x; medians 44.4, 32.1 cm): "
    + SLIDE_SCRIPTED
    + "knocks the puck, which then travels 1.5-20 cm",
}
RANDOM_TRAVEL_GAPS = {
    "panda-push": "mean travel ours 6.57 cm, panda-gym 4.82 cm (1.36 x) with the same share "
    "moved (26%, 27%): our hand model kicks the cube harder",
    "panda-slide": "mean travel ours 26.6 cm, panda-gym 15.3 cm (1.74 x), shares moved 28.5%, "
    "29.5%; off the table 17% against 10.5%: our hand model kicks the puck harder",
}


@pytest.mark.parametrize("name", tasks(SCRIPTED_SUCCESS_GAPS))
def test_scripted_success_within_5_points(ours, name):
    _check(ours(name)["scripted"]["success"], theirs(name, "scripted")["success"],
           SUCCESS_POINTS, "scripted final-step success")  # fmt: skip


@pytest.mark.parametrize("name", tasks(SCRIPTED_TRAVEL_GAPS))
def test_scripted_object_travel_within_10_percent(ours, name):
    _check(_mean_ratio(ours, name, "scripted", "displacement"), 1.0, TRAVEL_RATIO,
           "scripted mean object xy travel, ours over panda-gym's")  # fmt: skip


@pytest.mark.parametrize("name", TASKS)
def test_random_ee_motion_per_step_within_10_percent(ours, name):
    _check(_mean_ratio(ours, name, "random", "ee_step"), 1.0, EE_STEP_RATIO,
           "random actions' mean ee step, ours over panda-gym's")  # fmt: skip


@pytest.mark.parametrize("name", tasks(RANDOM_TRAVEL_GAPS))
def test_random_object_travel_within_10_percent(ours, name):
    _check(_mean_ratio(ours, name, "random", "displacement"), 1.0, TRAVEL_RATIO,
           "random actions' mean object xy travel, ours over panda-gym's")  # fmt: skip


@pytest.mark.parametrize("name", TASKS)
def test_random_object_moved_share_within_10_points(ours, name):
    mine, reference = ours(name)["random"], theirs(name, "random")
    _check(mine["displacement"]["moved_share"], reference["displacement"]["moved_share"],
           MOVED_POINTS, "random actions' share of episodes whose object moved > 1 cm")  # fmt: skip
