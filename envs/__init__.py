"""MJX goal-reaching tasks and their registry."""

import contextlib
import io

# mujoco.mjx prints "Failed to import warp" when the optional warp-lang package is
# absent; mjxher uses MJX's JAX implementation only, so that line is noise.
with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401

from envs.base import GoalEnv  # noqa: E402
from envs.goals import REWARD_TYPES  # noqa: E402
from envs.registry import ENV_NAMES, env_class, make_env  # noqa: E402

__all__ = ["ENV_NAMES", "REWARD_TYPES", "GoalEnv", "env_class", "make_env"]
