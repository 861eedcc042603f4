"""Experiment files: a sweep's options in TOML, so that an experiment is one command.

`python train.py sweep experiments/exp2_reacher_report.toml [--option value ...]`
reads the file's options in place of its path; options after it override them.
Top-level keys are the sweep's (`grid`, `seeds`, `name`, ...), the `[run]` table holds
the base run's settings. Each key is an option's name as `--help` spells it, with `_`
or `-`; `true`/`false` turn a flag on or off. The sweep's name defaults to the file's
stem, so that rerunning the command resumes the same sweep.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from pathlib import Path

from mjxher.core.config import ConfigError


def _option(name: str, value) -> list[str]:
    flag = "--" + name.replace("_", "-")
    if isinstance(value, bool):
        return [flag if value else "--no-" + flag[2:]]
    if isinstance(value, list):
        return [flag, *map(str, value)]
    if isinstance(value, dict):
        raise ConfigError(f"experiment file: {name} is a table; only [run] may be one")
    return [flag, str(value)]


def file_options(path: Path) -> list[str]:
    """The command-line options that the TOML file at `path` stands for."""
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"experiment file {path}: {error.strerror}") from None
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"experiment file {path} is not UTF-8 text (byte {error.start}); save it as UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"experiment file {path} is not valid TOML: {error}") from None
    run = table.pop("run", {})
    if not isinstance(run, dict):
        raise ConfigError(f"experiment file {path}: run must be a table, [run]")
    table.setdefault("name", path.stem)
    _check_keys(path, table, _sweep_options(), "")
    _check_keys(path, run, _run_options(), "[run] ")
    args = []
    for name, value in [*table.items(), *run.items()]:
        args += _option(name, value)
    return args


def _sweep_options() -> set[str]:
    from mjxher.host.grid import SweepConfig

    nested = ("base", "options")  # the [run] table's
    return {field.name for field in dataclasses.fields(SweepConfig) if field.name not in nested}


def _run_options() -> set[str]:
    from mjxher.core.config import TrainConfig
    from mjxher.host.options import RunOptions

    return {field.name for cls in (TrainConfig, RunOptions) for field in dataclasses.fields(cls)}


def _check_keys(path: Path, table: dict, known: set[str], where: str) -> None:
    """An unknown key is named with the file, not as the flag it would have become."""
    for key in table:
        if key.replace("-", "_") not in known:
            close = difflib.get_close_matches(key.replace("-", "_"), sorted(known), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ConfigError(f"experiment file {path}: {where}key {key!r} is not an option{hint}")


def expand_experiment_files(argv: list[str]) -> list[str]:
    """`argv` with each `*.toml` argument of a sweep replaced by the options it holds."""
    if not argv or argv[0] != "sweep":
        return argv
    expanded = []
    for arg in argv:
        expanded += file_options(Path(arg)) if arg.endswith(".toml") else [arg]
    return expanded
