"""train.py plot: a figure from real sweep and run files, and a clear error without them."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mjxher.config import ConfigError
from mjxher.logger import MetricsWriter
from mjxher.plot import PlotConfig, plot, read_epochs, setups

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "docs" / "results" / "h100-b61277a" / "panda-analytic"  # a real 40-epoch sweep


def _run_folder(path: Path, strategy: str, successes: list[float]) -> Path:
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"strategy": strategy, "seed": 0, "k": 4}))
    writer = MetricsWriter(path, tensorboard=False)
    for epoch, success in enumerate(successes, 1):
        writer.write(
            {"epoch": epoch, "eval_success_rate": success, "eval_return": -50 * (1 - success)}
        )
    writer.close()
    return path


def test_a_sweep_gives_one_setup_per_setting_with_every_seed():
    grouped = setups(read_epochs(SWEEP), ())
    assert len(grouped) == 4  # strategy future/none x reward sparse/dense
    assert all(len(runs) == 5 for runs in grouped.values())
    assert "reward=sparse, strategy=none" in grouped


def test_plot_writes_a_png_of_sweeps_and_runs_together(tmp_path):
    run = _run_folder(tmp_path / "run", "kfinal", [0.2, 0.6, 0.9])
    out = plot(PlotConfig(dirs=(SWEEP, run), out=tmp_path / "fig.png"))
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_a_folder_without_results_gets_one_error_line(tmp_path):
    done = subprocess.run(
        [sys.executable, "train.py", "plot", str(tmp_path), "--out", str(tmp_path / "f.png")],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert (
        done.stderr.strip()
        == f"error: {tmp_path} holds no results.csv (a sweep) or metrics.csv (a run)"
    )
    assert not (tmp_path / "f.png").exists()


def test_select_keeps_only_the_named_setups(tmp_path):
    out = plot(PlotConfig(dirs=(SWEEP,), out=tmp_path / "f.png", select=("strategy=none",)))
    assert out.exists()
    with pytest.raises(ConfigError, match="no finished epochs"):
        plot(PlotConfig(dirs=(SWEEP,), out=tmp_path / "g.png", select=("strategy=final",)))


def test_an_unknown_legend_setting_is_refused():
    with pytest.raises(ConfigError, match="--label-by colour"):
        setups(read_epochs(SWEEP), ("colour",))
