"""panda-gym's measured ee motion: tools/panda_gym_motion.py's committed results
(PyBullet is not a test dependency, so the tests read what the script measured)."""

import json
from pathlib import Path

import pytest

RESULTS = sorted(Path(__file__).parents[1].glob("results/*-panda-motion/panda_motion.json"))


def panda_gym_motion() -> dict:
    """panda-gym's figures from the newest results file that has them (they do not
    depend on our sources)."""
    for path in reversed(sorted(RESULTS, key=_date)):
        results = json.loads(path.read_text())
        if "panda-gym" in results["envs"]:
            return results["envs"]["panda-gym"]
    pytest.fail("no results/*-panda-motion/panda_motion.json with panda-gym's figures")


def _date(path: Path) -> str:
    return json.loads(path.read_text())["meta"]["date"]
