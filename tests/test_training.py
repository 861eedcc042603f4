"""End to end on the CPU: a reduced protocol learns the task at its 1.5 cm threshold, a
run's files and resume work, and the Trainer's options (learned alpha, the input
normaliser, relabelling at insertion) do what they say."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from protocols import TINY

from mjxher import TrainConfig, Trainer
from mjxher.host.options import RunOptions
from mjxher.host.run import train

# A reduced protocol on the closed-form Reacher at the task's threshold (the env's
# default, 1.5 cm): 120 cycles of 16 episodes in 6 epochs, with smaller networks and a
# higher learning rate than the report's, which learn in fewer CPU seconds.
REDUCED = dict(env="reacher-analytic", epochs=6, cycles=20, hidden_sizes=(64, 64),
               learning_rate=1e-3, eval_episodes=200)  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    config = TrainConfig(**REDUCED)
    lines = []
    summary = train(config, RunOptions(out_dir=out, run_name="run"), print_fn=lines.append,
                    tensorboard=False)  # fmt: skip
    print("\n".join(lines))
    return config, out / "run", summary


def untrained_success(config: TrainConfig) -> float:
    trainer = Trainer(config)
    hp = config.hparams()
    state = trainer.init(jax.random.PRNGKey(config.seed), hp)
    metrics = jax.jit(trainer.evaluate)(state.sac, jax.random.PRNGKey(1), hp)
    return float(metrics["eval_success_rate"])


def test_sac_her_learns_the_task_threshold_far_above_the_untrained_policy(trained):
    config, _, summary = trained
    assert config.resolved_threshold == 0.015
    before = untrained_success(config)
    after = summary["final_success_rate"]
    print(f"success within 1.5 cm: untrained {before:.1%}, after 120 cycles {after:.1%}")
    assert before < 0.05
    assert after >= 0.4 and after >= before + 0.35


def test_run_directory_holds_settings_metrics_and_summary(trained):
    config, run_dir, summary = trained
    settings = json.loads((run_dir / "config.json").read_text())
    assert settings["env"] == "reacher-analytic" and settings["strategy"] == "future"
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [row["epoch"] for row in rows] == list(range(1, config.epochs + 1))
    for name in ("eval_success_rate", "eval_return", "critic_loss", "actor_loss", "q_mean",
                 "entropy_coefficient", "entropy", "env_steps_per_s", "epoch_seconds"):  # fmt: skip
        assert name in rows[0], name
    header = (run_dir / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "eval_success_rate" in header
    assert summary["status"] == "finished" and summary["epochs_done"] == config.epochs


def test_a_stopped_run_resumes_from_its_checkpoint(trained):
    config, run_dir, _ = trained
    lines = []
    longer = dataclasses.replace(config, epochs=config.epochs + 1)
    options = RunOptions(out_dir=run_dir.parent, run_name=run_dir.name)
    summary = train(longer, options, print_fn=lines.append, tensorboard=False)
    assert any("resumed" in line and f"epoch {config.epochs}" in line for line in lines)
    rows = (run_dir / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(row)["epoch"] for row in rows] == list(range(1, config.epochs + 2))
    assert summary["epochs_done"] == config.epochs + 1


# One tiny epoch through the Trainer with the options no other test turns on together:
# a learned alpha, relabelling at insertion (future, k = 2), normalised inputs.
OPTIONS = TrainConfig(
    env="reacher-analytic", learn_alpha=True, relabel="insert", strategy="future", k=2,
    normalize_observations=True, epochs=1, cycles=2, episodes=4, steps=20, updates=4,
    batch_size=32, eval_episodes=8, buffer_capacity=2_000, hidden_sizes=(32, 32),
)  # fmt: skip


@pytest.fixture(scope="module")
def options_epoch():
    trainer = Trainer(OPTIONS)
    hp = OPTIONS.hparams()
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0), hp)
    new, metrics = jax.jit(trainer.epoch)(state, hp)
    return trainer, state, new, jax.tree.map(float, metrics)


@pytest.mark.long  # a program of its own; test_sac checks the alpha loss
def test_learned_alpha_moves_through_the_trainer(options_epoch):
    """The fresh policy's entropy is above the default target (-action size), so every
    Adam step lowers log(alpha), each by about the learning rate."""
    trainer, state, new, metrics = options_epoch
    assert metrics["entropy"] > -trainer.env.action_size
    steps = OPTIONS.cycles * OPTIONS.updates
    fall = float(state.sac.log_alpha - new.sac.log_alpha)
    assert 0.3 < fall / (OPTIONS.learning_rate * steps) < 1.1
    assert float(jnp.exp(new.sac.log_alpha)) < metrics["entropy_coefficient"] < OPTIONS.alpha


def test_insert_mode_stores_future_goals_and_samples_their_share(options_epoch):
    trainer, _, new, metrics = options_epoch
    buffer = new.buffer
    stored = OPTIONS.cycles * OPTIONS.episodes
    assert int(buffer.num_episodes) == stored and trainer.buffer.copies == 2
    achieved = np.asarray(trainer.env.achieved_goal(buffer.obs[:stored]))  # [e, T + 1, goal]
    goals = np.asarray(buffer.relabel_goals[:stored])  # [e, T, copies, goal]
    distance = np.linalg.norm(goals[:, :, :, None] - achieved[:, None, None], axis=-1)
    goal_t = distance.argmin(axis=-1)  # [e, T, copies]: the index t' each goal came from
    assert distance.min(axis=-1).max() < 1e-6  # each is an achieved goal of its episode
    t = np.arange(OPTIONS.steps)[None, :, None]
    assert (goal_t > t).all()  # future: after the transition,
    assert (goal_t < OPTIONS.steps).mean() > 0.6  # and not only the final step (about 0.82)
    # Each sampled row is one of 1 + 2 stored copies, 2 of them relabelled.
    assert abs(metrics["relabelled_share"] - 2 / 3) < 0.12


def test_normalised_inputs_are_standardised_over_the_rollouts(options_epoch):
    """The entries no goal changes (joint angles and velocities), as the networks see them:
    mean 0 and std 1 over the epoch's rollouts (to 0.3: the statistics may leave out
    each episode's last observation, and steps of small spread move most); raw, they
    are far from it."""
    trainer, _, new, _ = options_epoch
    env = trainer.env
    obs = new.buffer.obs[: OPTIONS.cycles * OPTIONS.episodes].reshape(-1, env.observation_size)
    fixed = np.asarray(jnp.all(env.replace_goal(obs, env.desired_goal(obs) + 1.0) == obs, axis=0))
    assert fixed.sum() == 6  # cos and sin of both joints, both joint velocities
    inputs = np.asarray(trainer.sac.inputs(new.sac, obs))[:, fixed]
    raw = np.asarray(obs)[:, fixed]
    print("inputs' mean", inputs.mean(axis=0), "std", inputs.std(axis=0))
    np.testing.assert_allclose(inputs.mean(axis=0), 0.0, atol=0.3)
    np.testing.assert_allclose(inputs.std(axis=0), 1.0, atol=0.3)
    standardised = lambda x: (np.abs(x.mean(axis=0)).max() <= 0.3  # noqa: E731
                              and np.abs(x.std(axis=0) - 1).max() <= 0.3)  # fmt: skip
    assert standardised(inputs) and not standardised(raw)


@pytest.mark.long  # a program of its own; test_her checks insert mode
def test_insert_mode_without_hindsight_trains_on_the_original_goals():
    """`report --strategy none` (plain SAC, the report's insert mode): no copies are
    stored and none are drawn at sample time either."""
    config = dataclasses.replace(TINY, relabel="insert", strategy="none")
    trainer = Trainer(config)
    hp = config.hparams()
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0), hp)
    _, metrics = jax.jit(trainer.epoch)(state, hp)
    assert trainer.buffer.copies == 0
    assert float(metrics["relabelled_share"]) == 0.0
    assert np.isfinite(float(metrics["critic_loss"]))
