"""MJX goal-reaching tasks and their registry."""

from envs.base import REWARD_TYPES, GoalEnv
from envs.registry import ENV_NAMES, make_env

__all__ = ["ENV_NAMES", "REWARD_TYPES", "GoalEnv", "make_env"]
