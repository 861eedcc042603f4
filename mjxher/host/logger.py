"""Per-epoch metrics to JSON lines, CSV and TensorBoard, flushed every epoch."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from mjxher.host.rundir import write_text
from mjxher.host.tables import write_table


class MetricsWriter:
    """A run's rows, one per epoch: appended to `metrics.jsonl`, `metrics.csv` written
    whole (`tables.write_table`), and TensorBoard scalars.

    `rows` are the rows it starts from (a resume's, without those of epochs no checkpoint
    holds): both files are written whole with them first, each file whole or not at all."""

    def __init__(self, run_dir: Path, tensorboard: bool = True, rows: Sequence[dict] = ()):
        self.run_dir = run_dir
        self.rows = list(rows)
        write_text(run_dir / "metrics.jsonl", "".join(json.dumps(row) + "\n" for row in rows))
        write_table(run_dir / "metrics.csv", self.rows)
        self._jsonl = open(run_dir / "metrics.jsonl", "a")  # noqa: SIM115
        self._tb = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(str(run_dir / "tensorboard"))

    def write(self, row: dict) -> None:
        self._jsonl.write(json.dumps(row) + "\n")
        self._jsonl.flush()
        self.rows.append(row)
        write_table(self.run_dir / "metrics.csv", self.rows)
        if self._tb is not None:
            for name, value in row.items():
                if isinstance(value, int | float) and name != "epoch":
                    self._tb.add_scalar(name, value, row["epoch"])
            self._tb.flush()

    def close(self) -> None:
        self._jsonl.close()
        if self._tb is not None:
            self._tb.close()
