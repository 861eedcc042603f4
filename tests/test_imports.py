"""Importing the project starts no JAX backend: `jax.distributed.initialize` must be able
to run after every import (train.py imports first, then initialises for --distributed)."""

import ast
from pathlib import Path

from fresh_process import run_script

IMPORT_ALL = """
import importlib, importlib.util, json, pkgutil, sys
from jax._src import xla_bridge  # backends_are_initialized: no public equivalent

def imported(name):
    return importlib.import_module(name)

first = None
names = []
for package in ("mjxher", "envs", "benchmarks", "tools"):
    names.append(package)
    imported(package)
    names += [info.name for info in pkgutil.walk_packages(sys.modules[package].__path__,
                                                           package + ".")]
for name in [*names, "train.py"]:
    if name == "train.py":
        spec = importlib.util.spec_from_file_location("train_cli", "train.py")
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
    else:
        imported(name)
    if first is None and xla_bridge.backends_are_initialized():
        first = name
print(json.dumps({"modules": names, "first_to_start_a_backend": first}))
"""


def test_importing_every_module_and_train_py_starts_no_jax_backend():
    result = run_script(IMPORT_ALL, JAX_PLATFORMS="cpu")
    modules = result["modules"]
    # The walk found the packages' modules (a broken walk would pass vacuously).
    for name in ("mjxher.core.sac", "mjxher.core.networks", "mjxher.host.sweep",
                 "mjxher.trained.plot", "envs.reacher_analytic", "envs.panda",
                 "benchmarks.common", "tools.object_tasks.slide"):  # fmt: skip
        assert name in modules, name
    assert result["first_to_start_a_backend"] is None, result["first_to_start_a_backend"]


def test_the_settings_load_no_env_until_one_is_asked_for():
    """The registry imports an env's module on first use: reading the settings (and
    `--help`) loads neither the Panda's MJCF code nor the Reacher's."""
    loaded = run_script(
        "import json, sys, mjxher.core.config, mjxher.host.grid\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('envs'))))",
        JAX_PLATFORMS="cpu",
    )
    assert loaded == ["envs", "envs.base", "envs.goals", "envs.registry"], loaded


TOOLS_NOT_DEPENDENCIES = {"pybullet", "panda_gym"}  # pyproject.toml installs neither


def test_no_test_module_imports_a_tool_that_ci_does_not_install():
    """A top-level `import pybullet` in a test module stops collection where pybullet is
    missing (CI): such modules must go through `pytest.importorskip` or committed data."""
    offenders = []
    for path in sorted(Path(__file__).parent.glob("*.py")):
        for node in ast.parse(path.read_text()).body:  # module level only
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            offenders += [f"{path.name}: {n}" for n in names
                          if n.split(".")[0] in TOOLS_NOT_DEPENDENCIES]  # fmt: skip
    assert not offenders, offenders


ROOT = Path(__file__).resolve().parents[1]


def _imported_names(path: Path) -> list[str]:
    """Every module name `path` imports, at any depth (a lazy import counts too)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.append(node.module or "")
    return names


def test_benchmarks_and_tools_import_the_library_never_the_tests():
    """benchmarks/ -> tools/ -> mjxher/, envs/: no benchmark or tool imports a module of
    tests/ (nor puts tests/ on sys.path), and no tool imports a benchmark."""
    test_modules = {path.stem for path in (ROOT / "tests").glob("*.py")} | {"tests"}
    forbidden_in = {"benchmarks": test_modules, "tools": test_modules | {"benchmarks"}}
    offenders = []
    for folder, forbidden in forbidden_in.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            where = path.relative_to(ROOT)
            offenders += [f"{where}: {name}" for name in _imported_names(path)
                          if name.split(".")[0] in forbidden]  # fmt: skip
            if "sys.path" in path.read_text():
                offenders.append(f"{where}: sys.path")
    assert not offenders, offenders


# mjxher's layers, each importing only itself and those before it (README's layout).
LAYERS = ("core", "host", "trained")


def test_the_library_layers_import_one_way():
    """core -> envs; host -> core; trained -> host, core; envs -> nothing of mjxher."""
    offenders = []
    for path in sorted((ROOT / "mjxher").rglob("*.py")):
        where = path.relative_to(ROOT)
        layer = path.parent.name
        allowed = LAYERS[: LAYERS.index(layer) + 1] if layer in LAYERS else LAYERS
        for name in _imported_names(path):
            parts = name.split(".")
            if parts[0] != "mjxher":
                continue
            if len(parts) < 2 or parts[1] not in allowed:
                offenders.append(f"{where}: {name}")
    for path in sorted((ROOT / "envs").rglob("*.py")):
        offenders += [f"{path.relative_to(ROOT)}: {name}" for name in _imported_names(path)
                      if name.split(".")[0] == "mjxher"]  # fmt: skip
    assert not offenders, offenders
    assert {path.parent.name for path in (ROOT / "mjxher").glob("*/*.py")} == set(LAYERS)


# What the compiled core must not load: the command line's parser, and the host's layer.
NOT_IN_THE_CORE = ("tyro", "mjxher.host")


def test_the_core_names_neither_the_command_line_nor_the_host():
    """mjxher.core is the algorithm alone: no module of it imports tyro or mjxher.host,
    at any depth (a lazy import counts too)."""
    offenders = [f"{path.relative_to(ROOT)}: {name}"
                 for path in sorted((ROOT / "mjxher" / "core").rglob("*.py"))
                 for name in _imported_names(path)
                 if any(name == banned or name.startswith(banned + ".")
                        for banned in NOT_IN_THE_CORE)]  # fmt: skip
    assert not offenders, offenders


def test_importing_the_core_and_every_env_loads_neither_tyro_nor_the_host():
    """Nor does anything the core imports (envs, flax, brax, ...) bring them in."""
    loaded = run_script(
        "import importlib, json, pkgutil, sys\n"
        "import envs, mjxher.core\n"
        "for info in pkgutil.walk_packages(mjxher.core.__path__, 'mjxher.core.'):\n"
        "    importlib.import_module(info.name)\n"
        "for name in envs.ENV_NAMES:\n"
        "    envs.env_class(name)\n"
        f"banned = {NOT_IN_THE_CORE!r}\n"
        "print(json.dumps(sorted(m for m in sys.modules\n"
        "                        if any(m == b or m.startswith(b + '.') for b in banned))))",
        JAX_PLATFORMS="cpu",
    )
    assert loaded == [], loaded


def test_plotting_and_export_load_neither_the_trainer_nor_the_envs():
    loaded = run_script(
        "import json, sys, mjxher.trained.plot, mjxher.trained.export\n"
        "heavy = ('mjxher.core.trainer', 'mjxher.core.sac', 'mjxher.core.rollout',\n"
        "         'envs.reacher', 'envs.panda')\n"
        "print(json.dumps([name for name in heavy if name in sys.modules]))",
        JAX_PLATFORMS="cpu",
    )
    assert loaded == [], loaded


def test_importing_mjxher_changes_neither_xla_flags_nor_exception_hooks():
    changed = run_script(
        "import json, os, sys\n"
        "before = (os.environ.get('XLA_FLAGS'), sys.excepthook, sys.unraisablehook)\n"
        "import mjxher, mjxher.host.run, mjxher.host.sweep, mjxher.trained.evaluate\n"
        "after = (os.environ.get('XLA_FLAGS'), sys.excepthook, sys.unraisablehook)\n"
        "print(json.dumps([i for i, (a, b) in enumerate(zip(before, after)) if a != b]))",
        JAX_PLATFORMS="cpu",
        XLA_FLAGS="",
    )
    assert changed == [], changed
