"""Shared fixtures: the envs are built once per session (MJX model upload is not free)."""

import os

import pytest

# XLA CPU's Eigen thread pool can wedge on large vmapped programs (here: a vmapped
# mjx.step over 1,000 states, in process and in fresh processes, on 2 loaded cores:
# every XLA thread idle, the result never ready). Single-threaded Eigen is reported
# to avoid such hangs on vmapped graphs; with two test workers on two cores it costs
# little. Fresh processes and train.py subprocesses inherit it. fresh_process.py also
# gives each fresh process a time limit.
if "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
    ).strip()

import mjxher  # noqa: E402, F401  (sets the XLA CPU flags before jax starts)
from envs import make_env  # noqa: E402


@pytest.fixture(scope="session")
def reacher():
    return make_env("reacher")


@pytest.fixture(scope="session", autouse=True)
def compilation_cache(tmp_path_factory):
    """A persistent XLA cache for the session: identical programs (a resumed run, a
    sweep row's single-run twin) compile once. MJX programs take a minute on 2 cores."""
    import os

    import jax

    cache = str(tmp_path_factory.mktemp("xla_cache"))
    os.environ["JAX_COMPILATION_CACHE_DIR"] = cache  # train.py subprocesses: this one, not ~/.cache
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
