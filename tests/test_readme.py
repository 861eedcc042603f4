"""The README's table of differences from the report agrees with the code."""

import re
import subprocess
import sys
from pathlib import Path

from mjxher.host.presets import IMPROVEMENTS, QUICK, REPORT

ROOT = Path(__file__).resolve().parents[1]


def _differences_table() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("### Where `quick` differs from the report", 1)[1].split("\n#", 1)[0]
    return [line for line in section.splitlines() if line.startswith("| ") and "---" not in line]


def _flags(rows: list[str]) -> list[str]:
    return [flag for row in rows for flag in re.findall(r"(--[a-z-]+)", row.split("|")[-2])]


def test_every_flag_in_the_differences_table_exists():
    help_text = subprocess.run(
        [sys.executable, "train.py", "report", "--help"], cwd=ROOT, capture_output=True,
        text=True, timeout=120,
    ).stdout  # fmt: skip
    flags = _flags(_differences_table())
    assert flags
    for flag in flags:
        assert flag in help_text, flag


def test_every_improvement_of_quick_has_a_row_whose_flag_turns_it_off():
    flags = _flags(_differences_table())
    for name, report_value in IMPROVEMENTS:
        flag = "--" + name.replace("_", "-")
        if isinstance(report_value, bool):
            flag = flag if report_value else "--no-" + flag[2:]
        assert flag in flags, name
    assert QUICK.epochs != REPORT.epochs and "--epochs" in flags
