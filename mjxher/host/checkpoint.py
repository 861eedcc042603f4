"""Orbax checkpoints of the whole training state, checked when they are read back.

Layout: `<directory>/<epoch>/` is orbax's save of the state (its `default/` item is a
`StandardSave`, which readers such as `train.py eval` restore with orbax directly),
and `<epoch>/fingerprint.json` holds two checksums of every leaf, with the leaf's name,
and the settings of the runs the state holds, written once orbax has committed the
epoch. Every state has a leading axis of the runs it holds (a single run's: one); a
run's checkpoint saved before runs were programs of one, without it, is given it on
restore. Orbax reads some damaged files without complaint (zeroed bytes inside a data
file restore as wrong numbers), so a restore recomputes the checksums and refuses a
state that differs from the one saved, or that has no fingerprint to check it against.
The newest epochs are kept (`max_to_keep`), so a damaged newest one falls back to the one
before.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from mjxher.core.config import ConfigError
from mjxher.host.orbax_quiet import quiet_after_failure, quiet_orbax
from mjxher.host.rundir import RunError, config_to_json, settings_differences, write_json

FINGERPRINT = "fingerprint.json"


def _words(leaf) -> jax.Array:
    """A leaf's bits as uint32 words."""
    if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
        leaf = jax.random.key_data(leaf)
    if leaf.dtype == jnp.bool_:
        return leaf.astype(jnp.uint32)
    size = leaf.dtype.itemsize
    if size >= 4:
        return jax.lax.bitcast_convert_type(leaf, jnp.uint32)
    narrow = jnp.uint8 if size == 1 else jnp.uint16
    return jax.lax.bitcast_convert_type(leaf, narrow).astype(jnp.uint32)


@jax.jit
def _checksums(leaves):
    sums = []
    for leaf in leaves:
        words = _words(leaf).ravel()
        weights = jnp.arange(1, words.size + 1, dtype=jnp.uint32) * jnp.uint32(2654435761)
        weighted = (words * weights).sum(dtype=jnp.uint32)
        sums.append(jnp.stack([words.sum(dtype=jnp.uint32), weighted]))
    return jnp.stack(sums) if sums else jnp.zeros((0, 2), jnp.uint32)


def fingerprint(state) -> list[list[int]]:
    """Two checksums (plain and position-weighted sums of the bits, mod 2**32) per leaf."""
    sums = _checksums(jax.tree.leaves(state))
    if not sums.is_fully_addressable:  # replicated over hosts: every host holds it all
        sums = sums.addressable_data(0)
    return np.asarray(sums).tolist()


def leaf_names(tree) -> list[str]:
    """Each leaf's path of field and key names, `sac/actor_params/params/Dense_0/kernel`:
    the same for the state and for orbax's partial restore of part of it (nested dicts)."""

    def name(entry) -> str:
        for field in ("name", "key", "idx"):
            if hasattr(entry, field):
                return str(getattr(entry, field))
        return str(entry)

    paths = jax.tree_util.tree_flatten_with_path(tree)[0]
    return ["/".join(name(entry) for entry in path) for path, _ in paths]


def saved_fingerprint(path: Path) -> dict | None:
    """The fingerprint.json of the checkpoint at `path` (an epoch's folder): checksums,
    leaf names and settings; None where there is none (a save stopped before writing it,
    or the file deleted); a `RunError` when it cannot be read."""
    file = path / FINGERPRINT
    try:
        saved = json.loads(file.read_text())
        if not isinstance(saved, dict) or "checksums" not in saved:
            raise ValueError("no checksums")
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as error:
        raise RunError(f"{file} cannot be read: {short_cause(error)}") from None
    return saved


def checked_fingerprint(path: Path) -> dict:
    """The fingerprint of the checkpoint at `path`; a `RunError` where there is none: what
    orbax reads back (zeroed bytes too) could not be told from what was saved."""
    saved = saved_fingerprint(path)
    if saved is None:
        raise RunError(f"{path} has no {FINGERPRINT} to check what it holds against "
                       "(a save cut short, or the file deleted)")  # fmt: skip
    return saved


def check_part(path: Path, part) -> None:
    """Refuse (`RunError`) a part of a saved state, restored on its own (`part`: nested
    dicts of some of its leaves), whose checksums differ from the ones saved at `path`,
    a checkpoint's epoch folder, or that has no fingerprint. A fingerprint without leaf
    names (the first fault-safe version's) cannot check a part: it is not checked."""
    saved = checked_fingerprint(path)
    if "leaves" not in saved:
        return
    by_name = dict(zip(saved["leaves"], saved["checksums"], strict=True))
    names = leaf_names(part)
    if any(name not in by_name for name in names) or fingerprint(part) != [
        by_name[name] for name in names
    ]:
        raise RunError(f"{path} differs from what was saved (its checksums do not match)")


def short_cause(error: BaseException) -> str:
    """The cause of an orbax or file-system error in a few words: the OS's message where
    there is one, else the error's first line without TensorStore's spec dump."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    text = str(error)
    code = re.search(r"os_error_code='?(\d+)", text)
    if code:
        return os.strerror(int(code.group(1)))
    text = text.splitlines()[0] if text else type(error).__name__
    for cut in (" [tensorstore_spec", ". See full TensorStore details", " [source locations"):
        text = text.split(cut)[0]
    text = re.sub(r'Error opening "\w+" driver: ', "", text)  # TensorStore's nested layers
    return text[:240]


# A leaf that every state holds once per run, a scalar: where it was saved without an axis,
# the checkpoint holds one run's state without the runs axis.
ONE_PER_RUN = ("sac", "normalizer", "count")


def _saved_without_runs_axis(metadata, like) -> bool:
    """Whether a checkpoint (its orbax metadata) holds one run's state without the leading
    runs axis that `like`, a state of one run, has."""
    if any(tuple(leaf.shape[:1]) != (1,) for leaf in jax.tree.leaves(like)):
        return False  # a state of several runs: always saved with its axis
    try:
        count = metadata
        for key in ONE_PER_RUN:
            count = count[key]
    except (KeyError, TypeError):
        return False
    return len(count.shape) == 0


def _without_runs_axis(like):
    """`like` without its runs axis of one, on the one device that holds it."""

    def drop(leaf):
        (device,) = leaf.sharding.device_set
        return jax.ShapeDtypeStruct(leaf.shape[1:], leaf.dtype,
                                    sharding=jax.sharding.SingleDeviceSharding(device))  # fmt: skip

    return jax.tree.map(drop, like)


@dataclasses.dataclass
class Restored:
    """What `restore_newest` found: the epoch restored and its state (None when none
    restored), and the newer epochs passed over, each with why."""

    step: int | None
    state: object
    skipped: list[tuple[int, str]]


class Checkpointer:
    """The checkpoints under `directory`, one per epoch; the newest `max_to_keep` are kept.

    Reading (`all_steps`, `restore`, `restore_newest`) never changes the directory, so
    it is safe beside a run that is training. `save` (only where `enabled`) is for the
    process that holds the run directory's lock."""

    def __init__(self, directory: Path, max_to_keep: int = 2, enabled: bool = True,
                 configs: list | None = None):  # fmt: skip
        """`configs`: the TrainConfig of each run in the state; each checkpoint records
        their settings, and a restore refuses one trained with other settings."""
        self.directory = Path(directory).absolute()
        self.max_to_keep = max_to_keep
        self.enabled = enabled
        self.configs = configs
        self._writer = None
        self._pending: tuple[int, dict] | None = None

    # Reading.

    def all_steps(self) -> list[int]:
        """The committed epochs, oldest first (a save cut short is not one)."""
        if not self.directory.is_dir():
            return []
        with quiet_orbax():
            manager = ocp.CheckpointManager(
                self.directory, options=ocp.CheckpointManagerOptions(read_only=True)
            )
            try:
                return sorted(manager.all_steps())
            finally:
                manager.close()

    def latest_step(self) -> int | None:
        steps = self.all_steps()
        return steps[-1] if steps else None

    def restore(self, step: int, like):
        """The state saved at `step`, shaped (and sharded) like `like`. A `RunError` says
        why when it cannot be read or differs from what was saved.

        A single run's checkpoint saved before runs were programs of one holds its state
        without the leading runs axis: it is read as saved and given the axis (migrated;
        later saves hold the axis)."""
        path = self.directory / str(step)
        try:
            with quiet_orbax():
                manager = ocp.CheckpointManager(
                    self.directory,
                    item_handlers=ocp.StandardCheckpointHandler(),
                    options=ocp.CheckpointManagerOptions(read_only=True),
                )
                try:
                    without_axis = _saved_without_runs_axis(manager.item_metadata(step), like)
                    target = _without_runs_axis(like) if without_axis else like
                    state = manager.restore(step, args=ocp.args.StandardRestore(target))
                finally:
                    manager.close()
        except Exception as error:  # orbax and TensorStore raise plain exceptions
            quiet_after_failure()
            raise RunError(f"{path} cannot be read: {short_cause(error)}") from None
        if fingerprint(state) != checked_fingerprint(path)["checksums"]:
            raise RunError(f"{path} differs from what was saved (its checksums do not match)")
        if without_axis:
            state = jax.tree.map(lambda x, want: jax.device_put(x[None], want.sharding), state,
                                 like)  # fmt: skip
        return state

    def restore_newest(self, like, at_most: int | None = None) -> Restored | None:
        """The newest epoch (at most `at_most`) that restores whole, with the newer ones
        passed over and why; None when there is no checkpoint at all."""
        skipped = []
        for step in reversed(self.all_steps()):
            if at_most is not None and step > at_most:
                # a kill between the checkpoint and its rows, or the rows since removed
                skipped.append((step, f"the metrics files hold epochs up to {at_most} only"))
                continue
            try:
                state = self.restore(step, like)
            except RunError as error:
                skipped.append((step, str(error)))
                continue
            self._refuse_other_settings(step)
            return Restored(step, state, skipped)
        return Restored(None, None, skipped) if skipped else None

    def _refuse_other_settings(self, step: int) -> None:
        """A `ConfigError` when epoch `step` was trained with other settings than
        `configs` (whatever config.json says: the checkpoint is what training resumes)."""
        saved = (saved_fingerprint(self.directory / str(step)) or {}).get("settings")
        if self.configs is None or saved is None:
            return  # saved before checkpoints carried their settings
        differences = []
        for index, (stored, config) in enumerate(zip(saved, self.configs, strict=False)):
            where = f"run {index}: " if len(self.configs) > 1 else ""
            differences += [where + d for d in settings_differences(stored, config)]
        if len(saved) != len(self.configs):
            differences.append(f"{len(saved)} runs, now {len(self.configs)}")
        if differences:
            raise ConfigError(
                f"the checkpoint of epoch {step} in {self.directory} was trained with other "
                f"settings: {'; '.join(differences)}. Resume it with its own settings, or "
                "start another run"
            )

    def restore_latest(self, like):
        """The newest state that restores whole, or None when there is none."""
        restored = self.restore_newest(like)
        return None if restored is None else restored.state

    # Writing.

    def set_aside(self, step: int) -> Path:
        """Move epoch `step` out of the way (a later save of that epoch would otherwise be
        skipped) into `<directory>-set-aside/`, where it stays for inspection."""
        target_dir = self.directory.with_name(self.directory.name + "-set-aside")
        target_dir.mkdir(exist_ok=True)
        target = target_dir / str(step)
        if target.exists():
            shutil.rmtree(target)
        shutil.move(self.directory / str(step), target)
        return target

    def _manager(self):
        if self._writer is None:
            with quiet_orbax():
                self._writer = ocp.CheckpointManager(
                    self.directory,
                    options=ocp.CheckpointManagerOptions(
                        max_to_keep=self.max_to_keep, create=True, cleanup_tmp_directories=True
                    ),
                )
        return self._writer

    def save(self, step: int, state, wait: bool = True) -> None:
        """Save `state` as epoch `step`; with `wait=False` the files are written in the
        background until `wait()`, which then says whether they were. A `RunError`
        names the path and the cause of a failed save; older epochs stay intact."""
        if not self.enabled:
            return
        self.wait()
        checksums = {"checksums": fingerprint(state), "leaves": leaf_names(state)}
        if self.configs is not None:
            checksums["settings"] = [config_to_json(config) for config in self.configs]
        try:
            with quiet_orbax():
                self._manager().save(step, args=ocp.args.StandardSave(state))
        except Exception as error:
            raise self._failed(step, error) from None
        self._pending = (step, checksums)
        if wait:
            self.wait()

    def wait(self) -> int | None:
        """Finish the save in progress, if any; the epoch it saved."""
        if self._pending is None:
            return None
        step, checksums = self._pending
        self._pending = None
        try:
            with quiet_orbax():
                self._manager().wait_until_finished()
                saved = self._manager().latest_step() == step
        except Exception as error:
            raise self._failed(step, error) from None
        if not saved:
            raise self._failed(step, RuntimeError("orbax did not write it"))
        try:
            write_json(self.directory / str(step) / FINGERPRINT, checksums)
        except OSError as error:
            raise self._failed(step, error) from None
        return step

    def _failed(self, step: int, error: BaseException) -> RunError:
        quiet_after_failure()
        try:
            older = [s for s in self.all_steps() if s != step]
        except Exception:  # the directory itself may be what failed
            older = []
        kept = f"the checkpoint of epoch {older[-1]} is intact" if older else "no older checkpoint"
        return RunError(
            f"could not save the checkpoint of epoch {step} to {self.directory / str(step)}: "
            f"{short_cause(error)} ({kept})"
        )

    def close(self) -> None:
        """Finish any save in progress, then let go of the directory."""
        try:
            self.wait()
        finally:
            if self._writer is not None:
                writer, self._writer = self._writer, None
                with quiet_orbax(), contextlib.suppress(Exception):  # a failed save said why
                    writer.close()
