"""train.py: every option documented, bad values refused with one line and exit code 2."""

import dataclasses
from pathlib import Path

import pytest
from protocols import cli, one_error_line, train_process

from mjxher.core.config import TrainConfig
from mjxher.host.options import RunOptions

ROOT = Path(__file__).resolve().parents[1]


run_cli = train_process


def test_help_documents_every_option():
    out = run_cli("report", "--help")
    assert out.returncode == 0
    for field in [*dataclasses.fields(TrainConfig), *dataclasses.fields(RunOptions)]:
        assert f"--{field.name.replace('_', '-')}" in out.stdout, field.name
    assert "(default: 40)" in out.stdout  # the report's epochs
    assert "--checkpoint, --no-checkpoint" in out.stdout


@pytest.mark.parametrize("command", ["quick", "sweep"])
def test_help_says_what_a_default_of_none_stands_for(command):
    """The core's settings carry these in plain metadata; the command line shows them."""
    out = run_cli(command, "--help", COLUMNS="200").stdout  # each hint on one line
    assert "(default: the env's: 0.015 reacher, 0.05 panda)" in out
    assert "(default: -action size)" in out
    assert "--out-dir PATH" in out and "--keep-checkpoints INT" in out


BAD_RUN_VALUES = [
    (["--strategy", "later"], "--strategy 'later' is unknown"),
    (["--env", "hopper"], "--env 'hopper' is unknown"),
    (["--k", "-1"], "--k must be >= 0"),
    (["--threshold", "0"], "--threshold must be > 0"),
    (["--batch-size", "4096", "--buffer-capacity", "4000"], "larger than the buffer"),
    (["--gamma", "1.5"], "--gamma must be in"),
    (["--relabel", "insert", "--k", "8", "--buffer-capacity", "5000"], "cannot hold one cycle"),
    (["--learning-rate", "inf"], "--learning-rate must be finite"),
    (["--strategy", "kfinal", "--k", "0"], "relabels nothing"),
    (["--seed", str(2**70)], "--seed must be in [0, 2**32)"),
    (["--seed", str(2**32 + 5)], "--seed must be in [0, 2**32)"),  # would be seed 5
    (["--seed", "-1"], "--seed must be in [0, 2**32)"),
    (["--run-name", ""], "--run-name is empty"),
    (["--run-name", "  "], "--run-name is empty"),
    (["--keep-checkpoints", "0"], "--keep-checkpoints must be >= 1"),
    # Estimated from the state's shapes before compiling (44 TB: more than any machine).
    (["--env", "reacher-analytic", "--buffer-capacity", str(10**12)], "the run needs at least"),
]
BAD_SWEEP_VALUES = [
    (["--devices", "-1"], "--devices must be >= 1"),
    (["--devices", "0"], "--devices must be >= 1"),
    (["--memory-limit-gb", "nan"], "--memory-limit-gb must be > 0"),
    (["--memory-limit-gb", "-2"], "--memory-limit-gb must be > 0"),
    (["--name", ""], "--name is empty"),
    (["--run-name", "mine"], "a sweep's is --name"),  # not silently ignored
    (["--keep-checkpoints", "0"], "--keep-checkpoints must be >= 1"),
    (["--seeds", "2", "--seed", str(2**32 - 1)], "--seed must be in [0, 2**32)"),
    (["--num-processes", "0"], "--num-processes must be >= 1"),
    (["--num-processes", "2", "--process-id", "2"], "--process-id must be in [0, --num"),
]


@pytest.mark.parametrize(
    "command, args, message",
    [("report", *case) for case in BAD_RUN_VALUES]
    + [("sweep", *case) for case in BAD_SWEEP_VALUES],
)
def test_bad_values_give_one_error_line_and_exit_2(command, args, message, tmp_path):
    # train.py's main in this process: a fresh one costs ~20 s of imports on 2 cores, and
    # test_a_bad_value_ends_the_process_with_one_line checks the process itself
    code, _, err = cli(command, *args, "--out-dir", tmp_path)
    assert code == 2
    assert message in one_error_line(err)
    assert not any(tmp_path.iterdir())  # nothing was written, nothing compiled


def test_distributed_without_a_cluster_names_the_settings_to_give(tmp_path):
    # a fresh process: jax.distributed.initialize must come before the backend starts
    out = run_cli("sweep", "--distributed", "--out-dir", str(tmp_path))
    assert out.returncode == 2 and not any(tmp_path.iterdir())
    assert "give --coordinator-address HOST:PORT, --num-processes N and" in one_error_line(
        out.stderr
    )


def test_an_experiment_file_that_is_not_utf8_is_refused_with_one_line(tmp_path):
    path = tmp_path / "study.toml"
    path.write_bytes(b"seeds = 2\n# caf\xe9\n")  # Latin-1, as an editor may save it
    code, _, err = cli("sweep", path, "--out-dir", tmp_path / "runs")
    assert code == 2
    assert "is not UTF-8 text (byte 15)" in one_error_line(err)
    assert not (tmp_path / "runs").exists()


def test_a_bad_value_ends_the_process_with_one_line(tmp_path):
    out = run_cli("report", "--gamma", "1.5", "--out-dir", str(tmp_path))
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr == "error: --gamma must be in (0, 1], got 1.5\n"


def test_options_without_a_subcommand_apply_to_quick(tmp_path):
    code, _, err = cli("--k", "-2", "--out-dir", tmp_path)
    assert code == 2 and "--k must be >= 0" in err


def test_unparsable_value_is_refused_by_the_parser():
    out = run_cli("report", "--k", "four")
    assert out.returncode == 2 and "Traceback" not in out.stderr
