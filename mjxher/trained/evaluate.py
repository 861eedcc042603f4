"""`train.py eval`: deterministic episodes of a checkpointed policy, as training evaluates.

A run directory holds `config.json` and `checkpoints/<epoch>/`; a sweep directory
holds `sweep.json`, which lists its programs (each one's runs and checkpoint folder,
`checkpoints/program-<i>/`), and their `<epoch>/` checkpoints. Each state is stacked over
its program's runs (a run's over one; a run saved before runs were programs of one,
unstacked, is read as it was saved). Only the actor and the observation normaliser are read
from a checkpoint (the buffer and the optimizers are skipped), so a large sweep's
checkpoint restores in little memory.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from mjxher.core import normalizer
from mjxher.core.config import ConfigError, TrainConfig
from mjxher.host.grid import stored_programs
from mjxher.host.orbax_quiet import quiet_orbax
from mjxher.host.rundir import config_from_json, read_json
from mjxher.host.tables import write_table

if TYPE_CHECKING:
    from mjxher.core.sac import SACState

# The parts of a saved TrainState that a policy needs, as paths of dict keys.
ACTOR, NORMALIZER = ("sac", "actor_params"), ("sac", "normalizer")


class NotFinite(ConfigError):
    """A checkpointed policy whose weights or normaliser hold NaN or Inf (a sweep's run
    that diverged: the others went on, and their program's checkpoints hold it too)."""


@dataclasses.dataclass(frozen=True)
class Run:
    """One trained run: its settings, its folder and where its checkpoints are."""

    config: TrainConfig
    checkpoints: Path
    folder: Path  # the run's directory, or its sweep's
    label: str  # the run directory, or the sweep directory and the run's index
    position: int | None = None  # its index along the program's runs axis (sweeps)
    index: int | None = None  # its index in the sweep


def sweep_runs(sweep_dir: Path) -> list[Run]:
    """Every run of a sweep directory, with its program's checkpoints and its position,
    as sweep.json lists its programs."""
    source = sweep_dir / "sweep.json"
    saved = read_json(source, hint="")
    base = config_from_json(saved["base"], str(source))
    configs = [dataclasses.replace(base, **settings) for settings in saved["runs"]]
    runs = [None] * len(configs)
    for program in stored_programs(saved, str(source)):
        for position, index in enumerate(program["runs"]):
            runs[index] = Run(
                config=configs[index],
                checkpoints=sweep_dir / program["checkpoints"],
                folder=sweep_dir,
                label=f"{sweep_dir} run {index}",
                position=position,
                index=index,
            )
    return runs


def find_run(run_dir: Path, run: int | None = None) -> Run:
    """The run in `run_dir` (a run directory, or a sweep directory with `run`)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir} is not a directory")
    if (run_dir / "sweep.json").exists():
        runs = sweep_runs(run_dir)
        if run is None:
            raise ConfigError(f"{run_dir} is a sweep of {len(runs)} runs: choose one with --run I")
        if not 0 <= run < len(runs):
            raise ConfigError(f"--run {run}: the sweep has runs 0 to {len(runs) - 1}")
        return runs[run]
    if not (run_dir / "config.json").exists():
        raise ConfigError(f"{run_dir} is neither a run directory (config.json) nor a sweep "
                          "directory (sweep.json)")  # fmt: skip
    if run is not None:
        raise ConfigError(f"--run applies to sweep directories; {run_dir} is a single run")
    path = run_dir / "config.json"
    config = config_from_json(read_json(path, hint=""), str(path))
    return Run(
        config=config, checkpoints=run_dir / "checkpoints", folder=run_dir, label=str(run_dir)
    )


def saved_epochs(checkpoints: Path) -> list[int]:
    """The epochs that have a finished checkpoint in `checkpoints`, oldest first."""
    import orbax.checkpoint as ocp

    if not checkpoints.is_dir():
        return []
    with quiet_orbax(logging.ERROR):
        manager = ocp.CheckpointManager(
            checkpoints.absolute(), options=ocp.CheckpointManagerOptions(read_only=True)
        )
        try:
            return sorted(manager.all_steps())
        finally:
            manager.close()


def _at(tree, path):
    for key in path:
        tree = tree[key]
    return tree


@dataclasses.dataclass(frozen=True)
class RestoredPolicy:
    """A run's actor parameters and normaliser statistics at one checkpointed epoch."""

    run: Run
    epoch: int
    actor_params: dict
    obs_stats: dict  # count, mean, m2

    def sac_state(self) -> SACState:
        """A SACState with what `SAC.act` reads (the actor and normaliser), no optimizers."""
        from mjxher.core.sac import SACState

        stats = jax.tree.map(jnp.asarray, self.obs_stats)
        return SACState(
            actor_params=jax.tree.map(jnp.asarray, self.actor_params),
            critic_params=None, target_critic_params=None, log_alpha=None,
            actor_opt_state=None, critic_opt_state=None, alpha_opt_state=None,
            normalizer=normalizer.NormalizerState(stats["count"], stats["mean"], stats["m2"]),
        )  # fmt: skip

    def provenance(self) -> dict:
        """Which run and epoch, its settings, and where and from which commit it trained."""
        from mjxher.host.provenance import RUNNING_COMMIT

        saved = self.run.folder / ("summary.json" if self.run.index is None else "sweep.json")
        trained = read_json(saved, hint="") or {}
        return {
            "run": self.run.label, "epoch": self.epoch, "sweep_run": self.run.index,
            "trained": {key: trained.get(key) for key in ("commit", "date", "device", "jax")},
            "exported_at_commit": RUNNING_COMMIT,
            "config": json.loads(json.dumps(dataclasses.asdict(self.run.config), default=str)),
        }  # fmt: skip


def restore_policy(run: Run, epoch: int | None = None) -> RestoredPolicy:
    """The actor and normaliser of `run` at `epoch` (default: the last checkpointed)."""
    epochs = saved_epochs(run.checkpoints)
    if not epochs:
        raise ConfigError(f"{run.label} has no checkpoint (nothing under {run.checkpoints}); "
                          "train it with checkpoints on")  # fmt: skip
    if epoch is not None and epoch not in epochs:
        raise ConfigError(f"--epoch {epoch}: {run.label} has checkpoints of epochs "
                          f"{', '.join(map(str, epochs))}")  # fmt: skip
    if epoch is not None:
        others = ", ".join(str(e) for e in epochs if e != epoch)
        advice = f"choose another --epoch ({others})" if others else "train the run again"
        with _advised(advice), quiet_orbax(logging.ERROR):
            return _restore(run, epoch)
    # The last epoch by default: a damaged one gives way to the newest intact one, as a
    # resume does, and says so.
    for newer in reversed(epochs[1:]):
        try:
            with quiet_orbax(logging.ERROR):
                return _restore(run, newer)
        except ConfigError as error:
            print(f"note: {error}; using an older epoch", file=sys.stderr)
    advice = "nor can a newer epoch be used: train the run again" if epochs[1:] else (
        "train the run again")  # fmt: skip
    with _advised(advice), quiet_orbax(logging.ERROR):
        return _restore(run, epochs[0])


@contextlib.contextmanager
def _advised(advice: str):
    """A refusal of a checkpoint, told with what to do instead."""
    try:
        yield
    except ConfigError as error:
        raise type(error)(f"{error}; {advice}") from None


def _restore(run: Run, epoch: int) -> RestoredPolicy:
    """Only the actor and the normaliser: the buffer and optimizers stay on disk."""
    import orbax.checkpoint as ocp

    from mjxher.host.checkpoint import check_part
    from mjxher.host.rundir import RunError

    manager = ocp.CheckpointManager(
        run.checkpoints.absolute(),
        item_handlers=ocp.PyTreeCheckpointHandler(),
        options=ocp.CheckpointManagerOptions(read_only=True),
    )
    try:
        metadata = manager.item_metadata(epoch)
        wanted = {"sac": {name: metadata["sac"][name] for name in ("actor_params", "normalizer")}}
        device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
        like = jax.tree.map(lambda m: jax.ShapeDtypeStruct(m.shape, m.dtype, sharding=device),
                            wanted)  # fmt: skip
        restore_args = jax.tree.map(lambda _: ocp.ArrayRestoreArgs(sharding=device), wanted)
        restored = manager.restore(epoch, args=ocp.args.PyTreeRestore(
            item=like, restore_args=restore_args, partial_restore=True))  # fmt: skip
    except Exception as error:  # orbax and TensorStore raise plain exceptions
        cause = str(error).splitlines()[0][:200] if str(error) else type(error).__name__
        raise ConfigError(f"{run.checkpoints / str(epoch)} cannot be read: {cause}") from None
    finally:
        manager.close()
    try:  # orbax reads some damaged files without complaint: the saved checksums decide
        check_part(run.checkpoints / str(epoch), restored)
    except RunError as error:
        raise ConfigError(str(error)) from None
    actor, stats = _at(restored, ACTOR), _at(restored, NORMALIZER)
    # A state stacked over its runs (a sweep program's, or a run's: a program of one),
    # or a single run's saved before runs were programs of one (a scalar count).
    position = run.position if run.position is not None else 0
    if np.ndim(stats["count"]) == 1:
        actor, stats = jax.tree.map(lambda x: x[position], (actor, stats))
    to_numpy = lambda tree: jax.tree.map(np.asarray, tree)  # noqa: E731
    actor, stats = to_numpy(actor), to_numpy(stats)
    if not all(np.isfinite(leaf).all() for leaf in jax.tree.leaves((actor, stats))):
        which = "" if run.index is None else f" (run {run.index})"
        raise NotFinite(f"{run.checkpoints / str(epoch)}{which} holds a policy whose weights "
                        "are not finite (NaN or Inf)")  # fmt: skip
    return RestoredPolicy(run, epoch, actor, stats)


class Evaluator:
    """Training's evaluation (`Trainer.evaluate`) compiled once for runs that share their
    static settings; the threshold and reward type come in with each run's HParams."""

    def __init__(self, episodes: int = 500, seed: int = 0):
        self.episodes, self.seed = episodes, seed
        self._compiled: dict[str, object] = {}  # by program_key

    def __call__(self, policy: RestoredPolicy) -> dict:
        """Success rate, mean return and final distance of deterministic episodes
        (actions tanh(mu)) from resets drawn with the seed."""
        from mjxher.core.trainer import Trainer
        from mjxher.host.programs import program_key

        config = dataclasses.replace(policy.run.config, eval_episodes=self.episodes)
        key = program_key(config)
        if key not in self._compiled:
            self._compiled[key] = jax.jit(Trainer(config).evaluate)
        metrics = self._compiled[key](
            policy.sac_state(), jax.random.PRNGKey(self.seed), config.hparams()
        )
        return {name.removeprefix("eval_"): float(value) for name, value in metrics.items()}


def evaluate(policy: RestoredPolicy, episodes: int = 500, seed: int = 0) -> dict:
    """`episodes` deterministic episodes of `policy`, as training evaluates an epoch."""
    return Evaluator(episodes, seed)(policy)


def trained_success(run: Run, epoch: int) -> float | None:
    """The success rate that training's own evaluation measured after `epoch`, if logged."""
    from mjxher.host.tables import check_columns, read_history, read_table

    if run.index is None:
        path = f"{run.folder}'s metrics.jsonl or metrics.csv"
        rows = read_history(run.folder)
    else:
        path = run.folder / "results.csv"
        rows = read_table(path)
    columns = ("epoch", "eval_success_rate", *(() if run.index is None else ("run",)))
    rows = [
        row
        for row in check_columns(rows, columns, path)
        if run.index is None or int(row["run"]) == run.index
    ]
    match = [row for row in rows if int(row["epoch"]) == epoch]
    return float(match[-1]["eval_success_rate"]) if match else None


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """Deterministic episodes of a checkpointed policy: success rate and average return."""

    run_dir: Annotated[Path, tyro.conf.Positional, tyro.conf.arg(metavar="RUN_DIR")]
    """A run directory (config.json, checkpoints/) or a sweep directory (sweep.json)."""
    epoch: int | None = None
    """The checkpointed epoch to evaluate (default: the last)."""
    run: int | None = None
    """In a sweep directory: the run to evaluate (default: every run, into a CSV)."""
    episodes: int = 500
    """Deterministic evaluation episodes, run in parallel."""
    seed: int = 0
    """Seed of the evaluation's resets."""
    csv: Path | None = None
    """Where a whole sweep's results go (default: RUN_DIR/eval-epoch<E>.csv)."""
    video: Path | None = None
    """Also render episodes into this .gif or .mp4 (MuJoCo's renderer; set MUJOCO_GL=egl,
    or osmesa, on a machine without a display)."""
    video_episodes: int = 3
    """Episodes in the video."""
    video_size: tuple[int, int] = (320, 320)
    """Video frame width and height in pixels."""


def _line(label: str, epoch: int, result: dict, trained: float | None) -> str:
    line = (f"{label}, epoch {epoch}: success {result['success_rate']:.1%}, average return "
            f"{result['return']:.2f}, final distance {result['final_distance']:.4f}")  # fmt: skip
    if trained is not None:
        line += f" (training's evaluation after this epoch: {trained:.1%})"
    return line


def main(config: EvalConfig, print_fn=print) -> int:
    if config.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {config.episodes}")
    if config.video is not None:
        from mjxher.trained.video import check_video

        check_video(config.video, config.video_episodes, config.video_size)
    run_dir = Path(config.run_dir)
    if config.run is None and (run_dir / "sweep.json").exists():
        if config.video is not None:
            raise ConfigError("--video renders one run: choose it with --run I")
        return _evaluate_sweep(config, print_fn)
    run = find_run(run_dir, config.run)
    policy = restore_policy(run, config.epoch)
    trained = trained_success(run, policy.epoch)  # a damaged table: refused before compiling
    result = evaluate(policy, config.episodes, config.seed)
    print_fn(f"{config.episodes} episodes")
    print_fn(_line(run.label, policy.epoch, result, trained))
    if config.video is not None:
        from mjxher.trained.video import render_episodes, write_video

        frames, fps = render_episodes(policy, config.video_episodes, config.seed,
                                      config.video_size)  # fmt: skip
        write_video(config.video, frames, fps)
        print_fn(f"wrote {config.video}: {config.video_episodes} episodes, {len(frames)} frames")
    return 0


def _evaluate_sweep(config: EvalConfig, print_fn) -> int:
    runs = sweep_runs(Path(config.run_dir))
    policies = []
    for run in runs:  # every error first
        try:
            policies.append(restore_policy(run, config.epoch))
        except NotFinite as error:  # a run that diverged: the sweep's others are evaluated
            print(f"note: {error}; left out", file=sys.stderr)
    if not policies:
        raise ConfigError(f"no run of {config.run_dir} has a policy with finite weights")
    logged = [trained_success(policy.run, policy.epoch) for policy in policies]
    rows, evaluator = [], Evaluator(config.episodes, config.seed)
    for policy, trained in zip(policies, logged, strict=True):
        result = evaluator(policy)
        print_fn(_line(policy.run.label, policy.epoch, result, trained))
        rows.append({"run": policy.run.index, "epoch": policy.epoch,
                     "episodes": config.episodes, "seed": config.seed,
                     **{f"eval_{name}": value for name, value in result.items()},
                     "trained_eval_success_rate": trained})  # fmt: skip
    epochs = sorted({row["epoch"] for row in rows})
    path = config.csv or Path(config.run_dir) / f"eval-epoch{'-'.join(map(str, epochs))}.csv"
    write_table(path, rows)
    print_fn(f"wrote {path}")
    return 0
