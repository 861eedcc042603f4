"""mjxher: SAC + Hindsight Experience Replay on batched MJX reaching tasks."""

from mjxher.config import ConfigError, HParams, TrainConfig
from mjxher.trainer import Trainer, TrainState

__all__ = ["ConfigError", "HParams", "TrainConfig", "TrainState", "Trainer"]
