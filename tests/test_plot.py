"""train.py plot: a figure from real sweep and run files, and a clear error without them."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjxher.core.config import ConfigError
from mjxher.host.logger import MetricsWriter
from mjxher.trained.plot import (
    PlotConfig,
    ablation,
    draw_ablation,
    draw_curves,
    plot,
    read_epochs,
    setups,
)

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "results" / "h100-b61277a" / "panda-analytic"  # a real 40-epoch sweep


def _run_folder(path: Path, strategy: str, successes: list[float]) -> Path:
    path.mkdir()
    (path / "config.json").write_text(
        json.dumps({"env": "reacher", "strategy": strategy, "seed": 0, "k": 4})
    )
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


def test_one_run_curve_says_1_seed_on_whole_epochs(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = _run_folder(tmp_path / "run", "kfinal", [0.2, 0.6, 0.9])
    _, axes = plt.subplots(1, 2)
    draw_curves(axes, setups(read_epochs(run), ()))
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["all runs (1 seed)"]
    for axis in axes:
        ticks = [t for t in axis.get_xticks() if 1 <= t <= 3]
        assert ticks == [1.0, 2.0, 3.0]  # no 1.5, 2.5
    plt.close("all")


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


KABLATION = ROOT / "results" / "h100-60b8158" / "kablation"  # 5 strategies x k 1-8


def test_versus_k_reads_each_runs_success_at_the_epoch():
    points, epoch = ablation(read_epochs(KABLATION), "k", (), 5)
    assert epoch == 5 and set(points) == {
        f"strategy={s}" for s in ("final", "kfinal", "future", "episode", "random")
    }
    with open(KABLATION / "results.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["strategy"] == "kfinal" and r["k"] == "4"]
    at_5 = sorted(float(r["eval_success_rate"]) for r in rows if r["epoch"] == "5")
    first_5 = [float(r["eval_success_rate"]) for r in rows if int(r["epoch"]) <= 5]
    kfinal_4 = points["strategy=kfinal"][4]
    assert len(kfinal_4) == 5  # seeds
    assert sorted(at for at, _ in kfinal_4) == at_5
    assert np.mean([early for _, early in kfinal_4]) == pytest.approx(np.mean(first_5))


def test_versus_plot_draws_a_setup_without_the_setting_as_a_level(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    final = _run_folder(tmp_path / "final", "final", [0.3, 0.5, 0.7, 0.8, 0.9])
    rows = [r for r in read_epochs(KABLATION) if r["strategy"] == "kfinal"] + read_epochs(final)
    points, epoch = ablation(rows, "k", ("strategy",), 5)
    figure, axes = plt.subplots(1, 2)
    draw_ablation(axes, points, epoch, "k")
    lines = {line.get_label().split(" (")[0]: line for line in axes[0].lines}
    plt.close(figure)
    assert list(lines["strategy=kfinal"].get_xdata()) == [0, 1, 2, 3]  # k = 1, 2, 4, 8
    level = lines["strategy=final"]  # one run at k = 4 only: drawn across every k
    assert level.get_linestyle() == "--" and list(level.get_xdata()) == [0, 3]
    assert list(level.get_ydata()) == pytest.approx([90.0, 90.0])  # its epoch-5 success
    out = plot(PlotConfig(dirs=(KABLATION, final), out=tmp_path / "k.png", versus="k",
                          select=("strategy=kfinal,final",), label_by=("strategy",)))  # fmt: skip
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "options, message",
    [({"versus": "colour"}, "--versus colour: not a setting"),
     ({"versus": "k", "epoch": 41}, "--epoch 41: every run has epochs 1 to 40"),
     ({"epoch": 3}, "give --versus too"),
     ({"versus": "k", "label_by": ("k",)}, "leave it out of --label-by"),
     ({"versus": "k", "label_by": ("colour",)}, "--label-by colour: not settings")],
)  # fmt: skip
def test_bad_versus_options_get_one_clear_error(tmp_path, options, message):
    with pytest.raises(ConfigError, match=message):
        plot(PlotConfig(dirs=(KABLATION,), out=tmp_path / "f.png", **options))
    assert not (tmp_path / "f.png").exists()


def test_folders_whose_runs_differ_beyond_the_table_are_never_drawn_as_one(tmp_path):
    """Two sweeps alike but for a setting results.csv has no column for (the initial
    weights) are two setups each; an older table without a newer setting reads its default."""
    import shutil

    lecun, glorot = tmp_path / "lecun", tmp_path / "glorot"
    shutil.copytree(SWEEP, lecun)
    shutil.copytree(SWEEP, glorot)
    sweep = json.loads((glorot / "sweep.json").read_text())
    sweep["base"]["weight_init"] = "glorot_uniform"
    (glorot / "sweep.json").write_text(json.dumps(sweep))
    rows = read_epochs(lecun) + read_epochs(glorot)
    assert "grasp_start" not in (SWEEP / "results.csv").read_text().splitlines()[0]
    assert {row["grasp_start"] for row in rows} == {0.0}
    grouped = setups(rows, ())
    assert len(grouped) == 8 and all(len(runs) == 5 for runs in grouped.values())
    assert "reward=sparse, strategy=none, weight_init=glorot_uniform" in grouped
    assert "reward=sparse, strategy=none, weight_init=lecun_normal" in grouped
