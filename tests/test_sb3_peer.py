"""benchmarks/sb3_peer.py: the Stable-Baselines3 peer of experiment 1, end to end.

The tool's dependencies (stable-baselines3, torch, panda-gym) are not the project's: the
run test needs them in this interpreter, or an interpreter that has them named by
SB3_PEER_PYTHON (e.g. a venv of its own), and is skipped otherwise. The missing-dependency
test needs an interpreter without them, as the project's own is.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "benchmarks" / "sb3_peer.py"
DEPS = ("stable_baselines3", "panda_gym", "torch")


def _has_deps() -> bool:
    return all(importlib.util.find_spec(name) is not None for name in DEPS)


def _sb3_python() -> str:
    """An interpreter with the tool's dependencies, or the test is skipped."""
    if os.environ.get("SB3_PEER_PYTHON"):
        return os.environ["SB3_PEER_PYTHON"]
    for name in DEPS:
        pytest.importorskip(name)
    return sys.executable


def _run(python: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([python, str(TOOL), *args], cwd=ROOT, capture_output=True,
                          text=True, env=env, timeout=300)  # fmt: skip


def test_a_tiny_epoch_writes_its_rows_with_the_counts_of_the_protocol(tmp_path):
    python = _sb3_python()
    out = tmp_path / "peer"
    done = _run(python, "--seeds", "0", "1", "--epochs", "2", "--cycles", "1", "--episodes",
                "2", "--updates", "2", "--eval-episodes", "2", "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["seed"]), int(r["epoch"])) for r in rows] == [(0, 1), (1, 1), (0, 2), (1, 2)]
    for row in rows:
        epoch = int(row["epoch"])
        # One cycle = 2 episodes of 50 steps, then 2 updates: SB3's own counters.
        assert int(row["env_steps"]) == epoch * 2 * 50
        assert int(row["updates"]) == epoch * 2
        assert 0.0 <= float(row["eval_success_rate"]) <= 1.0
        assert -50.0 <= float(row["eval_return"]) <= 0.0
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["device"] == "cpu" and provenance["cpu"]
    assert provenance["expected_per_epoch"] == {"env_steps": 100, "updates": 2}
    for name in ("stable-baselines3", "torch", "panda-gym", "pybullet", "gymnasium", "numpy"):
        assert provenance["versions"][name] != "missing"
    assert len(provenance["commit"].removesuffix("-dirty")) == 40


@pytest.mark.skipif(_has_deps(), reason="this interpreter has the tool's dependencies")
def test_without_its_dependencies_the_tool_says_so_in_one_error_line(tmp_path):
    done = _run(sys.executable, "--epochs", "1", "--out", str(tmp_path / "peer"))
    assert done.returncode == 1
    err = done.stderr.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert "pip install stable-baselines3" in err and "panda-gym" in err
    assert not (tmp_path / "peer").exists()
