"""Results on disk: a CSV written row by row, with units in the header, flushed as the run goes."""

from __future__ import annotations

import csv
import time as _time
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def column_label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def split_label(label: str) -> tuple[str, str | None]:
    if label.endswith("]") and " [" in label:
        name, _, unit = label[:-1].rpartition(" [")
        return name, unit
    return label, None


class CsvResults:
    """Writes ``time`` and the recorded signals. Rows are kept in memory for at most
    ``flush_interval`` s (or ``buffer_rows`` rows) and then written in one go; everything is
    written when a run stops for any reason (:meth:`close`)."""

    def __init__(self, path: Path, names: Sequence[str], units: Sequence[str | None],
                 flush_interval: float = 0.25, buffer_rows: int = 2000) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8", newline="")
        header = [column_label("time", "s")] + [column_label(n, u) for n, u in zip(names, units)]
        self._file.write(",".join(header) + "\n")
        self._file.flush()
        self._flush_interval = flush_interval
        self._buffer = np.empty((buffer_rows, len(names) + 1))
        self._pending = 0
        self._last_flush = _time.monotonic()
        self.rows = 0

    def write(self, time: float, values: Sequence[float] | np.ndarray) -> None:
        row = self._buffer[self._pending]
        row[0] = time
        row[1:] = values
        self._pending += 1
        self.rows += 1
        if self._pending == len(self._buffer) or (
                self.rows % 64 == 0 and _time.monotonic() - self._last_flush > self._flush_interval):
            self.flush()

    def flush(self) -> None:
        if self._file.closed:
            return
        if self._pending:
            lines = (",".join(map(repr, row)) for row in self._buffer[:self._pending].tolist())
            self._file.write("\n".join(lines) + "\n")
            self._pending = 0
        self._file.flush()
        self._last_flush = _time.monotonic()

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()


def read_results(path: Path | str) -> tuple[dict[str, np.ndarray], dict[str, str | None]]:
    """A results CSV as arrays by signal name (units stripped), and the units by name."""
    with Path(path).open(encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = [row for row in reader if row]
    labels = [split_label(label) for label in header]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    columns = {name: data[:, k] for k, (name, _) in enumerate(labels)}
    units = {name: unit for name, unit in labels}
    return columns, units
