"""Per-epoch metrics to JSON lines, CSV and TensorBoard, flushed every epoch."""

from __future__ import annotations

import csv
import json
from pathlib import Path


class MetricsWriter:
    """Appends one row per epoch to `metrics.jsonl` and `metrics.csv`, and TensorBoard scalars."""

    def __init__(self, run_dir: Path, tensorboard: bool = True):
        self.run_dir = run_dir
        self._jsonl = open(run_dir / "metrics.jsonl", "a")  # noqa: SIM115
        self._csv_path = run_dir / "metrics.csv"
        self._csv_fields: list[str] | None = None
        if self._csv_path.exists():
            with open(self._csv_path) as f:
                self._csv_fields = next(csv.reader(f), None)
        self._tb = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(str(run_dir / "tensorboard"))

    def write(self, row: dict) -> None:
        self._jsonl.write(json.dumps(row) + "\n")
        self._jsonl.flush()
        new = self._csv_fields is None
        if new:
            self._csv_fields = list(row)
        with open(self._csv_path, "a", newline="") as f:
            writer = csv.DictWriter(f, self._csv_fields, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(row)
        if self._tb is not None:
            for name, value in row.items():
                if isinstance(value, int | float) and name != "epoch":
                    self._tb.add_scalar(name, value, row["epoch"])
            self._tb.flush()

    def close(self) -> None:
        self._jsonl.close()
        if self._tb is not None:
            self._tb.close()
