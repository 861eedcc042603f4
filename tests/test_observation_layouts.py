"""Each env describes its own observation layout; the export only asks it and checks it."""

import types

import pytest

from envs import ENV_NAMES, GoalEnv, env_class
from mjxher.core.config import ConfigError, TrainConfig
from mjxher.trained.export import observation_layout


@pytest.mark.parametrize("name", ENV_NAMES)
def test_every_registered_env_describes_its_observation(name):
    assert env_class(name).observation_layout is not GoalEnv.observation_layout, name


def _env(observation_size: int, layout: dict | None = None):
    """A stand-in env of this observation size that describes `layout`; without one, it
    answers as a `GoalEnv` that describes none."""
    env = types.SimpleNamespace(observation_size=observation_size)
    if layout is None:
        env.observation_layout = types.MethodType(GoalEnv.observation_layout, env)
    else:
        env.observation_layout = lambda steps, threshold: layout
    return env


def test_the_export_refuses_an_env_without_a_layout_or_with_a_short_one():
    config = TrainConfig()
    with pytest.raises(ConfigError, match="no observation layout is known"):
        observation_layout(config, _env(10))
    short = {"observation": [{"name": "q", "slice": [0, 4], "meaning": "angles"}]}
    with pytest.raises(ConfigError, match="covers 4 of the env's 10 observation entries"):
        observation_layout(config, _env(10, short))
    assert observation_layout(config, _env(4, short)) == short
