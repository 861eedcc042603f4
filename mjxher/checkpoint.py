"""Orbax checkpoints of the whole training state, so a stopped run loses at most an epoch."""

from __future__ import annotations

from pathlib import Path

import orbax.checkpoint as ocp


class Checkpointer:
    """Keeps the latest `max_to_keep` epochs of the full state (networks, optimizers, buffer)."""

    def __init__(self, directory: Path, max_to_keep: int = 1, enabled: bool = True):
        self.enabled = enabled
        if enabled:
            self._manager = ocp.CheckpointManager(
                Path(directory).absolute(),
                options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True),
            )

    def save(self, epoch: int, state) -> None:
        if self.enabled:
            self._manager.save(epoch, args=ocp.args.StandardSave(state))

    def latest_step(self) -> int | None:
        return self._manager.latest_step() if self.enabled else None

    def restore_latest(self, like):
        """The newest saved state shaped like `like`, or None when there is none."""
        step = self.latest_step()
        if step is None:
            return None
        return self._manager.restore(step, args=ocp.args.StandardRestore(like))

    def close(self) -> None:
        if self.enabled:
            self._manager.wait_until_finished()
            self._manager.close()
