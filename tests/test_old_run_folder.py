"""A run folder written before a run became a program of one run (its checkpoint holds the
state without the leading runs axis; tests/reference/run_unbatched/): it resumes,
migrated (the epochs it trains are saved with the axis), and eval and export read it."""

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
from mjxher.host.options import RunOptions
from mjxher.host.run import train
from mjxher.host.rundir import read_history
from mjxher.trained.evaluate import find_run, restore_policy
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
