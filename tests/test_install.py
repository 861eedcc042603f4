"""install.sh, the README's first command: where no Python 3.12 is found it says so in one
line and makes nothing (never pip's resolver trace)."""

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def install(tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    """install.sh from a copy of it in `tmp_path`, with only these variables and a PATH of
    bash and dirname alone (no python3.12, pyenv or uv on it)."""
    shutil.copy(ROOT / "install.sh", tmp_path / "install.sh")
    tools = tmp_path / "bin"
    tools.mkdir(exist_ok=True)
    for name in ("bash", "dirname"):
        (tools / name).symlink_to(shutil.which(name))
    return subprocess.run(
        [str(tools / "bash"), str(tmp_path / "install.sh")], capture_output=True, text=True,
        timeout=60, env={"PATH": str(tools), **env},
    )  # fmt: skip


def test_an_interpreter_that_is_not_3_12_is_refused_with_one_line(tmp_path):
    python311 = tmp_path / "python3.11"
    python311.write_text("#!/bin/sh\nexit 1\n")  # what `sys.version_info[:2] != (3, 12)` gives
    python311.chmod(0o755)
    out = install(tmp_path, PYTHON=str(python311))
    assert out.returncode == 1 and out.stdout == ""
    assert out.stderr.splitlines() == [
        f"error: mjxher's tested set needs Python 3.12 (found {python311}): install it (pyenv "
        "install 3.12, uv python install 3.12, or your system's python3.12 package) or set "
        "PYTHON=/path/to/python3.12"
    ]
    assert not (tmp_path / ".venv").exists()


def test_no_python_3_12_anywhere_is_refused_with_one_line(tmp_path):
    out = install(tmp_path)
    assert out.returncode == 1
    assert out.stderr.startswith("error: mjxher's tested set needs Python 3.12 (found none)")
    assert len(out.stderr.splitlines()) == 1 and not (tmp_path / ".venv").exists()


def test_the_install_adds_only_the_library_and_its_tasks():
    """`pip install` puts `mjxher` and `envs` on the import path, not the clone's tools/ and
    benchmarks/ (names other packages use): these run from the clone."""
    import fnmatch
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = config["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = [path.parent.name for path in ROOT.glob("*/__init__.py")]
    assert {"tools", "benchmarks"} <= set(packages)  # the walk sees the clone's packages
    installed = {name for name in packages if any(fnmatch.fnmatch(name, p) for p in include)}
    assert installed == {"mjxher", "envs"}
