"""A single training run on the host: compile once, then one compiled call per epoch."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax

from mjxher.checkpoint import Checkpointer
from mjxher.config import TrainConfig
from mjxher.logger import MetricsWriter
from mjxher.provenance import provenance
from mjxher.trainer import Trainer, distinct_buffers


def default_run_name(config: TrainConfig) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{config.env}-{config.strategy}-k{config.k}-seed{config.seed}-{stamp}"


def config_to_json(config) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(config), default=str))


def summarize(history: list[dict], target: float = 0.9) -> dict:
    """Final and best success, and the first epoch (1-based) reaching `target`."""
    success = [row["eval_success_rate"] for row in history]
    reached = [row["epoch"] for row in history if row["eval_success_rate"] >= target]
    return {
        "epochs_done": len(history),
        "final_success_rate": success[-1] if success else None,
        "best_success_rate": max(success) if success else None,
        f"first_epoch_success_{int(target * 100)}": reached[0] if reached else None,
    }


def train(config: TrainConfig, print_fn=print, tensorboard: bool = True) -> dict:
    """Run `config` to the end (or resume it), writing everything into its run directory."""
    config.validate()
    run_dir = Path(config.out_dir) / (config.run_name or default_run_name(config))
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(config_to_json(config), indent=2) + "\n")

    trainer = Trainer(config)
    hp = config.hparams()
    checkpointer = Checkpointer(run_dir / "checkpoints", enabled=config.checkpoint)
    state = distinct_buffers(jax.jit(trainer.init)(jax.random.PRNGKey(config.seed), hp))
    history = []
    restored = checkpointer.restore_latest(state)
    if restored is not None:
        state = restored
        history = read_history(run_dir)[: int(state.epoch)]
        print_fn(f"resumed {run_dir} at epoch {int(state.epoch)}")
    _rewrite_metrics(run_dir, history)  # drops rows of epochs that no checkpoint holds

    print_fn(
        f"compiling one epoch of {config.env} ({trainer.env.reward_type}, {config.strategy}, "
        f"k={config.k}, {config.relabel}) on {jax.devices()[0].platform} ..."
    )
    start = time.perf_counter()
    epoch_fn = jax.jit(trainer.epoch, donate_argnums=0).lower(state, hp).compile()
    compile_s = time.perf_counter() - start
    print_fn(f"compiled in {compile_s:.1f} s")

    steps_per_epoch = config.cycles * config.episodes * config.steps
    updates_per_epoch = config.cycles * config.updates
    writer = MetricsWriter(run_dir, tensorboard=tensorboard)
    status = "finished"
    try:
        for _ in range(int(state.epoch), config.epochs):
            start = time.perf_counter()
            state, metrics = epoch_fn(state, hp)
            metrics = {name: float(value) for name, value in jax.device_get(metrics).items()}
            seconds = time.perf_counter() - start
            row = {
                "epoch": int(state.epoch),
                **metrics,
                "epoch_seconds": seconds,
                "env_steps": int(state.epoch) * steps_per_epoch,
                "env_steps_per_s": steps_per_epoch / seconds,
                "updates_per_s": updates_per_epoch / seconds,
            }
            writer.write(row)
            history.append(row)
            checkpointer.save(int(state.epoch), state)
            print_fn(progress_line(row, config.epochs))
    except KeyboardInterrupt:
        status = "interrupted"
        print_fn(f"interrupted: {len(history)} epochs are saved in {run_dir}; rerun to resume")
    finally:
        writer.close()
        checkpointer.close()

    summary = {
        "status": status,
        "run_dir": str(run_dir),
        "compile_seconds": compile_s,
        **provenance(),
        **summarize(history),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def progress_line(row: dict, epochs: int) -> str:
    return (
        f"epoch {row['epoch']:3d}/{epochs}  success {row['eval_success_rate']:6.1%}"
        f"  return {row['eval_return']:7.2f}  train success {row['train_success_rate']:6.1%}"
        f"  critic {row['critic_loss']:.4f}  Q {row['q_mean']:7.2f}"
        f"  alpha {row['entropy_coefficient']:.3f}  {row['epoch_seconds']:6.1f} s"
        f"  {row['env_steps_per_s']:,.0f} steps/s"
    )


def _rewrite_metrics(run_dir: Path, history: list[dict]) -> None:
    for name in ("metrics.jsonl", "metrics.csv"):
        (run_dir / name).unlink(missing_ok=True)
    if history:
        writer = MetricsWriter(run_dir, tensorboard=False)
        for row in history:
            writer.write(row)
        writer.close()


def read_history(run_dir: Path) -> list[dict]:
    """A run's rows of metrics.jsonl, one per finished epoch."""
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
