"""The installed packages are the set the suite last passed with (constraints.txt), and the
GPU machine gets the same set but jax's GPU build (benchmarks/gpu_wheels.py).

A newer MuJoCo, JAX or brax can move physics figures by more than our tolerances, so a
drift is named here, once, instead of surfacing as a parity test's failure."""

import importlib.metadata

from benchmarks.gpu_wheels import LEFT_TO_THE_MACHINE, gpu_set
from mjxher.host.provenance import VERSIONED, differing_from_pins, pinned, runtime_dependencies


def test_constraints_pin_the_physics_the_learner_and_every_dependency():
    pins = pinned()
    for name in VERSIONED:
        assert name in pins, f"constraints.txt pins no {name}"
    assert pins["mujoco"] == pins["mujoco-mjx"], "mujoco and mujoco-mjx are released together"
    unpinned = runtime_dependencies() - set(pins)
    assert not unpinned, f"mjxher depends on packages constraints.txt does not pin: {unpinned}"


def test_installed_versions_are_the_pinned_ones():
    differ = differing_from_pins()
    assert not differ, (
        "installed packages differ from constraints.txt: "
        + ", ".join(differ)
        + "; install with  bash install.sh"
    )


def test_the_gpu_gets_every_dependency_at_its_pin_but_jax_s_gpu_build():
    fetched, left = gpu_set()
    carried = dict(line.split("==") for line in fetched)
    assert set(carried) | set(left) == runtime_dependencies()
    assert all(pinned()[name] == version for name, version in carried.items())
    assert {"jax", "jaxlib"} <= set(left) <= set(LEFT_TO_THE_MACHINE)
    assert set(VERSIONED) - {"jax", "jaxlib"} <= set(carried), "the physics and the learner"


def test_a_run_off_the_pins_says_so_in_its_first_line(tmp_path, monkeypatch):
    from protocols import cli

    from mjxher.host import provenance

    monkeypatch.setattr(provenance, "CONSTRAINTS", tmp_path / "constraints.txt")
    (tmp_path / "constraints.txt").write_text("numpy==0.0.1\nno-such-tool==1.0\n")
    code, out, err = cli("report", "--gamma", "1.5", "--out-dir", tmp_path / "runs")
    installed = importlib.metadata.version("numpy")
    first = f"note: not the tested set (constraints.txt): numpy {installed} (pinned 0.0.1)"
    assert code == 2 and out.splitlines() == [first]  # the tool not installed is not named
    assert err.startswith("error: --gamma")
