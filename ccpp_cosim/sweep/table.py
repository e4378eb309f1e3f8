"""The sweep's results table: one row per run, appended and flushed as each run finishes.

The CSV on disk is the record of what is done: a sweep that is stopped at any point leaves
every finished row in it, and a rerun reads it back to skip those runs. When a sweep ends the
table is rewritten in the sweep's order (and as Parquet, when pyarrow can be imported), from
the file: a row appended is not kept in memory, so a sweep of any length holds only the status
of the runs that were in the table when it began.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim.master.errors import MasterError

#: Columns after the parameters and figures.
TRAILING = ("status", "message", "steps", "wall_time_s")


class SweepTableError(MasterError):
    """A results table that does not belong to this sweep."""


def table_columns(parameters: Sequence[str], figures: Sequence[str]) -> list[str]:
    return ["run_id", *parameters, *figures, *TRAILING]


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else str(value)


class ResultTable:
    """The CSV of a sweep, opened for appending; an existing one must have the same columns."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.status: dict[str, str] = {}  # run id -> status of the rows there at the start
        if self.path.is_file() and self.path.stat().st_size > 0:
            header, rows = _read_rows(self.path)
            if header != self.columns:
                raise SweepTableError(
                    f"{self.path}: its columns ({', '.join(header)}) are not this sweep's "
                    f"({', '.join(self.columns)}); rerun with --restart, or use another --out")
            self.status = {row["run_id"]: row["status"] for row in rows}
            self._drop_partial_line()
            self._file = self.path.open("a", encoding="utf-8", newline="")
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("w", encoding="utf-8", newline="")
            self._file.write(",".join(self.columns) + "\n")
            self._file.flush()
        self._writer = csv.writer(self._file, lineterminator="\n")

    def _drop_partial_line(self) -> None:
        """A sweep killed while writing may leave half a line: cut it before appending."""
        with self.path.open("rb+") as handle:
            data = handle.read()
            if data and not data.endswith(b"\n"):
                handle.truncate(data.rfind(b"\n") + 1)

    def done(self, retry_failed: bool = False) -> set[str]:
        """Ids of the runs to skip: every recorded run, or only the successful ones."""
        return {run_id for run_id, status in self.status.items()
                if not retry_failed or status == "ok"}

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow([_text(row.get(column)) for column in self.columns])
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def finish(self, order: Iterable[str]) -> Path | None:
        """Rewrite the table in the sweep's order, one row per run id (the last written: a
        failed run's retry replaces it), rows of other sweeps' runs last; write the Parquet
        twin if pyarrow is there. Returns the Parquet path or None."""
        self.close()
        ranked = {run_id: k for k, run_id in enumerate(order)}
        latest = {row["run_id"]: row for row in _read_rows(self.path)[1]}
        rows = sorted(latest.values(), key=lambda r: ranked.get(r["run_id"], len(ranked)))
        staging = self.path.with_suffix(".csv.tmp")
        with staging.open("w", encoding="utf-8", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(self.columns)
            for row in rows:
                writer.writerow([row.get(column, "") for column in self.columns])
        os.replace(staging, self.path)
        return write_parquet(self.path)


def _read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(encoding="utf-8", newline="") as handle:
        lines = handle.read().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # half-written last line of a killed sweep
    reader = csv.reader(lines)
    header = next(reader, [])
    rows = [dict(zip(header, row)) for row in reader if len(row) == len(header)]
    return header, rows


_TEXT = ("run_id", "status", "message")


def _column(values: list[str]) -> np.ndarray:
    try:
        return np.array([float(v) if v != "" else math.nan for v in values], dtype=float)
    except ValueError:
        return np.array(values, dtype=object)


def read_table(path: Path | str) -> dict[str, np.ndarray]:
    """A sweep table as columns: numbers as float arrays (NaN where empty), text as objects."""
    header, rows = _read_rows(Path(path))
    return {name: (np.array([row[name] for row in rows], dtype=object) if name in _TEXT
                   else _column([row[name] for row in rows])) for name in header}


def write_parquet(csv_path: Path) -> Path | None:
    """The table as Parquet beside the CSV, if pyarrow can be imported."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    columns = read_table(csv_path)
    arrays = {name: pa.array(values.tolist()) for name, values in columns.items()}
    target = csv_path.with_suffix(".parquet")
    pq.write_table(pa.table(arrays), target)
    return target
