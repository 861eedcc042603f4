"""train.py eval and export on trained checkpoints: a run's kept epochs, a sweep's runs,
the exported policy against the checkpoint's, videos, and the clear errors.

A tiny closed-form Reacher run and sweep (compiled in seconds) stand in for real ones;
the transfer tests use the committed exported policies of a real run."""

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest
from protocols import cli, one_error_line, train_process

from mjxher import TrainConfig, Trainer
from mjxher.host.grid import SweepConfig
from mjxher.host.options import RunOptions
from mjxher.host.run import train
from mjxher.host.sweep import run_sweep
from mjxher.trained.evaluate import EvalConfig, find_run, restore_policy, saved_epochs
from mjxher.trained.evaluate import main as eval_main
from mjxher.trained.export import ExportConfig
from mjxher.trained.export import main as export_main
from mjxher.trained.policy import NumpyPolicy

ROOT = Path(__file__).resolve().parents[1]
TINY = TrainConfig(
    env="reacher-analytic", epochs=2, cycles=2, episodes=4, steps=10, updates=4,
    batch_size=32, eval_episodes=8, buffer_capacity=2_000, hidden_sizes=(32, 32),
)  # fmt: skip
OPTIONS = RunOptions(keep_checkpoints=2, run_name="tiny")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    train(TINY, dataclasses.replace(OPTIONS, out_dir=out), print_fn=lambda *_: None,
          tensorboard=False)  # fmt: skip
    return out / "tiny"


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    """Two runs in one program that differ in their threshold: 1.5 m is more than the arm
    can ever be from the target (0.21 + 0.2), so every episode of run 1 succeeds."""
    out = tmp_path_factory.mktemp("sweeps")
    base = dataclasses.replace(TINY, epochs=1)
    run_sweep(SweepConfig(base=base, options=RunOptions(out_dir=out), grid=("threshold=0.015,1.5",),
                          name="sw"), lambda *_: None)  # fmt: skip
    return out / "sw"


run_cli = train_process


def test_eval_reports_the_last_or_a_chosen_epoch(run_dir):
    assert saved_epochs(run_dir / "checkpoints") == [1, 2]
    lines = []
    assert eval_main(EvalConfig(run_dir, episodes=16), print_fn=lines.append) == 0
    assert "epoch 2: success" in lines[-1] and "average return" in lines[-1]
    lines.clear()
    eval_main(EvalConfig(run_dir, epoch=1, episodes=16), print_fn=lines.append)
    assert "epoch 1: success" in lines[-1]
    # The epoch's logged evaluation is quoted beside the new one.
    logged = json.loads((run_dir / "metrics.jsonl").read_text().splitlines()[0])
    assert f"after this epoch: {logged['eval_success_rate']:.1%}" in lines[-1]


def test_restored_policy_is_the_checkpoints_actor_and_normaliser(run_dir):
    """Restoring only the actor and normaliser gives what the whole state holds."""
    import orbax.checkpoint as ocp

    trainer = Trainer(TINY)
    # A run is a program of one run: its state has a leading runs axis of 1.
    one_run = lambda tree: jax.tree.map(lambda x: np.asarray(x)[None], tree)  # noqa: E731
    like = jax.eval_shape(jax.vmap(trainer.init), one_run(jax.random.PRNGKey(0)),
                          one_run(TINY.hparams()))  # fmt: skip
    options = ocp.CheckpointManagerOptions(read_only=True)
    manager = ocp.CheckpointManager((run_dir / "checkpoints").absolute(), options=options)
    full = jax.tree.map(lambda x: x[0], manager.restore(1, args=ocp.args.StandardRestore(like)))
    manager.close()
    policy = restore_policy(find_run(run_dir), epoch=1)
    for got, want in [(policy.actor_params, full.sac.actor_params),
                      (policy.obs_stats, dataclasses.asdict(full.sac.normalizer))]:  # fmt: skip
        jax.tree.map(np.testing.assert_array_equal, got, jax.tree.map(np.asarray, want))
    assert float(policy.obs_stats["count"]) > 0


def test_export_writes_the_checkpoints_policy(run_dir, tmp_path):
    """The exported file acts as the checkpoint's JAX policy does, to 1e-5."""
    out = tmp_path / "policy.npz"
    assert export_main(ExportConfig(run_dir, out=out), print_fn=lambda *_: None) == 0
    numpy_policy = NumpyPolicy.load(out)
    restored = restore_policy(find_run(run_dir))
    assert numpy_policy.layout["provenance"]["epoch"] == 2
    obs = np.random.default_rng(0).normal(0, 0.5, (4096, 10)).astype(np.float32)
    act = jax.jit(lambda o: Trainer(TINY).sac.act(restored.sac_state(), o, None))
    np.testing.assert_allclose(numpy_policy(obs), np.asarray(act(obs)), atol=1e-5)


def test_export_without_out_writes_into_the_run_folder(run_dir, sweep_dir):
    """Not into the working folder: beside the checkpoints, named by run and epoch."""
    lines = []
    assert export_main(ExportConfig(run_dir, epoch=1), print_fn=lines.append) == 0
    assert lines[0].startswith(f"wrote {run_dir / 'policy-epoch1.npz'}: ")
    assert NumpyPolicy.load(run_dir / "policy-epoch1.npz").layout["provenance"]["epoch"] == 1
    assert export_main(ExportConfig(sweep_dir, run=1), print_fn=lambda *_: None) == 0
    assert NumpyPolicy.load(sweep_dir / "policy-run1-epoch1.npz").layout["threshold"] == 1.5


@pytest.mark.long  # one eval per damage; the fingerprint check itself is test_faults'
def test_a_damaged_checkpoint_is_never_used(run_dir, tmp_path):
    """The last epoch by default gives way to the newest intact one, saying so; a chosen
    damaged epoch is one error line. Nothing is computed from the damaged weights.

    The damage: epoch 2's orbax files replaced by epoch 1's, which orbax reads without
    complaint, as bytes zeroed inside a data file can be (only the checksums tell)."""
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    shutil.rmtree(copy / "checkpoints" / "2" / "default")
    shutil.copytree(copy / "checkpoints" / "1" / "default", copy / "checkpoints" / "2" / "default")
    done = run_cli("export", copy)
    assert done.returncode == 0, done.stderr
    assert "checkpoints/2" in done.stderr and "using an older epoch" in done.stderr
    assert NumpyPolicy.load(copy / "policy-epoch1.npz").layout["provenance"]["epoch"] == 1
    assert not (copy / "policy-epoch2.npz").exists()
    done = run_cli("eval", copy, "--episodes", "8")
    assert done.returncode == 0 and "epoch 1: success" in done.stdout
    for command in (("eval", copy, "--epoch", "2"), ("export", copy, "--epoch", "2")):
        done = run_cli(*command)
        (line,) = done.stderr.strip().splitlines()
        assert done.returncode == 2 and line.startswith("error: ") and "checkpoints/2" in line


def test_export_to_a_path_that_cannot_be_written_is_one_error_line(run_dir, tmp_path):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "policy.npz"
    done = run_cli("export", run_dir, "--out", out)
    (line,) = done.stderr.strip().splitlines()
    assert done.returncode == 2
    assert line.startswith(f"error: cannot write {out}: ") and line.endswith(
        "; choose another --out"
    )


def test_sweep_eval_every_run_into_a_csv_or_one_run(sweep_dir):
    lines = []
    assert eval_main(EvalConfig(sweep_dir, episodes=16), print_fn=lines.append) == 0
    with open(sweep_dir / "eval-epoch1.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [(row["run"], row["epoch"], row["episodes"]) for row in rows] == [
        ("0", "1", "16"), ("1", "1", "16")]  # fmt: skip
    success = [float(row["eval_success_rate"]) for row in rows]
    assert success[1] == 1.0 and success[0] < 1.0  # each run evaluated with its threshold
    lines.clear()
    eval_main(EvalConfig(sweep_dir, run=1, episodes=16), print_fn=lines.append)
    assert "run 1, epoch 1: success 100.0%" in lines[-1]


def test_sweep_export_takes_the_runs_slice(sweep_dir, tmp_path):
    policies = []
    for index in (0, 1):
        out = tmp_path / f"run{index}.npz"
        export_main(ExportConfig(sweep_dir, out=out, run=index), print_fn=lambda *_: None)
        policies.append(NumpyPolicy.load(out))
    assert [p.layout["threshold"] for p in policies] == [0.015, 1.5]
    assert not np.array_equal(policies[0].hidden[0][0], policies[1].hidden[0][0])


@pytest.mark.parametrize(
    "args, message",
    [
        (["eval", "{tmp}/missing"], "is not a directory"),
        (["eval", "{tmp}"], "neither a run directory"),
        (["eval", "{nockpt}"], "has no checkpoint"),
        (["export", "{nockpt}", "--out", "{tmp}/p.npz"], "has no checkpoint"),
        (["eval", "{run}", "--epoch", "7"], "--epoch 7: {run} has checkpoints of epochs 1, 2"),
        (["eval", "{run}", "--run", "0"], "--run applies to sweep directories"),
        (["export", "{sweep}"], "is a sweep of 2 runs: choose one with --run I"),
        (["eval", "{sweep}", "--run", "5"], "--run 5: the sweep has runs 0 to 1"),
        (["eval", "{run}", "--video", "{tmp}/v.avi"], "write a .gif or .mp4 file"),
        (["eval", "{run}", "--episodes", "0"], "--episodes must be >= 1"),
    ],
)
def test_bad_input_gives_one_error_line_and_exit_2(args, message, run_dir, sweep_dir, tmp_path):
    nockpt = tmp_path / "nockpt"  # a run trained with --no-checkpoint: settings, no state
    nockpt.mkdir()
    (nockpt / "config.json").write_text((run_dir / "config.json").read_text())
    names = {"tmp": tmp_path, "run": run_dir, "sweep": sweep_dir, "nockpt": nockpt}
    code, _, err = cli(*(arg.format(**names) for arg in args))
    assert code == 2
    line = one_error_line(err)
    assert message.format(**names) in line, line
    assert not (tmp_path / "p.npz").exists()


def _hidden_sizes_5(run):
    text = (run / "config.json").read_text()
    (run / "config.json").write_text(text.replace('"hidden_sizes": [', '"hidden_sizes": 5, "x": ['))


def _replace_metrics_with_other_columns(run):
    (run / "metrics.jsonl").unlink()
    (run / "metrics.csv").write_text("step,loss\n1,0.5\n")


@pytest.mark.parametrize(
    "command, damage, message",
    [
        ("export", lambda run: (run / "summary.json").write_text("garbage{"), "summary.json ("),
        ("export", lambda run: (run / "summary.json").write_text("[]"), "holds a JSON list"),
        ("eval", _hidden_sizes_5, "config.json is damaged: hidden_sizes is 5"),
        ("export", _hidden_sizes_5, "config.json is damaged: hidden_sizes is 5"),
        ("eval", _replace_metrics_with_other_columns, "rows lack epoch, eval_success_rate"),
        ("plot", _replace_metrics_with_other_columns, "rows lack epoch, eval_success_rate"),
        ("plot", lambda run: (run / "config.json").write_text("garbage{"), "config.json ("),
    ],
)  # fmt: skip
def test_a_damaged_run_file_is_one_error_line_and_changes_nothing(
    command, damage, message, run_dir, tmp_path
):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    damage(copy)
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    options = {"eval": ["--episodes", "8"], "plot": ["--out", tmp_path / "figure.png"]}
    code, _, err = cli(command, copy, *options.get(command, []))
    assert code == 2
    assert message in one_error_line(err)
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before
    assert not (tmp_path / "figure.png").exists()


def test_the_command_line_prints_nothing_but_the_error(run_dir):
    """In a fresh process, where orbax's own notices would reach stderr too."""
    done = run_cli("eval", run_dir, "--epoch", "7")
    assert done.returncode == 2
    line = one_error_line(done.stderr)
    assert line == f"error: --epoch 7: {run_dir} has checkpoints of epochs 1, 2"


@pytest.mark.long  # renders through EGL or OSMesa
def test_video_renders_the_episodes(run_dir, tmp_path):
    """A GIF through MuJoCo's renderer, on a machine without a display and MUJOCO_GL unset:
    train.py picks EGL itself (Mesa's software EGL on a CPU)."""
    pytest.importorskip("imageio")
    import imageio.v3 as iio

    out = tmp_path / "tiny.gif"
    headless = ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")
    done = run_cli("eval", run_dir, "--episodes", "16", "--video", out, "--video-episodes", "2",
                   "--video-size", "64", "48", unset=headless)  # fmt: skip
    if done.returncode == 2 and "cannot render" in done.stderr:
        pytest.skip(done.stderr.strip())
    assert done.returncode == 0, done.stderr
    assert f"2 episodes, {2 * (TINY.steps + 1)} frames" in done.stdout  # every step of both
    frames = iio.imread(out)  # (the GIF writer merges repeated frames)
    assert frames.shape[1:] == (48, 64, 3) and len(frames) > 1
    assert np.abs(np.diff(frames.astype(np.int16), axis=0)).max() > 0  # the arm moves
