"""Env names that the command line and the library accept."""

from __future__ import annotations

from envs.base import GoalEnv


def _reacher() -> type[GoalEnv]:
    from envs.reacher import Reacher

    return Reacher


def _reacher_analytic() -> type[GoalEnv]:
    from envs.reacher_analytic import ReacherAnalytic

    return ReacherAnalytic


def _panda_reach() -> type[GoalEnv]:
    from envs.panda import PandaReach

    return PandaReach


def _panda_reach_analytic() -> type[GoalEnv]:
    from envs.panda_analytic import PandaReachAnalytic

    return PandaReachAnalytic


def _panda_push() -> type[GoalEnv]:
    from envs.panda_push import PandaPush

    return PandaPush


def _panda_slide() -> type[GoalEnv]:
    from envs.panda_slide import PandaSlide

    return PandaSlide


def _panda_pick_and_place() -> type[GoalEnv]:
    from envs.panda_pick_and_place import PandaPickAndPlace

    return PandaPickAndPlace


# Imported on first use: a Panda run need not load the Reacher, nor --help either.
_FACTORIES = {
    "reacher": _reacher,
    "reacher-analytic": _reacher_analytic,
    "panda-reach": _panda_reach,
    "panda-reach-analytic": _panda_reach_analytic,
    "panda-push": _panda_push,
    "panda-slide": _panda_slide,
    "panda-pick-and-place": _panda_pick_and_place,
}

ENV_NAMES = tuple(_FACTORIES)


def env_class(name: str) -> type[GoalEnv]:
    """The class of the env called `name` (its defaults, without building a model)."""
    if name not in _FACTORIES:
        raise ValueError(f"unknown env {name!r}; choose one of {', '.join(ENV_NAMES)}")
    return _FACTORIES[name]()


def make_env(name: str, control: str = "ee") -> GoalEnv:
    """Build the env called `name` with its control (`ee` or `joints`: Panda's; the
    Reacher's actions are torques). Reward and success are the run's (`envs.goals`)."""
    kwargs = {"control": control} if name.startswith("panda") else {}
    return env_class(name)(**kwargs)
