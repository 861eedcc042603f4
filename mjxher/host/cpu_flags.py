"""XLA CPU flags set before jax starts (this module must not import jax).

jaxlib 0.10's new XLA CPU fusion emitters make MJX programs compile and run several
times slower than the classic ones (envs/panda.py has the figures), so on a machine
without a CUDA plugin we ask for the classic emitters. The flag is left alone
where the user set it, and on jaxlib versions it was not measured on.
"""

import importlib.metadata
import os

FLAG = "--xla_cpu_use_fusion_emitters=false"


def _installed(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def cuda_plugin_installed() -> bool:
    return any(_installed(name) for name in ("jax-cuda12-plugin", "jax-cuda13-plugin"))


def use_classic_cpu_emitters() -> None:
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" in flags or cuda_plugin_installed():
        return
    if (_installed("jaxlib") or "").startswith("0.10."):
        os.environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
