"""Sweeps: grids, one program per static setting, exactness against single runs, sharding."""

import dataclasses
import json
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fresh_process import run_script

from mjxher import ConfigError, TrainConfig
from mjxher.grid import SweepConfig, expand, group_runs
from mjxher.run import train
from mjxher.sweep import SweepProgram, run_sweep

# The sweep's machinery does not depend on the env, and the closed-form Reacher
# compiles in seconds where an MJX program takes a minute or more on 2 cores: these
# tests use it. Training through MJX is tested in test_training.py and for Panda.
TINY = TrainConfig(
    env="reacher-analytic", epochs=1, cycles=2, episodes=4, steps=10, updates=4,
    batch_size=32, eval_episodes=8, buffer_capacity=2_000, hidden_sizes=(32, 32),
    checkpoint=False,
)  # fmt: skip
COMPARED = ["eval_success_rate", "eval_return", "eval_final_distance", "critic_loss",
            "actor_loss", "q_mean", "entropy", "train_success_rate"]  # fmt: skip


def test_grid_is_the_cartesian_product_times_seeds():
    sweep = SweepConfig(base=TINY, grid=("strategy=final,future", "k=1,2,4", "alpha=0.05,0.1"),
                        seeds=3)  # fmt: skip
    runs = expand(sweep)
    assert len(runs) == 2 * 3 * 2 * 3
    assert {(r.strategy, r.k, r.alpha, r.seed) for r in runs} == {
        (s, k, a, seed) for s in ("final", "future") for k in (1, 2, 4) for a in (0.05, 0.1)
        for seed in (0, 1, 2)
    }  # fmt: skip
    assert len(group_runs(runs)) == 1  # all traced: one program
    assert len(group_runs(expand(SweepConfig(base=TINY, grid=("reward=sparse,dense",))))) == 1


def test_static_settings_split_programs():
    runs = expand(SweepConfig(base=TINY, grid=("relabel=sample,insert", "strategy=final,future")))
    groups = group_runs(runs)
    # sample mode shares a program; insert mode needs one per strategy (copies differ)
    assert sorted(len(v) for v in groups.values()) == [1, 1, 2]
    dtypes = group_runs(expand(SweepConfig(base=TINY, grid=("hidden_dtype=float32,bfloat16",))))
    assert len(dtypes) == 2


@pytest.mark.parametrize(
    "grid, message",
    [(("k=1,x",), "are not ints"), (("depth=3",), "cannot sweep 'depth'"),
     (("k",), "name=v1,v2"), (("k=-1,2",), "--k must be >= 0"),
     (("reward=sparse,shaped",), "--reward 'shaped' is unknown"),
     (("relabel=insert,later",), "--relabel 'later' is unknown"),
     (("hidden_dtype=float16",), "--hidden-dtype 'float16' is unknown")],
)  # fmt: skip
def test_bad_grids_are_refused(grid, message):
    with pytest.raises(ConfigError, match=message):
        expand(SweepConfig(base=TINY, grid=grid))


def test_memory_plan_refuses_what_cannot_fit_and_names_what_to_shrink():
    big = dataclasses.replace(TINY, buffer_capacity=1_000_000)
    program = SweepProgram(expand(SweepConfig(base=big, seeds=4)))
    plan = program.check_memory(limit_bytes=10 * 2**30)
    episodes = 1_000_000 // TINY.steps  # float32 obs and actions, two int32 counters
    assert plan["buffer"] == 4 * episodes * ((TINY.steps + 1) * 10 + TINY.steps * 2) + 8
    with pytest.raises(ConfigError, match="fewer runs per device.*--buffer-capacity"):
        program.check_memory(limit_bytes=100 * 2**20)


@pytest.fixture(scope="module")
def stopped_and_resumed(tmp_path_factory):
    """A 2-epoch sweep stopped (Ctrl-C) after computing epoch 2 but before saving it,
    then rerun with the same command: what both calls returned and printed."""
    out = tmp_path_factory.mktemp("sweep")
    base = dataclasses.replace(TINY, epochs=2, checkpoint=True, out_dir=out)
    grid = ("strategy=future,final", "alpha=0.05,0.2", "reward=sparse,dense")
    sweep = SweepConfig(base=base, grid=grid, name="s")
    real_epoch, seen = SweepProgram.epoch, []

    def epoch_then_interrupt(self, state):
        state, metrics = real_epoch(self, state)
        seen.append(metrics)
        if len(seen) == 2:
            raise KeyboardInterrupt
        return state, metrics

    first_messages, messages = [], []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(SweepProgram, "epoch", epoch_then_interrupt)
        first = run_sweep(sweep, first_messages.append)
    result = run_sweep(sweep, messages.append)
    return SimpleNamespace(sweep=sweep, first=first["rows"], first_timings=first["timings"],
                           first_messages=first_messages, seen=seen, result=result,
                           messages=messages)  # fmt: skip


@pytest.fixture(scope="module")
def sweep_result(stopped_and_resumed):
    return stopped_and_resumed.sweep, stopped_and_resumed.result


def test_sweep_row_equals_the_single_run_with_its_settings(sweep_result, tmp_path):
    sweep, result = sweep_result
    runs = expand(sweep)
    for index in (0, 7):  # future, alpha 0.05, sparse; final, alpha 0.2, dense
        run = dataclasses.replace(runs[index], epochs=1, checkpoint=False, out_dir=tmp_path,
                                  run_name=f"single{index}")  # fmt: skip
        train(run, print_fn=lambda *_: None, tensorboard=False)
        single = json.loads((tmp_path / f"single{index}" / "metrics.jsonl").read_text())
        row = next(r for r in result["rows"] if r["run"] == index)
        for name in COMPARED:
            # vmapped and unbatched matmuls round differently; the difference stays at
            # float32 rounding over these few updates.
            np.testing.assert_allclose(row[name], single[name], rtol=2e-4, atol=2e-5, err_msg=name)


def test_sweep_writes_tidy_results_and_a_summary(sweep_result):
    sweep, result = sweep_result
    out = Path(result["dir"])
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    for column in ("run", "strategy", "k", "alpha", "learning_rate", "gamma", "tau", "threshold",
                   "reward", "seed", "epoch", "eval_success_rate"):  # fmt: skip
        assert column in header
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 8 and "final_success_mean" in summary[0]
    assert "first_epoch_90_mean" in summary[0]


def test_a_stopped_sweep_resumes_where_it_stopped(stopped_and_resumed):
    """The rerun restores epoch 1's checkpoint and rows, and computes epoch 2 again: the
    same metrics as before the stop, bit for bit."""
    run = stopped_and_resumed
    assert {row["epoch"] for row in run.first} == {1}
    assert "rerun the same command" in run.first_messages[-1]
    assert any("resumed at epoch 1" in m for m in run.messages)
    # The stopped call still reports the time of the epoch it finished.
    assert [t["epochs_trained"] for t in run.first_timings] == [1]
    assert run.first_timings[0]["compile_s"] > 0 and run.first_timings[0]["train_s"] > 0
    assert [t["epochs_trained"] for t in run.result["timings"]] == [1]
    rows = run.result["rows"]
    assert [row for row in rows if row["epoch"] == 1] == run.first  # read back from results.csv
    second = [row for row in rows if row["epoch"] == 2]
    assert sorted(row["run"] for row in second) == list(range(8))  # one program: position = run
    for row in second:
        for name in COMPARED:
            assert row[name] == float(run.seen[1][name][row["run"]]), (name, row["run"])

    other = dataclasses.replace(run.sweep, grid=("strategy=future",))
    with pytest.raises(ConfigError, match="different sweep"):
        run_sweep(other, lambda *_: None)


SHARDED_SCRIPT = """
import dataclasses, json, sys
from mjxher import TrainConfig
from mjxher.grid import SweepConfig
from mjxher.sweep import run_sweep
base = TrainConfig(**json.loads(sys.argv[1]), out_dir=sys.argv[2])
results = {}
for devices in (4, 1):
    sweep = SweepConfig(base=base, grid=("strategy=future,final,kfinal",), devices=devices,
                        name=f"d{devices}")
    results[devices] = run_sweep(sweep, print_fn=lambda *_: None)["rows"]
print(json.dumps(results))
"""


def test_sharded_sweep_equals_unsharded(tmp_path):
    """Three runs over four CPU devices (one padding run) against one device."""
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
    settings = {k: v for k, v in dataclasses.asdict(TINY).items() if k != "out_dir"}
    results = run_script(
        SHARDED_SCRIPT, json.dumps(settings), tmp_path, XLA_FLAGS=flags, JAX_PLATFORMS="cpu"
    )
    sharded, single = results["4"], results["1"]
    assert len(sharded) == len(single) == 3
    for a, b in zip(sharded, single, strict=True):
        for name in COMPARED:
            np.testing.assert_allclose(a[name], b[name], rtol=1e-5, atol=1e-6, err_msg=name)
