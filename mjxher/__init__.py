"""mjxher: SAC + Hindsight Experience Replay on batched MJX reaching tasks."""

from mjxher._cpu_flags import use_classic_cpu_emitters

use_classic_cpu_emitters()  # before jax is imported below

# ruff: noqa: E402

from mjxher.config import ConfigError, HParams, TrainConfig
from mjxher.trainer import Trainer, TrainState

__all__ = ["ConfigError", "HParams", "TrainConfig", "TrainState", "Trainer"]
