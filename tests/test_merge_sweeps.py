"""benchmarks/merge_sweeps.py: a study run as one sweep and the same study run as two
(one per strategy) merge into the same tables; parts that are not one study are refused.

On the closed-form Reacher's tiny protocol (tests/protocols.py), 2 epochs."""

import csv
import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from protocols import NO_CHECKPOINTS, ROOT, TINY

from benchmarks.merge_sweeps import merge
from mjxher import ConfigError
from mjxher.host.grid import SweepConfig
from mjxher.host.sweep import run_sweep
from mjxher.host.tables import read_table

SETTINGS = ("strategy", "k", "seed", "learning_rate", "env")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """strategy=final,future x 2 seeds as one sweep (one program of 4 runs), and as two
    sweeps of one strategy each (a program of 2 runs, compiled once for both)."""
    out = tmp_path_factory.mktemp("study")
    options = dataclasses.replace(NO_CHECKPOINTS, out_dir=out)
    study = SweepConfig(base=dataclasses.replace(TINY, epochs=2), options=options, seeds=2)
    quiet = lambda *_: None  # noqa: E731
    run_sweep(dataclasses.replace(study, grid=("strategy=final,future",), name="one"), quiet)
    for strategy in ("final", "future"):
        run_sweep(dataclasses.replace(study, grid=(f"strategy={strategy}",), name=strategy), quiet)
    return out


def _untimed(rows):
    return [{k: v for k, v in row.items() if k != "epoch_seconds"} for row in rows]


def _close(mine: dict, theirs: dict) -> None:
    """The same columns, the same settings, counts and flags, and floats within 1e-5."""
    assert list(mine) == list(theirs)
    for name, value in mine.items():
        if isinstance(value, float):
            assert theirs[name] == pytest.approx(value, rel=1e-5, abs=1e-6), name
        else:
            assert theirs[name] == value, name


@pytest.mark.long  # three sweeps: one program of 4 runs, two of 2
def test_one_program_and_two_parts_merge_into_the_same_table(study, tmp_path):
    merged_one = merge([study / "one"], tmp_path / "from_one", print_fn=lambda *_: None)
    lines = []
    merged_two = merge([study / "final", study / "future"], tmp_path / "from_two", lines.append)
    assert lines == [f"merged 2 parts, 4 runs in 2 setups, into {tmp_path / 'from_two'}"]
    one, two = (read_table(tmp_path / name / "results.csv") for name in ("from_one", "from_two"))
    assert len(one) == len(two) == 4 * 2
    assert sorted(row["run"] for row in two) == [0, 0, 1, 1, 2, 2, 3, 3]  # renumbered uniquely
    # The same runs, settings and seeds, in the same order ...
    key = lambda row: (row["run"], *(row[n] for n in SETTINGS), row["epoch"])  # noqa: E731
    assert [key(row) for row in one] == [key(row) for row in two]
    # ... and the same numbers, to float32 rounding: a run's random keys come from its seed
    # alone, but XLA's CPU kernels for a program of 2 runs and one of 4 round differently
    # (measured: some values of the final runs differ in their last bit or two, 1e-7
    # relative; the future runs' are equal bit for bit).
    for mine, theirs in zip(_untimed(one), _untimed(two), strict=True):
        _close(mine, theirs)
    assert read_table(study / "one" / "results.csv") == one  # a merge of one part: itself
    assert len(merged_one["summary"]) == len(merged_two["summary"]) == 2
    for mine, theirs in zip(merged_one["summary"], merged_two["summary"], strict=True):
        _close(mine, theirs)
    with open(tmp_path / "from_two" / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert [row["strategy"] for row in summary] == ["final", "future"]
    assert [row["epochs_done_min"] for row in summary] == ["2", "2"]

    sweep = json.loads((tmp_path / "from_two" / "sweep.json").read_text())
    assert sweep["grid"] == ["strategy=final,future"] and sweep["seeds"] == 2
    assert [(run["strategy"], run["seed"], run["part"], run["part_run"]) for run in
            sweep["runs"]] == [("final", 0, 0, 0), ("final", 1, 0, 1), ("future", 0, 1, 0),
                               ("future", 1, 1, 1)]  # fmt: skip
    assert {run["part_dir"] for run in sweep["runs"]} == {str(study / "final"),
                                                         str(study / "future")}  # fmt: skip
    assert all(run["epochs_done"] == 2 and run["program"] for run in sweep["runs"])
    assert [part["grid"] for part in sweep["parts"]] == [["strategy=final"], ["strategy=future"]]
    timings = json.loads((tmp_path / "from_two" / "timings.json").read_text())
    assert [t["part"] for t in timings] == [str(study / "final"), str(study / "future")]
    assert all(t["runs"] == 2 and t["epochs_trained"] == 2 for t in timings)


def _copy(study: Path, part: str, to: Path) -> Path:
    shutil.copytree(study / part, to, ignore=shutil.ignore_patterns(".lock", "checkpoints"))
    return to


def _edit_base(folder: Path, **changes) -> None:
    sweep = json.loads((folder / "sweep.json").read_text())
    sweep["base"].update(changes)
    (folder / "sweep.json").write_text(json.dumps(sweep))


@pytest.mark.parametrize(
    "changes, message",
    [({"learning_rate": 0.01}, r"--learning-rate \(0.0003 in .*final, 0.01 in .*future\)"),
     ({"epochs": 3}, r"--epochs \(2 in .*, 3 in"), ({"env": "reacher"}, "--env"),
     ({"seed": 5, "out_dir": "elsewhere", "strategy": "kfinal"}, None)],
)  # fmt: skip
def test_parts_with_other_base_settings_are_refused(study, tmp_path, changes, message):
    future = _copy(study, "future", tmp_path / "future")
    _edit_base(future, **changes)
    if message is None:  # the seed, where files go and a grid axis may differ
        assert len(merge([study / "final", future], tmp_path / "out", lambda *_: None)["runs"]) == 4
        return
    with pytest.raises(ConfigError, match=f"not one study.*other than the grid's axes.*{message}"):
        merge([study / "final", future], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_same_run_in_two_parts_is_refused(study, tmp_path):
    again = _copy(study, "final", tmp_path / "again")
    with pytest.raises(ConfigError, match=r"same run \(strategy=final, seed=0\) is in two parts"):
        merge([study / "final", study / "future", again], tmp_path / "out")
    with pytest.raises(ConfigError, match="the same run"):  # one is in both
        merge([study / "one", study / "future"], tmp_path / "out")


@pytest.mark.parametrize("missing", ["results.csv", "sweep.json", "timings.json"])
def test_a_part_missing_its_files_is_one_error_line(study, tmp_path, missing):
    future = _copy(study, "future", tmp_path / "future")
    (future / missing).unlink()
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.merge_sweeps", str(study / "final"), str(future),
         "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == f"error: {future} lacks {missing}: not a sweep that ended (a sweep " \
        "writes results.csv after its first epoch, sweep.json when it starts, timings.json " \
        "when it ends or is stopped)\n"  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_a_part_cut_short_merges_and_the_tables_say_so(study, tmp_path):
    future = _copy(study, "future", tmp_path / "future")
    rows = (future / "results.csv").read_text().splitlines(keepends=True)
    (future / "results.csv").write_text("".join(rows[:3]))  # epoch 1 of both runs only
    lines = []
    merged = merge([study / "final", future], tmp_path / "out", lines.append)
    assert lines[0] == (f"note: the runs trained 1 to 2 of 2 epochs ({study / 'final'}: 2; "
                        f"{future}: 1); summary.csv gives each setup's epochs_done_min and "
                        "epochs_done_max")  # fmt: skip
    assert [run["epochs_done"] for run in merged["runs"]] == [2, 2, 1, 1]
    assert [(row["strategy"], row["epochs_done_min"], row["epochs_done_max"])
            for row in merged["summary"]] == [("final", 2, 2), ("future", 1, 1)]  # fmt: skip


def test_a_merge_writes_no_folder_over_another(study, tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="exists and is not an empty folder"):
        merge([study / "final"], tmp_path / "out")
    with pytest.raises(ConfigError, match="is one of the parts"):
        merge([study / "final"], study / "final")
