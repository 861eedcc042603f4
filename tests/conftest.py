"""Shared fixtures: the envs are built once per session (MJX model upload is not free)."""

import os
import time
from pathlib import Path

import pytest

from envs import make_env


@pytest.fixture(scope="session")
def reacher():
    return make_env("reacher")


# One persistent XLA cache for every test process of every pytest run of this clone (the
# xdist workers, train.py subprocesses, the long tier after the default one): identical
# programs (a resumed run, a sweep row's single-run twin, a fixture both tiers use)
# compile once. MJX programs take a minute on 2 cores. MJXHER_TEST_CACHE moves it.
CACHE = Path(
    os.environ.get("MJXHER_TEST_CACHE", Path(__file__).parents[1] / ".pytest_cache" / "xla")
)


@pytest.fixture(scope="session", autouse=True)
def compilation_cache():
    import jax

    CACHE.mkdir(parents=True, exist_ok=True)
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(CACHE)  # subprocesses: this, not ~/.cache
    jax.config.update("jax_compilation_cache_dir", str(CACHE))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# The files that take longest on two cores, slowest first. xdist hands each worker whole
# files (--dist loadfile) in this order (--no-loadscope-reorder, pyproject.toml), so a long
# file does not start last and leave the other worker idle at the end.
SLOWEST_FIRST = (
    "test_wide_cpu_programs.py",  # the long tier's longest: ten fresh processes
    "test_panda_motion.py",
    "test_panda_env.py",
    "test_object_tasks_vs_panda_gym.py",  # three MJX rollouts of 400 envs
    "test_sweep.py",
    "test_training.py",
    "test_panda_push.py",
    "test_object_fidelity.py",
    "test_panda_pick_and_place.py",
    "test_reacher_env.py",
    "test_panda_slide.py",
    "test_reacher_analytic.py",
    "test_eval.py",
    "test_panda_analytic.py",
    "test_panda_gym_transfer.py",
    "test_distributed.py",
)


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: order kept within


# Progress while XLA compiles: -q prints one dot per finished test, and a file's first test
# can compile for minutes on 2 cores, so the terminal says when each test file starts.
_progress = {"started": set(), "config": None, "t0": 0.0}


def pytest_configure(config):
    _progress["config"] = config
    _progress["t0"] = time.monotonic()


def pytest_runtest_logstart(nodeid, location):
    path = nodeid.split("::")[0]
    reporter = _progress["config"].pluginmanager.get_plugin("terminalreporter")
    if path in _progress["started"] or reporter is None or os.environ.get("PYTEST_XDIST_WORKER"):
        return
    _progress["started"].add(path)
    minutes = (time.monotonic() - _progress["t0"]) / 60
    reporter.write_line(f"[{minutes:4.1f} min] {path} started")
