"""Shared fixtures: the envs are built once per session (MJX model upload is not free)."""

import pytest

from envs import make_env


@pytest.fixture(scope="session")
def reacher():
    return make_env("reacher")
