"""End to end on the CPU: a reduced protocol learns, and a run's files and resume work."""

import json

import jax
import pytest

from mjxher import TrainConfig, Trainer
from mjxher.run import train

# A reduced protocol: one epoch of 25 cycles, a 5 cm threshold.
REDUCED = dict(epochs=1, cycles=25, eval_episodes=200, threshold=0.05, run_name="run")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    config = TrainConfig(out_dir=out, **REDUCED)
    summary = train(config, tensorboard=False)
    return config, summary


def untrained_success(config: TrainConfig) -> float:
    trainer = Trainer(config)
    hp = config.hparams()
    state = trainer.init(jax.random.PRNGKey(config.seed), hp)
    metrics = jax.jit(trainer.evaluate)(state.sac, jax.random.PRNGKey(1), hp)
    return float(metrics["eval_success_rate"])


def test_sac_her_learns_far_above_the_untrained_policy(trained):
    config, summary = trained
    before = untrained_success(config)
    after = summary["final_success_rate"]
    print(f"success untrained {before:.1%}, after one reduced epoch {after:.1%}")
    assert after >= 0.5 and after >= before + 0.4


def test_run_directory_holds_settings_metrics_and_summary(trained):
    config, summary = trained
    run_dir = config.out_dir / "run"
    settings = json.loads((run_dir / "config.json").read_text())
    assert settings["strategy"] == "future" and settings["threshold"] == 0.05
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [row["epoch"] for row in rows] == [1]
    for name in ("eval_success_rate", "eval_return", "critic_loss", "actor_loss", "q_mean",
                 "entropy_coefficient", "entropy", "env_steps_per_s", "epoch_seconds"):  # fmt: skip
        assert name in rows[0], name
    header = (run_dir / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "eval_success_rate" in header
    assert summary["status"] == "finished" and summary["epochs_done"] == 1


def test_a_stopped_run_resumes_from_its_checkpoint(trained):
    config, _ = trained
    lines = []
    longer = TrainConfig(out_dir=config.out_dir, **{**REDUCED, "epochs": 2})
    summary = train(longer, print_fn=lines.append, tensorboard=False)
    assert any("resumed" in line and "epoch 1" in line for line in lines)
    rows = (config.out_dir / "run" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(row)["epoch"] for row in rows] == [1, 2]
    assert summary["epochs_done"] == 2
