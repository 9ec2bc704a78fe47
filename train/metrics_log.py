"""Training logs: ``metrics.csv`` (one row per epoch), ``steps.csv`` (every ``log_every`` optimiser steps:
the loss and both its terms, ``Lv`` and ``LD``, with ``k LD`` beside them) and TensorBoard scalars of both.

Only rank 0 writes; other ranks get a :class:`MetricsLog` with ``out_dir=None`` that does nothing.
On resume the CSV is appended to (its header is written once).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Final, Optional

CSV_NAME: Final = "metrics.csv"
STEPS_CSV_NAME: Final = "steps.csv"
TB_DIR: Final = "tb"
CSV_FIELDS: Final = (
    "stage", "epoch", "global_step", "windows_seen", "lr", "train_loss", "train_lv", "train_ld", "val_loss", "val_lv",
    "val_ld", "train_windows", "val_windows", "train_s", "windows_per_s",
)
STEP_FIELDS: Final = ("stage", "global_step", "windows_seen", "loss", "lv", "ld", "k_ld")


class MetricsLog:
    """CSV + TensorBoard writer.

    Args:
        out_dir: the run directory, or None (non-zero ranks: log nothing).
    """

    def __init__(self, out_dir: Optional[Path]) -> None:
        self.csv_path = None if out_dir is None else out_dir / CSV_NAME
        self.steps_path = None if out_dir is None else out_dir / STEPS_CSV_NAME
        self._tb = None
        if out_dir is not None:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(log_dir=str(out_dir / TB_DIR))

    def step(self, stage: str, global_step: int, windows_seen: int, values: dict[str, float]) -> None:
        """Per-step scalars (``loss``, ``lv``, ``ld``, ``k_ld``) to ``steps.csv`` and TensorBoard
        (``<stage>/step/<name>``)."""
        if self.steps_path is None:
            return
        _append_row(self.steps_path, STEP_FIELDS, {"stage": stage, "global_step": global_step,
                                                   "windows_seen": windows_seen, **values})
        for name, value in values.items():
            self._tb.add_scalar(f"{stage}/step/{name}", value, global_step)

    def epoch(self, row: dict[str, Any]) -> None:
        """One epoch's row (keys from :data:`CSV_FIELDS`) to the CSV and TensorBoard."""
        if self.csv_path is None:
            return
        _append_row(self.csv_path, CSV_FIELDS, row)
        if self._tb is not None:
            for name in CSV_FIELDS[3:]:
                if isinstance(row.get(name), float):
                    self._tb.add_scalar(f"{row['stage']}/epoch/{name}", row[name], row["global_step"])
            self._tb.flush()

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()


def _append_row(path: Path, fields: tuple[str, ...], row: dict[str, Any]) -> None:
    """Append one row (header first when the file is new)."""
    new = not path.exists()
    with open(path, "a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        if new:
            writer.writeheader()
        writer.writerow({k: row.get(k, "") for k in fields})
