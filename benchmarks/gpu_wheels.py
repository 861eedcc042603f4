"""The wheels the GPU machine needs to run the tested set, fetched here into ./.whl.

    python -m benchmarks.gpu_wheels          # then carry [".whl"] in each GPU call
    python -m benchmarks.gpu_wheels --list   # name==version fetched, bare names left

The lent machine has Python 3.12 with jax 0.11.2's GPU build and its own flax, optax,
numpy...; it reaches no package index. Every runtime dependency of mjxher is fetched at
constraints.txt's version, except LEFT_TO_THE_MACHINE: jax itself (the machine's GPU build
of the pinned version) and packages that decide no figure and would not fit the 64 MiB a
call carries. A run names any installed version that differs from the pins in its first
line (train.py), and its results record them (provenance.differing_from_pins).

On the GPU machine, before anything else:
    python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl
    export PYTHONPATH=/tmp/site:$PWD
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from mjxher.host.provenance import pinned, runtime_dependencies

ROOT = Path(__file__).resolve().parents[1]
LEFT_TO_THE_MACHINE = {
    # jax's GPU build: the pinned version, with its CUDA plugin
    "jax": "GPU build", "jaxlib": "GPU build",
    # large, and no figure depends on them: jax's SciPy, orbax's storage layer, plotting,
    # MuJoCo's viewer and asyncio's event loop
    "scipy": "34 MB", "tensorstore": "21 MB", "matplotlib": "plots", "contourpy": "plots",
    "cycler": "plots", "fonttools": "plots", "kiwisolver": "plots", "pillow": "plots",
    "pyparsing": "plots", "pyopengl": "viewer", "mujoco-studio": "viewer",
    "mujoco-studio-wasm": "viewer", "uvloop": "event loop",
}  # fmt: skip
PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64",
             "manylinux2014_x86_64", "manylinux1_x86_64")  # fmt: skip


def gpu_set() -> tuple[list[str], list[str]]:
    """(name==version fetched, names left to the machine), sorted."""
    pins = pinned()
    needed = runtime_dependencies()
    fetched = sorted(f"{name}=={pins[name]}" for name in needed - set(LEFT_TO_THE_MACHINE))
    return fetched, sorted(needed & set(LEFT_TO_THE_MACHINE))


def main(argv: list[str]) -> int:
    fetched, left = gpu_set()
    if argv == ["--list"]:
        print("\n".join(fetched + left))
        return 0
    out = ROOT / ".whl"  # ignored by git (.gitignore)
    shutil.rmtree(out, ignore_errors=True)  # one version of each: two stop the install there
    platforms = [arg for platform in PLATFORMS for arg in ("--platform", platform)]
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
         "--python-version", "3.12", "--implementation", "cp", *platforms, "-d", str(out),
         *fetched],
        check=True,
    )  # fmt: skip
    size = sum(f.stat().st_size for f in out.iterdir()) / 2**20
    print(f"{len(fetched)} wheels, {size:.0f} MiB in {out}; left to the machine: {', '.join(left)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
