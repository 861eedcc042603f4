"""Per-epoch metrics to JSON lines, CSV and TensorBoard, flushed every epoch."""

from __future__ import annotations

import csv
import io
import json
import os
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


def rewrite_metrics(run_dir: Path, rows: list[dict]) -> None:
    """Replace `metrics.jsonl` and `metrics.csv` with `rows`, each file whole or not at all
    (a resume drops the rows of epochs that no checkpoint holds)."""
    jsonl = "".join(json.dumps(row) + "\n" for row in rows)
    table = io.StringIO(newline="")
    if rows:
        writer = csv.DictWriter(table, list(rows[0]), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    for name, text in (("metrics.jsonl", jsonl), ("metrics.csv", table.getvalue())):
        path = run_dir / name
        if not text:
            path.unlink(missing_ok=True)
            continue
        temporary = path.with_name(f".{name}.tmp")
        with open(temporary, "w", newline="") as f:
            f.write(text)
        os.replace(temporary, path)
