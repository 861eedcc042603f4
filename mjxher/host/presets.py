"""The command line's built-in runs: the report's algorithm as written, and `quick`.

`REPORT` is the report's Algorithm 1 with its protocol and settings: k relabelled
copies stored per transition, no input normalisation. It bootstraps through the
50-step time limit (the report's target has (1 - d)): these tasks never end early,
so the last step is a truncation, not a terminal state, and its value is not zero.

`QUICK` is mjxher's default: relabelling at sample time and normalised inputs
(`TrainConfig`'s defaults), 3 epochs and a smaller evaluation, so that a CPU shows
learning in minutes.
"""

from __future__ import annotations

import dataclasses

from mjxher.core.config import TrainConfig

REPORT = TrainConfig(relabel="insert", normalize_observations=False)
QUICK = TrainConfig(epochs=3, eval_episodes=200)

# What `report` turns off, as (setting, the report's value); each is one flag of `quick`.
IMPROVEMENTS = tuple(
    (field.name, getattr(REPORT, field.name))
    for field in dataclasses.fields(TrainConfig)
    if field.name not in ("epochs", "eval_episodes")
    and getattr(REPORT, field.name) != getattr(TrainConfig(), field.name)
)
