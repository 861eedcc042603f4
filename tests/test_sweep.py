"""Sweeps: grids, one program per static setting, exactness against single runs, sharding,
and what a sweep survives (a stop, a resume with other settings, a second process, a
diverging run).

They use the closed-form Reacher's tiny protocol (tests/protocols.py); training through
MJX is tested in test_training.py and for Panda."""

import dataclasses
import json
import os
import shlex
import shutil
import signal
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fresh_process import run_script
from protocols import (
    NO_CHECKPOINTS,
    THREE_STRATEGIES,
    TINY,
    TINY_FLAGS,
    cli,
    one_error_line,
    train_process,
    truncate,
)

from mjxher import ConfigError
from mjxher.host.grid import SweepConfig, expand, group_runs
from mjxher.host.lock import DirectoryLock
from mjxher.host.options import RunOptions
from mjxher.host.programs import Program
from mjxher.host.run import train
from mjxher.host.sweep import run_sweep
from mjxher.host.tables import read_table, write_table

COMPARED = ["eval_success_rate", "eval_return", "eval_final_distance", "critic_loss",
            "actor_loss", "q_mean", "entropy", "train_success_rate"]  # fmt: skip


def test_grid_is_the_cartesian_product_times_seeds():
    sweep = SweepConfig(base=TINY, grid=("strategy=kfinal,future", "k=1,2,4", "alpha=0.05,0.1"),
                        seeds=3)  # fmt: skip
    runs = expand(sweep)
    assert len(runs) == 2 * 3 * 2 * 3
    assert {(r.strategy, r.k, r.alpha, r.seed) for r in runs} == {
        (s, k, a, seed) for s in ("kfinal", "future") for k in (1, 2, 4) for a in (0.05, 0.1)
        for seed in (0, 1, 2)
    }  # fmt: skip
    assert len(group_runs(runs)) == 1  # all traced: one program
    assert len(group_runs(expand(SweepConfig(base=TINY, grid=("reward=sparse,dense",))))) == 1


def test_strategies_without_k_run_once_in_a_k_grid():
    runs = expand(SweepConfig(base=TINY, grid=("strategy=none,final,future", "k=2,4,8"), seeds=2))
    # final relabels as kfinal with k = 1 and none not at all, whatever k says: one setting
    # each, at the k that describes it, beside future's three
    assert sorted({(r.strategy, r.k) for r in runs}) == [
        ("final", 1), ("future", 2), ("future", 4), ("future", 8), ("none", 0)
    ]  # fmt: skip
    assert len(runs) == 5 * 2
    assert {r.k for r in expand(SweepConfig(base=TINY, grid=("strategy=final,future",)))} == {
        TINY.k
    }  # without a k axis every run keeps the base k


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
    program = Program(expand(SweepConfig(base=big, seeds=4)))
    plan = program.check_memory(limit_bytes=10 * 2**30)
    episodes = 1_000_000 // TINY.steps  # float32 obs and actions, two int32 counters
    assert plan["buffer"] == 4 * episodes * ((TINY.steps + 1) * 10 + TINY.steps * 2) + 8
    with pytest.raises(ConfigError, match="fewer runs per device.*--buffer-capacity"):
        program.check_memory(limit_bytes=100 * 2**20)


def test_a_single_runs_memory_is_checked_as_a_sweeps():
    program = Program.of_run(TINY)
    plan = program.check_memory(limit_bytes=10 * 2**30)
    # a batch of observations before and after and actions, and one hidden layer of it
    assert plan["batch"] == 4 * TINY.batch_size * (2 * 10 + 2 + max(TINY.hidden_sizes))
    assert plan["need_bytes"] >= plan["buffer"] + plan["batch"]
    with pytest.raises(ConfigError, match="the run needs at least.*--batch-size"):
        program.check_memory(limit_bytes=2**14)


GRID = ("strategy=future,final", "alpha=0.05,0.2", "reward=sparse,dense")


@pytest.fixture(scope="module")
def stopped_and_resumed(tmp_path_factory):
    """A 2-epoch sweep from the command line, with its default (timestamped) name, stopped
    by Ctrl-C while epoch 1 computes; then the command it printed to resume it; and the
    same sweep straight, for reference."""
    out = tmp_path_factory.mktemp("sweep")
    argv = ["sweep", *TINY_FLAGS, "--epochs", "2", "--out-dir", str(out), "--grid", *GRID]
    real_dispatch, dispatched = Program.dispatch, []

    def dispatch_then_ctrl_c(self, state):
        result = real_dispatch(self, state)
        dispatched.append(1)
        if len(dispatched) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # while epoch 1 computes
        return result

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Program, "dispatch", dispatch_then_ctrl_c)
        code, stopped, _ = cli(*argv)
    (sweep_dir,) = out.iterdir()
    stopped_rows = read_table(sweep_dir / "results.csv")
    stopped_timings = json.loads((sweep_dir / "timings.json").read_text())
    resume = shlex.split(stopped.splitlines()[-1].removeprefix("resume with: "))
    resumed_code, resumed, _ = cli(*resume[2:])
    base = dataclasses.replace(TINY, epochs=2)
    sweep = SweepConfig(base=base, options=RunOptions(out_dir=out), grid=GRID, name=sweep_dir.name)
    straight = run_sweep(dataclasses.replace(sweep, name="straight"), lambda *_: None)
    result = {"dir": str(sweep_dir), "rows": read_table(sweep_dir / "results.csv")}
    return SimpleNamespace(sweep=sweep, argv=argv, code=code, stopped=stopped,
                           stopped_rows=stopped_rows, stopped_timings=stopped_timings,
                           resume=resume, resumed_code=resumed_code, resumed=resumed,
                           result=result, straight=straight)  # fmt: skip


@pytest.fixture(scope="module")
def sweep_result(stopped_and_resumed):
    return stopped_and_resumed.sweep, stopped_and_resumed.result


@pytest.mark.long  # compiles a single run beside the sweep
def test_sweep_row_equals_the_single_run_with_its_settings(sweep_result, tmp_path):
    sweep, result = sweep_result
    runs = expand(sweep)
    for index in (0, 7):  # future, alpha 0.05, sparse; final, alpha 0.2, dense
        run = dataclasses.replace(runs[index], epochs=1)
        options = dataclasses.replace(NO_CHECKPOINTS, out_dir=tmp_path, run_name=f"single{index}")
        train(run, options, print_fn=lambda *_: None, tensorboard=False)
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
                   "reward", "seed", "epoch", "eval_success_rate", "diverged"):  # fmt: skip
        assert column in header
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 8 and "final_success_mean" in summary[0]
    assert "first_epoch_90_mean" in summary[0] and "diverged" in summary[0]


def test_a_damaged_results_csv_loses_only_a_cut_row_or_is_one_clear_error(sweep_result, tmp_path):
    _, result = sweep_result
    text = (Path(result["dir"]) / "results.csv").read_text()
    whole = read_table(Path(result["dir"]) / "results.csv")
    cut = tmp_path / "results.csv"
    cut.write_text(text[: len(text) - 40])  # killed mid-row: that row is not one
    assert read_table(cut) == whole[:-1]
    lines = text.splitlines(keepends=True)
    cut.write_text(lines[0] + lines[1][:30] + "\n" + "".join(lines[2:]))
    with pytest.raises(ConfigError, match=r"results.csv, line 2, is damaged"):
        read_table(cut)


def test_results_csv_reads_back_to_the_rows_and_the_bytes_it_was_written_from(
    stopped_and_resumed, tmp_path
):
    """The one reader and writer of every table (tables.read_table, write_table)."""
    straight = stopped_and_resumed.straight
    path = Path(straight["dir"]) / "results.csv"
    rows = read_table(path)
    assert rows == straight["rows"]
    assert {type(rows[0][name]) for name in ("run", "k", "seed", "epoch")} == {int}
    assert (rows[0]["strategy"], rows[0]["diverged"]) == ("future", False)
    write_table(tmp_path / "results.csv", rows)
    assert (tmp_path / "results.csv").read_bytes() == path.read_bytes()


def test_a_sweep_whose_results_csv_was_cut_resumes_to_the_same_rows(sweep_result, tmp_path):
    """The cut row's run lacks its last epoch: its program resumes from the epoch before
    and writes the same numbers again."""
    sweep, result = sweep_result
    copy = tmp_path / Path(result["dir"]).name
    shutil.copytree(result["dir"], copy)
    text = (copy / "results.csv").read_text()
    (copy / "results.csv").write_text(text[: len(text) - 40])
    lines = []
    again = run_sweep(dataclasses.replace(sweep, options=dataclasses.replace(
        sweep.options, out_dir=tmp_path), name=copy.name), lines.append)  # fmt: skip
    assert any("resumed at epoch 1" in line for line in lines), lines
    untimed = lambda rows: [{k: v for k, v in r.items() if k != "epoch_seconds"} for r in rows]  # noqa: E731
    assert sorted(untimed(again["rows"]), key=str) == sorted(untimed(result["rows"]), key=str)


def test_no_readable_checkpoint_of_a_sweep_prints_our_line_only(stopped_and_resumed, tmp_path):
    """Both checkpoints cut short: orbax gives up on reads still in flight, hundreds of
    coroutines that raise as they are discarded; the user reads the one error line, and
    no file of the sweep changes (its sweep.json and tables were rewritten before)."""
    copy = tmp_path / Path(stopped_and_resumed.result["dir"]).name
    shutil.copytree(stopped_and_resumed.result["dir"], copy)
    for step in ("1", "2"):
        truncate(copy / "checkpoints" / "program-0" / step)
    files = lambda: {p: p.read_bytes() for p in copy.rglob("*") if p.name != ".lock"  # noqa: E731
                     and p.is_file()}  # fmt: skip
    before = files()
    done = train_process("sweep", *TINY_FLAGS, "--epochs", 3, "--out-dir", tmp_path,
                         "--grid", *GRID, "--name", copy.name)  # fmt: skip
    assert done.returncode == 1 and "no checkpoint of" in one_error_line(done.stderr)
    assert files() == before


def test_a_stopped_sweep_keeps_its_epoch_and_prints_the_command_that_resumes_it(
    stopped_and_resumed,
):
    """Ctrl-C during epoch 1: epoch 1 is finished and kept, the exit code is 130, and the
    printed command (with the timestamped --name) resumes to the straight sweep's
    numbers, bit for bit."""
    run = stopped_and_resumed
    assert run.code == 130 and "done (interrupted)" in run.stopped
    name = Path(run.result["dir"]).name
    assert name.startswith("sweep-")
    assert run.resume == ["python", "train.py", *run.argv, "--name", name]
    assert {row["epoch"] for row in run.stopped_rows} == {1}
    assert sorted(row["run"] for row in run.stopped_rows) == list(range(8))
    # The stopped call still reports the time of the epoch it finished.
    assert [t["epochs_trained"] for t in run.stopped_timings] == [1]
    assert run.stopped_timings[0]["train_s"] > 0
    assert run.resumed_code == 0 and "resumed at epoch 1" in run.resumed
    rows = run.result["rows"]
    assert [row for row in rows if row["epoch"] == 1] == run.stopped_rows
    straight = [{k: v for k, v in row.items() if k != "epoch_seconds"}
                for row in run.straight["rows"]]  # fmt: skip
    assert [{k: v for k, v in row.items() if k != "epoch_seconds"} for row in rows] == straight


def test_a_sweep_with_other_settings_is_refused_before_anything_changes(stopped_and_resumed):
    run = stopped_and_resumed
    out = Path(run.result["dir"])
    before = {name: (out / name).read_bytes() for name in ("sweep.json", "results.csv")}
    other = dataclasses.replace(run.sweep, grid=("strategy=future",))
    with pytest.raises(ConfigError, match="different sweep"):
        run_sweep(other, lambda *_: None)
    cycles = dataclasses.replace(run.sweep, base=dataclasses.replace(run.sweep.base, cycles=3))
    with pytest.raises(ConfigError, match=r"--cycles \(stored 2, now 3\)"):
        run_sweep(cycles, lambda *_: None)
    assert {name: (out / name).read_bytes() for name in before} == before
    alpha = dataclasses.replace(run.sweep, base=dataclasses.replace(run.sweep.base, alpha=0.3))
    assert run_sweep(alpha, lambda *_: None)["status"] == "finished"  # alpha is swept: no change


def test_a_second_process_on_a_sweep_is_refused(stopped_and_resumed):
    run = stopped_and_resumed
    with (
        DirectoryLock(Path(run.result["dir"])),
        pytest.raises(ConfigError, match=f"in use by another process \\(pid {os.getpid()}\\)"),
    ):
        run_sweep(run.sweep, lambda *_: None)


def test_a_diverging_run_is_marked_and_the_others_are_unharmed(tmp_path):
    """One absurd learning rate among 8 runs: its runs are marked diverged in both tables,
    and every other run's results are bit for bit those of a sweep without it."""
    base = dataclasses.replace(TINY, epochs=2)
    options = dataclasses.replace(NO_CHECKPOINTS, out_dir=tmp_path)
    grids = {rate: ("strategy=future,final", "alpha=0.05,0.2", f"learning_rate=3e-4,{rate}")
             for rate in ("1e3", "1e-3")}  # fmt: skip
    messages = []
    absurd = run_sweep(SweepConfig(base=base, options=options, grid=grids["1e3"], name="absurd"),
                       messages.append)  # fmt: skip
    sane = run_sweep(SweepConfig(base=base, options=options, grid=grids["1e-3"], name="sane"),
                     lambda *_: None)  # fmt: skip
    absurd_runs = [index for index, run in enumerate(expand(SweepConfig(base=base,
                   grid=grids["1e3"]))) if run.learning_rate == 1e3]  # fmt: skip
    assert absurd["diverged"] == absurd_runs == [1, 3, 5, 7] and sane["diverged"] == []
    assert sum("diverged in epoch 1" in message for message in messages) == 4
    rows = read_table(tmp_path / "absurd" / "results.csv")
    assert {row["run"] for row in rows if row["diverged"]} == set(absurd_runs)
    for mine, theirs in zip(rows, sane["rows"], strict=True):
        if mine["run"] not in absurd_runs:
            same = {k: v for k, v in mine.items() if k != "epoch_seconds"}
            assert same == {k: v for k, v in theirs.items() if k != "epoch_seconds"}
    # Per setup, the number of its runs (seeds) that diverged.
    assert [row["diverged"] for row in absurd["summary"]] == [
        int(row["learning_rate"] == 1e3) for row in absurd["summary"]
    ]


SHARDED_SCRIPT = """
import json, sys
from mjxher import TrainConfig
from mjxher.host.grid import SweepConfig
from mjxher.host.options import RunOptions
from mjxher.host.sweep import run_sweep
base = TrainConfig(**json.loads(sys.argv[1]))
options = RunOptions(out_dir=sys.argv[2], checkpoint=False)
sweep = SweepConfig(base=base, options=options, grid=tuple(json.loads(sys.argv[3])), devices=4,
                    name="d4")
print(json.dumps(run_sweep(sweep, print_fn=lambda *_: None)["rows"]))
"""


@pytest.mark.slow  # test_distributed shards the same three runs (one padding) over two devices
def test_sharded_sweep_equals_unsharded(tmp_path):
    """Three runs over four CPU devices of one process (one padding run), in a fresh
    process, against one device here (test_distributed's one-process sweep)."""
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"
    settings = dataclasses.asdict(TINY)
    grid = json.dumps(THREE_STRATEGIES)
    sharded = run_script(
        SHARDED_SCRIPT, json.dumps(settings), tmp_path, grid, XLA_FLAGS=flags, JAX_PLATFORMS="cpu"
    )
    options = dataclasses.replace(NO_CHECKPOINTS, out_dir=tmp_path)
    single = run_sweep(SweepConfig(base=TINY, options=options, grid=THREE_STRATEGIES, name="d1"),
                       lambda *_: None)  # fmt: skip
    assert len(sharded) == len(single["rows"]) == 3
    for a, b in zip(sharded, single["rows"], strict=True):
        for name in COMPARED:
            np.testing.assert_allclose(a[name], b[name], rtol=1e-5, atol=1e-6, err_msg=name)
