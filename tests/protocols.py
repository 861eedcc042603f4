"""What the sweep and fault tests share: the tiny closed-form protocol, as settings and as
the command line's flags (one program, compiled once per session and reused from the
persistent compile cache by subprocesses), and train.py's main run in this process."""

import contextlib
import dataclasses
import importlib.util
import io
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

from mjxher import TrainConfig
from mjxher.host.options import RunOptions

ROOT = Path(__file__).resolve().parents[1]

# The sweep's machinery does not depend on the env, and the closed-form Reacher
# compiles in seconds where an MJX program takes a minute or more on 2 cores.
TINY = TrainConfig(
    env="reacher-analytic", epochs=1, cycles=2, episodes=4, steps=10, updates=4,
    batch_size=32, eval_episodes=8, buffer_capacity=2_000, hidden_sizes=(32, 32),
)  # fmt: skip
# TINY's runs and sweeps keep no checkpoints unless a test asks for them.
NO_CHECKPOINTS = RunOptions(checkpoint=False)


class Run(NamedTuple):
    """A run as `mjxher.host.run.train` takes it, `train(*run, ...)`: settings, options."""

    config: TrainConfig
    options: RunOptions = NO_CHECKPOINTS

    @property
    def dir(self) -> Path:
        return Path(self.options.out_dir) / self.options.run_name

    def but(self, **changes) -> "Run":
        """This run with settings or options changed, each where it belongs."""
        option_names = {field.name for field in dataclasses.fields(RunOptions)}
        options = {name: value for name, value in changes.items() if name in option_names}
        config = {name: value for name, value in changes.items() if name not in option_names}
        return Run(dataclasses.replace(self.config, **config),
                   dataclasses.replace(self.options, **options))  # fmt: skip


# Three runs of TINY's program, one per strategy: the sharded and one-process sweeps of
# test_distributed and test_sweep (one program, so the shared compile cache holds it).
THREE_STRATEGIES = ("strategy=future,final,kfinal",)

# `train.py quick` (or `sweep`) with these flags trains TINY's program (epochs and
# checkpoints apart).
TINY_FLAGS = [
    "--env", "reacher-analytic", "--cycles", "2", "--episodes", "4", "--steps", "10",
    "--updates", "4", "--batch-size", "32", "--eval-episodes", "8",
    "--buffer-capacity", "2000", "--hidden-sizes", "32", "32",
]  # fmt: skip


def _load_cli():
    spec = importlib.util.spec_from_file_location("train_cli", ROOT / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CLI = _load_cli()


def cli(*argv) -> tuple[int, str, str]:
    """train.py's main in this process: its exit code, stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = CLI.main([str(arg) for arg in argv])
    return code, out.getvalue(), err.getvalue()


def one_error_line(err: str) -> str:
    """The one line of stderr, which starts with `error: `."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def train_process(*args, unset=(), **env) -> subprocess.CompletedProcess:
    """train.py ARGS in a fresh process, as a user runs it (on the CPU), with `env` added
    to the environment and `unset` taken out."""
    env = {**{k: v for k, v in os.environ.items() if k not in unset}, "JAX_PLATFORMS": "cpu",
           **env}  # fmt: skip
    return subprocess.run(
        [sys.executable, "train.py", *(os.fsencode(str(arg)) for arg in args)], cwd=ROOT,
        capture_output=True, text=True, errors="replace", timeout=600, env=env,
    )  # fmt: skip


def largest_data_file(step_dir: Path) -> Path:
    """The largest of the data files of a checkpoint's epoch folder."""
    return max(step_dir.glob("default/ocdbt.process_0/d/*"), key=lambda p: p.stat().st_size)


def truncate(step_dir: Path) -> None:
    """A checkpoint cut short: its largest data file halved."""
    path = largest_data_file(step_dir)
    os.truncate(path, path.stat().st_size // 2)
