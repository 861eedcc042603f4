"""Where a result came from: device, versions, commit and date, for every figure we write."""

from __future__ import annotations

import datetime
import os
import subprocess

import jax


def commit() -> str:
    """HEAD's short hash; MJXHER_COMMIT where the tree travelled without its history."""
    if os.environ.get("MJXHER_COMMIT"):
        return os.environ["MJXHER_COMMIT"]
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def provenance() -> dict:
    device = jax.devices()[0]
    return {
        "platform": device.platform,
        "device": device.device_kind,
        "device_count": jax.device_count(),
        "jax": jax.__version__,
        "commit": commit(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
