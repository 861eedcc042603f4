"""A script in a fresh Python process, for JAX settings that are process-wide (x64,
the host device count) and so must not leak into the rest of the suite."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_script(script: str, *args, **env_vars: str):
    """Run `script` with `args` and extra environment variables; its last stdout line,
    parsed as JSON. Fails the test with the script's stderr if it fails."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_vars}
    out = subprocess.run(
        [sys.executable, "-c", script, *map(str, args)],
        env=env, capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])
