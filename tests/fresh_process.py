"""A script in a fresh Python process, for JAX settings that are process-wide (x64,
the host device count) and so must not leak into the rest of the suite."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


# A fresh process gets this long (the slowest takes about 2 minutes on 2 loaded cores);
# one that has not ended by then is stuck, and fails its test.
TIMEOUT_S = 420


def run_script(script: str, *args, **env_vars: str):
    """Run `script` with `args` and extra environment variables; its last stdout line,
    parsed as JSON. Fails the test with the script's stderr if it fails or is stuck."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_vars}
    command = [sys.executable, "-c", script, *map(str, args)]
    out = subprocess.run(
        command, env=env, capture_output=True, text=True, cwd=ROOT, timeout=TIMEOUT_S
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])
