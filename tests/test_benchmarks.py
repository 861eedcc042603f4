"""The benchmarks' own logic: what the kernel count reads from optimized HLO, the
tables that sweep_markdown.py makes of a sweep's files, the verdicts of targets.py,
epoch_breakdown.py's shares and reproduce.sh's steps."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest

from benchmarks.common import env_with_solver, parse_solver_variant
from benchmarks.epoch_breakdown import SAMPLE_ALONE
from benchmarks.epoch_breakdown import Args as BreakdownArgs
from benchmarks.epoch_breakdown import main as epoch_breakdown
from benchmarks.step_kernels import WHILE_OPCODE, count_kernels, loop_tree, summarize
from benchmarks.sweep_markdown import Args
from benchmarks.sweep_markdown import main as sweep_markdown
from benchmarks.targets import Args as TargetsArgs
from benchmarks.targets import main as targets_main
from mjxher.core.config import TrainConfig
from mjxher.host.tables import write_table


def test_kernel_count_finds_loops_and_their_trip_counts():
    def program(x):
        # seven carried arrays: XLA then writes /*index=5*/ inside the loop's tuple shape
        carry = jax.lax.fori_loop(0, 7, lambda i, c: [jnp.sin(y) * y + i for y in c], [x] * 7)
        return jax.lax.while_loop(lambda y: y.sum() < 1e3, lambda y: jnp.exp(y) + 1, sum(carry))

    hlo = jax.jit(program).lower(jnp.ones(8)).compile().as_text()
    counts = count_kernels(hlo)
    tree = loop_tree(counts, counts["entry"])
    summary = summarize(tree)
    assert summary["loops"] == 2 and summary["loops_of_unknown_trips"] == 1
    assert len(WHILE_OPCODE.findall(hlo)) == 2  # the cross-check agrees
    assert all("while" in loop["source"] for loop in tree["loops"])
    assert sorted(str(loop["known_trip_count"]) for loop in tree["loops"]) == ["7", "None"]
    assert all(loop["kernels"] >= 1 for loop in tree["loops"])
    # the fori loop's body counts 7 times, the while loop's once
    fori = next(loop for loop in tree["loops"] if loop["known_trip_count"] == 7)
    assert summary["kernels_per_step"] >= tree["kernels"] + 7 * fori["kernels"] + 1


def test_sweep_markdown_shows_the_varying_settings_and_the_mean_over_seeds(tmp_path, capsys):
    # two setups (strategy varies, env does not) x two seeds x two epochs
    results = [
        {"run": 2 * s + seed, "strategy": strategy, "env": "reacher", "seed": seed,
         "epoch": epoch, "eval_success_rate": success, "epoch_seconds": 1.5 * epoch}
        for s, (strategy, rates) in enumerate([("future", [[0.5, 1.0], [0.7, 0.9]]),
                                               ("none", [[0.0, 0.1], [0.2, 0.3]])])
        for seed, per_epoch in enumerate(rates)
        for epoch, success in enumerate(per_epoch, start=1)
    ]  # fmt: skip
    write_table(tmp_path / "results.csv", results)
    timings = [{"program": ["reacher", "sample"], "runs": 4, "compile_s": 12.345,
                "epochs_trained": 2, "seconds_per_epoch": 1.5, "train_s": 3.0},
               {"program": ["reacher", "insert", "ee", "kfinal", 4], "runs": 2, "compile_s": 9.0,
                "epochs_trained": 1, "seconds_per_epoch": 2.0, "train_s": 2.0}]  # fmt: skip
    (tmp_path / "timings.json").write_text(json.dumps(timings))

    sweep_markdown(Args((tmp_path,)))
    summary_table, epochs_table, timings_table = capsys.readouterr().out.strip().split("\n\n")

    assert summary_table.splitlines()[0].startswith("| strategy | seeds |")  # env is constant
    # the summary over seeds comes from results.csv: final 1.0 and 0.9, both >= 0.9 at epoch 2
    assert "| future | 2 | 95.0% | 90.0% | 100.0% | 95.0% | 2 | 2 |" in summary_table
    assert "| none | 2 | 20.0% | 10.0% | 30.0% | 20.0% | - | 0 |" in summary_table
    assert epochs_table.splitlines()[0] == "| epoch | strategy=future | strategy=none |"
    assert epochs_table.splitlines()[2:] == ["| 1 | 60.0% | 10.0% |", "| 2 | 95.0% | 20.0% |"]
    assert "| reacher sample | 4 | 12.35 | 2 | 1.50 | 3.00 |" in timings_table
    assert "| reacher insert ee kfinal 4 | 2 | 9.00 | 1 | 2.00 | 2.00 |" in timings_table

    sweep_markdown(Args((tmp_path,), per_seed=True))
    per_seed = capsys.readouterr().out.strip().split("\n\n")[2]
    assert per_seed.splitlines()[0] == "| setup | epoch | seed 0 | seed 1 | s |"
    assert "| strategy=future | 2 | 100.0% | 90.0% | 3.00 |" in per_seed
    assert "| strategy=none | 1 | 0.0% | 20.0% | 1.50 |" in per_seed


def test_sweep_markdown_reads_an_experiment_split_over_folders_as_one(tmp_path, capsys):
    # the same run ids in two folders stay two runs; both strategies appear
    for strategy, success in (("final", 0.5), ("future", 1.0)):
        folder = tmp_path / strategy
        folder.mkdir()
        rows = [{"run": seed, "strategy": strategy, "seed": seed, "epoch": 1,
                 "eval_success_rate": success} for seed in (0, 1)]  # fmt: skip
        write_table(folder / "results.csv", rows)
    sweep_markdown(Args((tmp_path / "final", tmp_path / "future")))
    out = capsys.readouterr().out
    assert "| final | 2 | 50.0% |" in out and "| future | 2 | 100.0% |" in out


def test_sweep_markdown_of_a_killed_sweep_still_shows_its_finished_epochs(tmp_path, capsys):
    # a sweep killed outright (SIGKILL) leaves results.csv but neither summary nor timings
    write_table(
        tmp_path / "results.csv",
        [{"run": 0, "strategy": "future", "seed": 0, "epoch": 1, "eval_success_rate": 0.25}],
    )
    sweep_markdown(Args((tmp_path,)))
    out = capsys.readouterr().out
    assert "| 1 | 25.0% |" in out and "no timings.json" in out


def test_sweep_markdown_of_a_directory_without_results_says_so(tmp_path):
    with pytest.raises(SystemExit, match="no epoch of this sweep has finished"):
        sweep_markdown(Args((tmp_path,)))


REPRODUCE = Path(__file__).parent.parent / "benchmarks" / "reproduce.sh"


def _reproduce_steps() -> tuple[list[str], list[str], list[str]]:
    """reproduce.sh's steps as its header names them, as its `case` has them, and as
    its `all` runs them."""
    text = REPRODUCE.read_text()
    header = re.search(r"^# Steps: (.*?)\.$", text, re.S | re.M).group(1)
    named = [step.strip() for step in header.replace("#", "").split(",")]
    cases = re.findall(r"^  ([a-z0-9-]+)\)", text, re.M)
    run_by_all = re.search(r"for each in (.*?); do", text, re.S).group(1)
    return named, cases, run_by_all.replace("\\", " ").split()


def test_reproduce_names_runs_and_documents_every_step():
    named, cases, run_by_all = _reproduce_steps()
    assert named == cases
    assert run_by_all == [step for step in cases if step != "all"]
    docs = (Path(__file__).parent.parent / "docs" / "BENCHMARKS.md").read_text()
    listed = re.search(r"\(steps: (.*?)\)", docs, re.S).group(1)
    assert [step.strip() for step in listed.split(",")] == cases


def test_reproduce_refuses_an_unknown_step(tmp_path):
    done = subprocess.run(
        ["bash", str(REPRODUCE), "no-such-step", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert "unknown step no-such-step" in done.stderr


def _write_target_files(out: Path, epochs: int, peer_ms: float) -> None:
    """What `reproduce.sh targets` writes, with 0.5 s epochs and a 0.02 ms step of ours."""
    (out / "target-report").mkdir(parents=True)
    history = [{"epoch": e, "epoch_seconds": 0.5, "eval_success_rate": 1.0}
               for e in range(1, epochs + 1)]  # fmt: skip
    lines = "".join(json.dumps(row) + "\n" for row in history)
    (out / "target-report" / "metrics.jsonl").write_text(lines)
    meta = {"device": "GPU X", "jax": "0.0", "commit": "abc1234"}
    rows = [{"env": env, "batch": batch, "ms_per_batched_step": ms, "steps_per_s": batch / ms * 1e3}
            for env, ms in (("reacher-analytic", 0.02), ("brax-reacher", peer_ms))
            for batch in (16, 8192, 262144)]  # fmt: skip
    (out / "target-envstep.json").write_text(json.dumps({"meta": meta, "rows": rows}))


def test_targets_reads_each_verdict_from_the_files(tmp_path, capsys):
    _write_target_files(tmp_path, epochs=40, peer_ms=0.01)  # the peer twice as fast
    targets_main(TargetsArgs(tmp_path))
    out = capsys.readouterr().out
    assert "GPU X, jax 0.0, commit abc1234" in out
    report = "20.0 s of training for 40 epochs, compile not kept, 100.0% final success"
    assert f"| {report} | met |" in out
    assert "at most 0.02 ms over batches [16, 8192] | met |" in out
    peer = "0.5 to 0.5 times brax-reacher's steps/s over batches [16, 8192, 262144]"
    assert f"| {peer} | not met |" in out
    assert "13,107,200,000 steps/s at 262,144 envs | met |" in out
    # the sweep step was cut off: no file, so no verdict
    assert "target-512-bfloat16.json | not measured |" in out


def test_targets_gives_no_verdict_for_a_report_run_stopped_early(tmp_path, capsys):
    _write_target_files(tmp_path, epochs=39, peer_ms=2.0)
    targets_main(TargetsArgs(tmp_path))
    out = capsys.readouterr().out
    assert "for 39 epochs, compile not kept, 100.0% final success | not measured |" in out
    assert "100 to 100 times brax-reacher's steps/s" in out


@pytest.mark.slow  # a benchmark's accounting; it compiles each stage on its own
def test_epoch_breakdown_shares_add_up_without_the_part_timed_alone(tmp_path):
    # a tiny epoch of the closed-form Reacher: the accounting, not the figures
    config = TrainConfig(env="reacher-analytic", cycles=1, episodes=2, steps=5, updates=2,
                         batch_size=8, eval_episodes=2, buffer_capacity=64)  # fmt: skip
    epoch_breakdown(BreakdownArgs(config=config, out=tmp_path / "breakdown"))
    written = json.loads((tmp_path / "breakdown.json").read_text())["rows"]
    rows = {row["stage"]: row for row in written}
    stages = ["rollout", "store", "sample+update", "evaluation"]
    # sampling alone is part of sample+update, so it stays out of the sum
    assert sum(rows[s]["share_of_stage_sum"] for s in stages) == pytest.approx(1.0)
    assert 0 < rows[SAMPLE_ALONE]["seconds"] < rows["sample+update"]["seconds"]
    assert rows["2 SAC updates (fixed batch)"]["flops"] > 0


def test_targets_refuses_a_missing_folder(tmp_path):
    with pytest.raises(SystemExit, match="is not a directory"):
        targets_main(TargetsArgs(tmp_path / "nothing"))


def test_a_benchmark_script_runs_as_the_docs_write_it():
    """`python -m benchmarks.env_step` from the repo root, no PYTHONPATH: the script's
    `import benchmarks.common` resolves through the installed package."""
    root = REPRODUCE.parent.parent
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.env_step", "--help"],
        cwd=root, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "--brax-peer" in done.stdout


def test_a_solver_variant_reaches_the_model_the_env_steps():
    variant = parse_solver_variant("iterations=6,ls_iterations=5,tolerance=1e-6")
    assert variant == {"iterations": 6, "ls_iterations": 5, "tolerance": 1e-6}
    opt = env_with_solver("reacher", variant).model.opt
    assert (int(opt.iterations), int(opt.ls_iterations)) == (6, 5)
    assert float(opt.tolerance) == pytest.approx(1e-6)


@pytest.mark.parametrize(
    "text, message",
    [("iterations", "expected NAME=VALUE"), ("substeps=2", "expected NAME=VALUE"),
     ("iterations=six", "must be a number"), ("ls_iterations=-1", "must be >= 0")],
)  # fmt: skip
def test_a_bad_solver_variant_is_refused_with_its_text(text, message):
    with pytest.raises(SystemExit, match=message):
        parse_solver_variant(text)


def test_a_solver_variant_of_a_closed_form_env_is_refused():
    with pytest.raises(SystemExit, match="closed-form"):
        env_with_solver("reacher-analytic", {"iterations": 1})
