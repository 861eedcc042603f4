"""Env names that the command line and the library accept."""

from __future__ import annotations

from envs.base import GoalEnv


def _reacher(**kwargs) -> GoalEnv:
    from envs.reacher import Reacher

    return Reacher(**kwargs)


def _panda_reach(**kwargs) -> GoalEnv:
    from envs.panda import PandaReach

    return PandaReach(**kwargs)


_FACTORIES = {"reacher": _reacher, "panda-reach": _panda_reach}

ENV_NAMES = tuple(_FACTORIES)


def make_env(
    name: str, reward_type: str = "sparse", threshold: float | None = None, control: str = "ee"
) -> GoalEnv:
    """Build the env called `name` with its reward type, success threshold and control.

    `control` (`ee` or `joints`) applies to Panda; the Reacher's actions are torques.
    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown env {name!r}; choose one of {', '.join(ENV_NAMES)}")
    kwargs = {"control": control} if name.startswith("panda") else {}
    return _FACTORIES[name](reward_type=reward_type, threshold=threshold, **kwargs)
