"""benchmarks/intervals.py: IQMs and bootstrap CIs (rliable) of a sweep's setups, from a
small synthetic results table; skipped without rliable (the `study` extra)."""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("rliable")

from protocols import ROOT  # noqa: E402

from benchmarks.intervals import (  # noqa: E402
    Args,
    curve_estimates,
    interval_estimates,
    main,
    setups_of,
)
from mjxher.host.tables import write_table  # noqa: E402

# Per setup, each seed's success rate in epochs 1 to 4. future: 8 seeds, so that the IQM
# trims two from each end; final: 3, whose IQM is their mean; none never reaches 90%.
SUCCESS = {
    ("future", 4): [[0.2, 0.5, 0.9, 1.0], [0.1, 0.4, 0.8, 0.9], [0.3, 0.9, 1.0, 1.0],
                    [0.0, 0.2, 0.5, 0.95], [0.2, 0.6, 0.9, 0.9], [0.1, 0.3, 0.6, 0.7],
                    [0.4, 0.9, 0.9, 1.0], [0.0, 0.1, 0.2, 0.3]],
    ("future", 8): [[0.5, 0.9, 1.0, 1.0], [0.4, 0.8, 0.9, 1.0], [0.6, 0.95, 1.0, 1.0]],
    ("final", 1): [[0.1, 0.3, 0.6, 0.9], [0.0, 0.2, 0.5, 0.8], [0.2, 0.4, 0.9, 1.0]],
    ("none", 0): [[0.0, 0.05, 0.1, 0.1], [0.05, 0.0, 0.05, 0.1], [0.0, 0.0, 0.1, 0.05]],
}  # fmt: skip


def _results() -> list[dict]:
    rows, run = [], 0
    for (strategy, k), seeds in SUCCESS.items():
        for seed, series in enumerate(seeds):
            rows += [{"run": run, "strategy": strategy, "k": k, "env": "reacher", "seed": seed,
                      "epoch": epoch, "eval_success_rate": success, "diverged": False}
                     for epoch, success in enumerate(series, start=1)]  # fmt: skip
            run += 1
    return rows


def _iqm(values) -> float:
    """The 25% trimmed mean, by hand: floor(n / 4) cut from each end of the sorted values."""
    values = np.sort(np.asarray(values, dtype=float))
    cut = len(values) // 4
    return float(values[cut : len(values) - cut].mean())


def test_the_iqm_of_known_values_is_right_and_its_ci_contains_it():
    setups, epochs, names = setups_of(_results())
    assert epochs == 4 and names == ["strategy", "k"]
    assert [setup.label for setup in setups] == [
        "strategy=future k=4", "strategy=future k=8", "strategy=final k=1", "strategy=none k=0"
    ]  # fmt: skip
    rows = interval_estimates(setups, target=0.9, reps=2000, seed=0)
    for row, seeds in zip(rows, SUCCESS.values(), strict=True):
        means = [np.mean(series) for series in seeds]
        first = [next((e for e, s in enumerate(series, 1) if s >= 0.9), 5) for series in seeds]
        assert row["runs"] == len(seeds)
        assert row["mean_success_iqm"] == pytest.approx(_iqm(means), abs=1e-12)
        assert row["first_epoch_iqm"] == pytest.approx(_iqm(first), abs=1e-12)
        assert row["reaching"] == sum(f <= 4 for f in first)
        for name in ("mean_success", "first_epoch"):
            assert row[f"{name}_low"] <= row[f"{name}_iqm"] <= row[f"{name}_high"]
    future = rows[0]
    assert future["mean_success_iqm"] == pytest.approx(
        np.mean(sorted(np.mean(s) for s in SUCCESS[("future", 4)])[2:6])
    )  # 8 runs: the middle 4
    assert future["mean_success_low"] < future["mean_success_high"]  # 8 distinct values
    assert rows[3]["first_epoch_iqm"] == 5 and rows[3]["reaching"] == 0  # never: epoch E + 1
    # the same seed gives the same intervals
    again = interval_estimates(setups, target=0.9, reps=2000, seed=0)
    assert again == rows


def test_the_per_epoch_curve_is_each_epochs_iqm_inside_its_band():
    from rliable.metrics import aggregate_iqm

    setups, _, _ = setups_of(_results())
    curves = curve_estimates(setups, reps=500, seed=0)
    for setup in setups:
        points, (low, high) = curves[setup.label]
        expected = [aggregate_iqm(setup.success[:, e]) for e in range(setup.success.shape[1])]
        np.testing.assert_allclose(points, expected, rtol=0, atol=1e-12)
        assert np.all(low <= points + 1e-12) and np.all(points <= high + 1e-12)


def test_the_table_has_a_row_per_setup_and_the_figures_are_written(tmp_path, capsys):
    write_table(tmp_path / "results.csv", _results())
    curves, versus = tmp_path / "curves.png", tmp_path / "k.png"
    main(Args((tmp_path,), reps=300, curves=curves, versus_k=versus))
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ("IQM over runs [95% bootstrap CI], epochs 1-4; a run that never reaches "
                      "90% counts as epoch 5")  # fmt: skip
    table = [line for line in out if line.startswith("| ")]
    assert table[0] == ("| strategy | k | runs | mean success, epochs 1-4 | first epoch at 90% "
                        "| runs reaching 90% |")  # fmt: skip
    assert len(table) == 1 + len(SUCCESS)
    # 3 runs: the IQM trims none, the mean of each run's mean over epochs
    none, final = (np.mean([np.mean(s) for s in SUCCESS[key]]) for key in (("none", 0),
                                                                        ("final", 1)))  # fmt: skip
    assert table[-1].startswith(f"| none | 0 | 3 | {none:.1%} [") and table[-1].endswith("| 0/3 |")
    assert table[3].startswith(f"| final | 1 | 3 | {final:.1%} [") and table[3].endswith("| 2/3 |")
    assert "| 5.0 [5.0, 5.0] |" in table[-1]  # never reaching 90%: epoch E + 1, all runs
    for figure in (curves, versus):
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_runs_cut_short_are_read_over_the_epochs_all_of_them_have(tmp_path):
    rows = [row for row in _results() if not (row["run"] == 0 and row["epoch"] == 4)]
    setups, epochs, _ = setups_of(rows)
    assert epochs == 3 and all(setup.success.shape[1] == 3 for setup in setups)


def test_without_rliable_it_says_how_to_install_it(tmp_path):
    write_table(tmp_path / "results.csv", _results())
    hide = "import sys; sys.modules['rliable'] = None; sys.argv[1:] = [sys.argv[1]]; "
    done = subprocess.run(
        [sys.executable, "-c", hide + "import runpy; runpy.run_path('benchmarks/intervals.py', "
         "run_name='__main__')", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        "error: interval estimates need rliable (the study extra): pip install -e '.[study]' "
        "-c constraints.txt"
    ]
