"""The host's options of a run (where its files go, how it keeps checkpoints), and the
command line's view of a run: its settings (`TrainConfig`) and these, as one set of flags.

`TrainConfig` is the algorithm's alone and knows no parser; `CLI_HELP` is the tyro
registry that turns what its fields' metadata say (`DEFAULT_MEANS`) into their `--help`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import tyro
from tyro.constructors import ConstructorRegistry, StructConstructorSpec, StructTypeInfo

from mjxher.core.config import DEFAULT_MEANS, ConfigError, TrainConfig


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """Where a run's directory is and how it keeps checkpoints: none of it shapes the
    training, so a resume may change any of them."""

    out_dir: Path = Path("runs")
    """Directory under which the run directory is made."""
    run_name: str | None = None
    """Run directory name (default: env-strategy-k-seed and a timestamp)."""
    checkpoint: bool = True
    """Save the whole training state after every epoch; a rerun of the same run resumes."""
    keep_checkpoints: int = 2
    """Checkpoints kept (the newest epochs); a damaged newest one falls back to the one before."""

    def validate(self) -> None:
        """Raise `ConfigError` for an option that cannot work, before anything is made."""
        if self.run_name is not None and not self.run_name.strip():
            raise ConfigError("--run-name is empty; give a name, or leave it out for the default")
        if self.keep_checkpoints < 1:
            raise ConfigError(f"--keep-checkpoints must be >= 1, got {self.keep_checkpoints}")


def options_to_json(options: RunOptions) -> dict:
    """The options as a run's `config.json` records them beside its settings."""
    return {**dataclasses.asdict(options), "out_dir": str(options.out_dir)}


@dataclasses.dataclass(frozen=True)
class TrainCommand:
    """A single run as `train.py quick` or `report` gives it: its settings and its options,
    each flag at the top level (`--epochs`, `--out-dir`)."""

    config: Annotated[TrainConfig, tyro.conf.arg(name="")] = TrainConfig()
    """The run's settings."""
    options: Annotated[RunOptions, tyro.conf.arg(name="")] = RunOptions()
    """Where its directory is, how it keeps checkpoints."""


CLI_HELP = ConstructorRegistry()
_delegating = False  # while the rule below asks tyro's own rules for a spec


@CLI_HELP.struct_rule
def _with_default_means(info: StructTypeInfo) -> StructConstructorSpec | None:
    """tyro's own spec of a dataclass, with `(default: ...)` in the help of each field whose
    metadata says what its default stands for (`DEFAULT_MEANS`)."""
    global _delegating
    if _delegating or not dataclasses.is_dataclass(info.type):
        return None
    means = {f.name: f.metadata[DEFAULT_MEANS] for f in dataclasses.fields(info.type)
             if DEFAULT_MEANS in f.metadata}  # fmt: skip
    if not means:
        return None
    _delegating = True
    try:
        spec = ConstructorRegistry.get_struct_spec(info)
    finally:
        _delegating = False
    if not isinstance(spec, StructConstructorSpec):
        return spec

    def hinted(field):
        if field.name not in means:
            return field
        hint = tyro.conf.arg(help_behavior_hint=f"(default: {means[field.name]})")
        return dataclasses.replace(field, type=Annotated[field.type, hint])

    return dataclasses.replace(spec, fields=tuple(map(hinted, spec.fields)))
