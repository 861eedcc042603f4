"""The installed packages are the set the suite last passed with (constraints.txt).

A newer MuJoCo, JAX or brax can move physics figures by more than our tolerances, so a
drift is named here, once, instead of surfacing as a parity test's failure."""

import importlib.metadata
from pathlib import Path

CONSTRAINTS = Path(__file__).resolve().parents[1] / "constraints.txt"


def pinned() -> dict[str, str]:
    """constraints.txt's `name==version` lines, by normalised name."""
    pins = {}
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[normalise(name)] = version
    return pins


def normalise(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def test_constraints_pin_the_physics_and_the_learner():
    pins = pinned()
    for name in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "numpy"):
        assert name in pins, f"constraints.txt pins no {name}"
    assert pins["mujoco"] == pins["mujoco-mjx"], "mujoco and mujoco-mjx are released together"


def test_installed_versions_are_the_pinned_ones():
    differ = []
    for name, version in pinned().items():
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            installed = "not installed"
        if installed != version:
            differ.append(f"{name} {installed} (pinned {version})")
    assert not differ, (
        "installed packages differ from constraints.txt: "
        + ", ".join(differ)
        + '; install with  pip install -e ".[dev]" -c constraints.txt'
    )
