"""Env names that the command line and the library accept."""

from __future__ import annotations

from envs.base import GoalEnv


def _reacher(**kwargs) -> GoalEnv:
    from envs.reacher import Reacher

    return Reacher(**kwargs)


_FACTORIES = {"reacher": _reacher}
ENV_NAMES = tuple(_FACTORIES)


def make_env(name: str, reward_type: str = "sparse", threshold: float | None = None) -> GoalEnv:
    """Build the env called `name` with the given reward type and success threshold."""
    if name not in _FACTORIES:
        raise ValueError(f"unknown env {name!r}; choose one of {', '.join(ENV_NAMES)}")
    return _FACTORIES[name](reward_type=reward_type, threshold=threshold)
