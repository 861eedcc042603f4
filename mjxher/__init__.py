"""mjxher: SAC + Hindsight Experience Replay on batched MJX reaching tasks.

Layers, each importing only those above it: `mjxher.core` (the compiled program: settings,
HER, buffer, SAC, the trainer), `mjxher.host` (what runs runs and sweeps: checkpoints,
signals, run folders, grids) and `mjxher.trained` (what reads a trained run: eval,
export, the NumPy policy, plots, videos). Importing mjxher changes nothing in the
process.
"""

from mjxher.core.config import ConfigError, HParams, TrainConfig

__all__ = ["ConfigError", "HParams", "TrainConfig", "TrainState", "Trainer"]


def __getattr__(name: str):
    """`Trainer` and `TrainState` on first use: the tools (plot, the sweep tables) that
    import mjxher need not load the trainer, the envs and MJX."""
    if name in ("Trainer", "TrainState"):
        from mjxher.core import trainer

        return getattr(trainer, name)
    raise AttributeError(f"module 'mjxher' has no attribute {name!r}")
