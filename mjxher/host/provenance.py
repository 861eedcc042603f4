"""Where a result came from: device, versions, commit and date, for every figure we write."""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import subprocess
from pathlib import Path

import jax

ROOT = Path(__file__).resolve().parents[2]  # the repository: mjxher/host/ is two below


def commit(root: Path = ROOT) -> str:
    """HEAD's short hash, with "-dirty" when tracked files differ from it; MJXHER_COMMIT
    where the tree travelled without its history."""
    if os.environ.get("MJXHER_COMMIT"):
        return os.environ["MJXHER_COMMIT"]
    try:
        head = _git(root, "rev-parse", "--short", "HEAD")
        changed = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    # A figure from uncommitted code must not pass for HEAD's.
    return f"{head}-dirty" if changed else head


def _git(root: Path, *args: str) -> str:
    out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True)
    return out.stdout.strip()


# Read once, when the code is imported: a long run names the commit of the code it
# runs, even if the tree changes before it writes its results.
RUNNING_COMMIT = commit()


# The packages whose versions decide a figure: the physics, the env API, the learner.
VERSIONED = (
    "jax",
    "jaxlib",
    "mujoco",
    "mujoco-mjx",
    "brax",
    "flax",
    "optax",
    "orbax-checkpoint",
    "numpy",
)


def versions(*extra: str) -> dict[str, str]:
    """The installed version of each package in VERSIONED and `extra` ("missing" where
    one is not installed)."""
    found = {}
    for name in (*VERSIONED, *extra):
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "missing"
    return found


# The tested set; absent where mjxher was installed from a wheel, not a clone.
CONSTRAINTS = ROOT / "constraints.txt"


def normalise(name: str) -> str:
    """A distribution's name as pip compares them."""
    return name.lower().replace("_", "-").replace(".", "-")


def pinned() -> dict[str, str]:
    """constraints.txt's `name==version` lines by normalised name ({} without the file)."""
    if not CONSTRAINTS.exists():
        return {}
    pins = {}
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[normalise(name)] = version
    return pins


def differing_from_pins() -> list[str]:
    """Each installed package whose version is not constraints.txt's, as "name version
    (pinned version)"; those of VERSIONED also when missing. Pinned tools a run does not
    load (pytest, gymnasium) count only where they are installed."""
    differ = []
    for name, version in pinned().items():
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            if name not in VERSIONED:
                continue
            installed = "missing"
        if installed != version:
            differ.append(f"{name} {installed} (pinned {version})")
    return differ


def runtime_dependencies(distribution: str = "mjxher") -> set[str]:
    """The normalised names of what `pip install mjxher` brings (no extras), mjxher left
    out: the packages constraints.txt must pin and the GPU machine must get."""
    from packaging.requirements import Requirement

    seen: set[str] = set()
    todo = [distribution]
    while todo:
        name = normalise(todo.pop())
        if name in seen:
            continue
        seen.add(name)
        for text in importlib.metadata.distribution(name).requires or []:
            requirement = Requirement(text)
            if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
                todo.append(requirement.name)
    return seen - {normalise(distribution)}


def provenance() -> dict:
    device = jax.devices()[0]
    return {
        "platform": device.platform,
        "device": device.device_kind,
        "device_count": jax.device_count(),
        "jax": jax.__version__,
        "versions": versions(),
        "differs_from_pins": differing_from_pins(),
        "commit": RUNNING_COMMIT,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
