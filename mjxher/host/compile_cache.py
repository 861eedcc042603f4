"""JAX's persistent compile cache, on by default for the command line.

Compiling is most of a short run's time, and a rerun, a resumed run or a run with new
traced settings compiles the same programs again. The cache lives in the user's cache
folder (`$XDG_CACHE_HOME/mjxher/jax`, else `~/.cache/mjxher/jax`). JAX's own setting
`JAX_COMPILATION_CACHE_DIR` chooses another folder; set it to an empty string to turn the
cache off.
"""

from __future__ import annotations

import os
from pathlib import Path


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mjxher" / "jax"


def enable() -> str | None:
    """Point JAX's persistent cache at the default folder unless the user chose one; the
    folder in use, or None when the cache is off."""
    import jax

    chosen = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    if chosen is not None:
        return chosen or None
    folder = default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # an unwritable home: run without the cache rather than fail
    jax.config.update("jax_compilation_cache_dir", str(folder))
    # Small programs too: a CPU run's epoch compiles in seconds to minutes.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return str(folder)
