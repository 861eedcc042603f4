"""mjxher: SAC + Hindsight Experience Replay on batched MJX reaching tasks."""

from mjxher._cpu_flags import use_classic_cpu_emitters

use_classic_cpu_emitters()  # before jax is imported below

# ruff: noqa: E402

from mjxher.config import ConfigError, HParams, TrainConfig

__all__ = ["ConfigError", "HParams", "TrainConfig", "TrainState", "Trainer"]


def __getattr__(name: str):
    """`Trainer` and `TrainState` on first use: the tools (plot, the sweep tables) that
    import mjxher need not load the trainer, the envs and MJX."""
    if name in ("Trainer", "TrainState"):
        from mjxher import trainer

        return getattr(trainer, name)
    raise AttributeError(f"module 'mjxher' has no attribute {name!r}")
