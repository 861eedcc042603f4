"""A run folder written before a run became a program of one run (its checkpoint holds the
state without the leading runs axis; tests/reference/run_unbatched/): it resumes,
migrated (the epochs it trains are saved with the axis), and eval and export read it.

A sweep folder written before sweep.json listed its programs (today's, with that list
taken out): eval and export find each run's checkpoints and position as before."""

import dataclasses
import json
import shutil
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest
from protocols import TINY

from mjxher import Trainer
from mjxher.core.config import ConfigError
from mjxher.host.grid import SweepConfig, stored_programs
from mjxher.host.options import RunOptions
from mjxher.host.run import train
from mjxher.host.sweep import run_sweep
from mjxher.host.tables import read_history
from mjxher.trained.evaluate import EvalConfig, find_run, restore_policy
from mjxher.trained.evaluate import main as eval_main
from mjxher.trained.export import ExportConfig
from mjxher.trained.export import main as export_main
from mjxher.trained.policy import NumpyPolicy

OLD = Path(__file__).parent / "reference" / "run_unbatched"
CONFIG = dataclasses.replace(TINY, epochs=2)
TIMES = ("epoch_seconds", "env_steps_per_s", "updates_per_s")


def quiet(*_):
    pass


def saved_count_shape(checkpoints: Path, epoch: int) -> tuple:
    manager = ocp.CheckpointManager(
        checkpoints.absolute(),
        item_handlers=ocp.StandardCheckpointHandler(),
        options=ocp.CheckpointManagerOptions(read_only=True),
    )
    try:
        return tuple(manager.item_metadata(epoch)["sac"]["normalizer"]["count"].shape)
    finally:
        manager.close()


@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    """The old folder resumed to epoch 2, and the same run trained straight (new layout)."""
    out = tmp_path_factory.mktemp("runs")
    shutil.copytree(OLD, out / "old")
    lines = []
    summary = train(CONFIG, RunOptions(out_dir=out, run_name="old"), print_fn=lines.append,
                    tensorboard=False)  # fmt: skip
    train(CONFIG, RunOptions(out_dir=out, run_name="straight"), print_fn=quiet,
          tensorboard=False)  # fmt: skip
    return out, lines, summary


def test_the_reference_folder_is_of_the_old_layout():
    assert saved_count_shape(OLD / "checkpoints", 1) == ()


def test_an_old_run_folder_resumes_and_is_migrated(resumed):
    out, lines, summary = resumed
    assert f"resumed {out / 'old'} at epoch 1" in lines
    assert summary["status"] == "finished" and summary["epochs_done"] == 2
    old_rows = [json.loads(line) for line in (OLD / "metrics.jsonl").read_text().splitlines()]
    rows = read_history(out / "old")
    assert rows[:1] == old_rows  # the old epoch's row, kept as it was
    # The new epoch is the straight run's, up to the rounding of a vmap of one.
    straight = read_history(out / "straight")
    for name, value in rows[1].items():
        if name not in TIMES:
            np.testing.assert_allclose(value, straight[1][name], rtol=2e-4, atol=2e-5,
                                       err_msg=name)  # fmt: skip
    assert saved_count_shape(out / "old" / "checkpoints", 1) == ()  # kept as it was saved
    assert saved_count_shape(out / "old" / "checkpoints", 2) == (1,)  # saved with the axis


def test_eval_and_export_read_an_old_checkpoint_and_a_migrated_one(resumed, tmp_path):
    out, _, _ = resumed
    run = find_run(out / "old")
    trainer = Trainer(TINY)
    like = jax.eval_shape(trainer.init, jax.random.PRNGKey(0), TINY.hparams())
    options = ocp.CheckpointManagerOptions(read_only=True)
    manager = ocp.CheckpointManager((OLD / "checkpoints").absolute(), options=options)
    full = manager.restore(1, args=ocp.args.StandardRestore(like))
    manager.close()
    old = restore_policy(run, epoch=1)
    for got, want in [(old.actor_params, full.sac.actor_params),
                      (old.obs_stats, dataclasses.asdict(full.sac.normalizer))]:  # fmt: skip
        jax.tree.map(np.testing.assert_array_equal, got, jax.tree.map(np.asarray, want))
    new = restore_policy(run)  # epoch 2, saved with the runs axis: run 0 of it
    assert new.epoch == 2 and np.ndim(new.obs_stats["count"]) == 0
    assert float(new.obs_stats["count"]) == 2 * float(old.obs_stats["count"])
    path = tmp_path / "policy.npz"
    assert export_main(ExportConfig(OLD, out=path, epoch=1), print_fn=quiet) == 0
    np.testing.assert_array_equal(NumpyPolicy.load(path).obs_mean, old.obs_stats["mean"])


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    """Four runs in two programs whose runs interleave: normalize_observations compiles
    in (program 0: runs 0 and 2, program 1: runs 1 and 3), the threshold is traced."""
    out = tmp_path_factory.mktemp("sweeps")
    grid = ("threshold=0.015,1.5", "normalize_observations=true,false")
    run_sweep(SweepConfig(base=TINY, options=RunOptions(out_dir=out), grid=grid, name="sw"),
              quiet)  # fmt: skip
    return out / "sw"


def without_programs(sweep_dir: Path, to: Path) -> Path:
    """A copy of the sweep folder as mjxher wrote it before sweep.json listed its programs."""
    shutil.copytree(sweep_dir, to, ignore=shutil.ignore_patterns(".lock"))
    saved = json.loads((to / "sweep.json").read_text())
    del saved["programs"]
    (to / "sweep.json").write_text(json.dumps(saved, indent=2) + "\n")
    return to


def test_sweep_json_lists_each_programs_runs_and_checkpoints(sweep_dir):
    saved = json.loads((sweep_dir / "sweep.json").read_text())
    assert [(p["runs"], p["checkpoints"]) for p in saved["programs"]] == [
        ([0, 2], "checkpoints/program-0"), ([1, 3], "checkpoints/program-1")]  # fmt: skip
    timings = json.loads((sweep_dir / "timings.json").read_text())
    assert [p["label"] for p in saved["programs"]] == [t["program"] for t in timings]


def test_an_old_sweep_folder_is_read_as_its_programs(sweep_dir, tmp_path):
    """Its programs are derived once (`stored_programs`), as they were written then; each
    run's policy is the one read through today's list."""
    old = without_programs(sweep_dir, tmp_path / "old")
    saved = json.loads((sweep_dir / "sweep.json").read_text())
    assert stored_programs(json.loads((old / "sweep.json").read_text())) == saved["programs"]
    for index in range(4):
        run, old_run = find_run(sweep_dir, index), find_run(old, index)
        assert (old_run.checkpoints.relative_to(old), old_run.position) == (
            run.checkpoints.relative_to(sweep_dir), run.position)  # fmt: skip
        new_policy, old_policy = restore_policy(run), restore_policy(old_run)
        jax.tree.map(np.testing.assert_array_equal, old_policy.actor_params,
                     new_policy.actor_params)  # fmt: skip
    lines = []
    assert eval_main(EvalConfig(old, episodes=8), print_fn=lines.append) == 0
    assert lines[-1] == f"wrote {old / 'eval-epoch1.csv'}"
    path = tmp_path / "policy.npz"
    assert export_main(ExportConfig(old, out=path, run=3), print_fn=quiet) == 0
    assert NumpyPolicy.load(path).layout["threshold"] == 1.5


def test_a_sweep_json_with_a_malformed_programs_list_is_refused(sweep_dir, tmp_path):
    copy = without_programs(sweep_dir, tmp_path / "copy")
    saved = json.loads((copy / "sweep.json").read_text())
    saved["programs"] = [{"runs": [0, 2], "checkpoints": "checkpoints/program-0"}]  # 1, 3 lost
    (copy / "sweep.json").write_text(json.dumps(saved))
    with pytest.raises(ConfigError, match="sweep.json is not mjxher's sweep.json: it has a "
                                          "malformed programs list"):  # fmt: skip
        find_run(copy, 1)
