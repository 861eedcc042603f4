"""SAC+HER on the sparse Panda reach: one epoch of the report's protocol on the CPU, and
the trainer end to end on the Panda in CI.

They train on the closed-form Panda, which steps the MJX Panda's model to 3e-7 m over
scripted episodes (test_panda_analytic.py) and compiles and runs in under half the MJX
env's time here."""

import dataclasses
import json
import math

import pytest
from protocols import NO_CHECKPOINTS, TINY

from mjxher import TrainConfig
from mjxher.host.options import RunOptions
from mjxher.host.run import train


@pytest.mark.slow  # about 6 minutes on 2 busy cores; test_training learns the Reacher in CI
def test_her_reaches_90_percent_after_one_report_epoch(tmp_path):
    # The report's protocol and settings (future, k = 4), one epoch, 200 evaluation
    # episodes instead of 500 to keep the CPU time down. The report: 100% from epoch 1;
    # measured here 100%.
    config = TrainConfig(
        env="panda-reach-analytic", epochs=1, eval_episodes=200,
    )  # fmt: skip
    options = RunOptions(out_dir=tmp_path, run_name="panda", checkpoint=False)
    lines = []
    summary = train(config, options, print_fn=lines.append, tensorboard=False)
    print("\n".join(lines))
    assert summary["final_success_rate"] >= 0.9


@pytest.mark.long  # the MJX Panda in the trainer; test_training runs the trainer on the Reacher
def test_the_trainer_runs_the_panda_end_to_end(tmp_path):
    """The tiny protocol on the Panda: an epoch's rollouts, relabelling, updates and
    evaluation with its 9-entry observations, 3-D goals and 3-D actions."""
    config = dataclasses.replace(TINY, env="panda-reach-analytic")
    options = dataclasses.replace(NO_CHECKPOINTS, out_dir=tmp_path, run_name="tiny-panda")
    summary = train(config, options, print_fn=lambda *_: None, tensorboard=False)
    assert summary["status"] == "finished" and summary["epochs_done"] == 1
    (row,) = [json.loads(line) for line in (tmp_path / "tiny-panda" / "metrics.jsonl").open()]
    for name in ("critic_loss", "actor_loss", "q_mean", "entropy", "eval_final_distance"):
        assert math.isfinite(row[name]), name
    assert 0.0 <= row["eval_success_rate"] <= 1.0
