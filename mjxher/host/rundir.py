"""A run's (or sweep's) directory: its name, its creation and lock, its stored settings
(its tables: `mjxher.host.tables`).

Everything here runs before anything is compiled, and every refusal is a
`ConfigError` whose message is one line for the user. Files are written whole or
not at all (`write_text`), so a run stopped at any instant leaves no half-written
settings or tables.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import sys
from pathlib import Path

from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.lock import DirectoryInUse, DirectoryLock

# Settings that may differ between a stopped run and the command that resumes it: how
# long it trains, and its options (mjxher.host.options.RunOptions: how it keeps
# checkpoints, where its directory is). Every other setting shapes the training itself,
# and a resume that changed one would mix two runs.
MAY_CHANGE_ON_RESUME = ("epochs", "checkpoint", "keep_checkpoints", "out_dir", "run_name")


# train.py's exit code for each way a run or sweep ends (2: refused before training).
EXIT_CODES = {"finished": 0, "failed": 1, "diverged": 1, "interrupted": 130, "terminated": 143}


class RunError(RuntimeError):
    """A fault during a run (a failed save, unreadable checkpoints); the message says
    what failed, where, and what is still saved."""


def check_name(name: str, flag: str) -> str:
    """`name` if it is one plain directory name, else a `ConfigError` naming `flag`."""
    separators = {os.sep, os.altsep or os.sep}
    if not name or name in (".", "..") or "\0" in name or any(s in name for s in separators):
        raise ConfigError(
            f"{flag} {name!r} must be a plain directory name inside --out-dir "
            "(no '/', not '.' or '..')"
        )
    try:  # bytes that are not UTF-8 arrive as surrogates: orbax cannot write such a path
        name.encode("utf-8")
    except UnicodeEncodeError:
        raise ConfigError(f"{flag} {name!r} is not valid UTF-8; choose another name") from None
    if len(name.encode("utf-8")) > NAME_MAX:
        raise ConfigError(f"{flag} is {len(name.encode('utf-8'))} bytes long; a directory name "
                          f"may have at most {NAME_MAX}")  # fmt: skip
    return name


NAME_MAX = 255  # bytes in one directory name (Linux, macOS)
# A run's directory holds config.json, a sweep's sweep.json: each refuses the other's.
OTHER_KIND = {"--run-name": ("sweep.json", "a sweep"), "--name": ("config.json", "a single run")}


def open_directory(directory: Path, flag: str) -> DirectoryLock:
    """Create `directory` (and its parents) and take its lock; a `ConfigError` when it
    cannot be created or written, when another process holds it, or when it is the other
    kind's directory (a sweep's for a run, a run's for a sweep)."""
    marker, kind = OTHER_KIND.get(flag, (None, None))
    if marker and (directory / marker).exists():
        raise ConfigError(f"{directory} holds {kind} ({marker}); choose another {flag}")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(
            f"cannot create {directory}: {error.strerror or error}; choose another --out-dir"
        ) from None
    try:
        return DirectoryLock(directory).acquire()
    except DirectoryInUse as error:
        raise ConfigError(
            f"{directory} is in use by another process (pid {error.holder or 'unknown'}); "
            f"wait for it to end, or choose another {flag}"
        ) from None
    except OSError as error:
        raise ConfigError(
            f"cannot write in {directory}: {error.strerror or error}; choose another --out-dir"
        ) from None


def write_text(path: Path, text: str) -> None:
    """Write `path` whole: a temporary file beside it, then an atomic rename."""
    temporary = path.with_name(f".{path.name}.tmp")
    try:
        temporary.write_text(text)
        os.replace(temporary, path)
    except OSError as error:  # a full disk: no half-written file stays, the error names `path`
        temporary.unlink(missing_ok=True)
        raise OSError(error.errno, error.strerror, str(path)) from None


def write_json(path: Path, value) -> None:
    write_text(path, json.dumps(value, indent=2) + "\n")


def config_to_json(config) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(config), default=str))


def _of_its_kind(value, default) -> bool:
    """Whether a JSON value can be a setting whose default is `default`."""
    if default is None:  # an optional number or name
        return value is None or (isinstance(value, (int, float, str)) and value is not True)
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, tuple):
        return isinstance(value, list) and all(_of_its_kind(v, default[0]) for v in value)
    return isinstance(value, str)  # names and paths


def config_from_json(saved: dict, source: str = "config.json") -> TrainConfig:
    """The TrainConfig that `config_to_json` wrote (unknown keys, such as the run's
    options beside it, are ignored); a
    `ConfigError` naming `source` for a value that is not of its setting's kind."""
    fields = {field.name: field for field in dataclasses.fields(TrainConfig)}
    settings = {name: value for name, value in saved.items() if name in fields}
    for name, value in settings.items():
        if not _of_its_kind(value, fields[name].default):
            raise ConfigError(f"{source} is damaged: {name} is {json.dumps(value)}, not a "
                              f"value of its kind (default {fields[name].default!r})")  # fmt: skip
    if "hidden_sizes" in settings:
        settings["hidden_sizes"] = tuple(settings["hidden_sizes"])
    return TrainConfig(**settings)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def settings_differences(stored: dict, config: TrainConfig, ignore: tuple[str, ...] = ()) -> list:
    """The settings of `config` that differ from `stored` (a `config_to_json` dict), as
    `--flag (stored X, now Y)`, leaving out those that may change on resume and `ignore`.
    A setting `stored` lacks (written before it existed) counts as its default."""
    now = config_to_json(config)
    defaults = config_to_json(TrainConfig())
    differences = []
    for name, value in now.items():
        if name in MAY_CHANGE_ON_RESUME or name in ignore:
            continue
        before = stored.get(name, defaults.get(name))
        if before != value:
            differences.append(f"{_flag(name)} (stored {before!r}, now {value!r})")
    return differences


def refuse_changed_settings(
    directory: Path, differences: list[str], flag: str, what: str = "run"
) -> None:
    """A `ConfigError` naming every difference, when there is one."""
    if differences:
        allowed = ", ".join(_flag(name) for name in MAY_CHANGE_ON_RESUME if name != "run_name")
        raise ConfigError(
            f"{directory} holds a {what} with other settings: {'; '.join(differences)}. Resume "
            f"it with its own settings (only {allowed} may change), or choose another {flag}"
        )


# What a run's or a sweep's settings file holds at least (every version wrote these).
REQUIRED_KEYS = {"config.json": ("env", "seed"), "sweep.json": ("base", "runs")}


def read_json(path: Path, hint: str = "; delete its directory to start over") -> dict | None:
    """The JSON object in `path`, None when there is no such file; a `ConfigError` ending
    in `hint` when it cannot be read, or is not the settings object its name promises."""
    if not path.exists():
        return None
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ConfigError(f"cannot read {path} ({error}){hint}") from None
    wrong = _not_settings(path.name, value)
    if wrong:
        raise ConfigError(f"{path} is not mjxher's {path.name}: it {wrong}{hint}")
    return value


def _not_settings(name: str, value) -> str | None:
    """What is wrong with `value` as the content of a file called `name`, if anything."""
    if not isinstance(value, dict):
        return f"holds a JSON {type(value).__name__}, not an object"
    missing = [key for key in REQUIRED_KEYS.get(name, ()) if key not in value]
    if missing:
        return f"lacks {', '.join(missing)}"
    if name == "sweep.json":
        runs = value["runs"]
        if (
            not isinstance(value["base"], dict)
            or not isinstance(runs, list)
            or not all(isinstance(run, dict) for run in runs)
        ):
            return "has a malformed base or runs"
        if "programs" in value and not _lists_programs(value["programs"], len(runs)):
            return "has a malformed programs list"
    return None


def _lists_programs(programs, runs: int) -> bool:
    """Whether `programs` is a list of programs, each with its runs and its checkpoint
    folder, that holds each of `runs` runs once."""
    if not isinstance(programs, list) or not all(
        isinstance(program, dict)
        and isinstance(program.get("checkpoints"), str)
        and isinstance(program.get("runs"), list)
        for program in programs
    ):
        return False
    indices = [index for program in programs for index in program["runs"]]
    return all(type(index) is int for index in indices) and sorted(indices) == list(range(runs))


def resume_command(argv: list[str], flag: str, directory: str) -> str:
    """The command that resumes a stopped run: `argv` as given, with `flag` naming its
    directory unless `argv` already does (a default name carries a timestamp)."""
    named = any(arg == flag or arg.startswith(f"{flag}=") for arg in argv)
    script = sys.argv[0] if sys.argv[0].endswith("train.py") else "train.py"
    return shlex.join(["python", script, *argv, *([] if named else [flag, Path(directory).name])])
