"""Shared fixtures: the envs are built once per session (MJX model upload is not free)."""

import pytest

import mjxher  # noqa: F401  (sets the XLA CPU flags before jax starts)
from envs import make_env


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
