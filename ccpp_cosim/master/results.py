"""Results on disk, recorded off the stepping loop.

Each recorded step costs the loop one copy of each typed bus into a block of rows (no
formatting, no call per signal; the master's native stepper makes that copy itself, see
:meth:`ResultWriter.shared_block`); full blocks (or every ``flush_interval`` s, for slow runs) go
to a writer thread, which picks the recorded columns, formats and writes them, and flushes the
file. With pyarrow the formatting runs in Arrow's C++ code outside the interpreter's lock, so it
overlaps the stepping where a core is free, and on request a Parquet twin of the CSV is written
from the same blocks; without pyarrow the thread formats in Python. Everything captured is on
disk when the run stops for any reason (:meth:`ResultWriter.close`).

The CSV has units in the header (``name [unit]``), Reals in their shortest exact form, Integers,
Enumerations and Booleans (0/1) as integers, Strings quoted.
"""

from __future__ import annotations

import csv
import queue
import threading
import time as _time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim.master.errors import ResultsError

try:
    import pyarrow as _pa
    import pyarrow.csv as _pa_csv
    import pyarrow.parquet as _pa_parquet
except ImportError:  # pragma: no cover - pyarrow is optional
    _pa = None


def column_label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def split_label(label: str) -> tuple[str, str | None]:
    if label.endswith("]") and " [" in label:
        name, _, unit = label[:-1].rpartition(" [")
        return name, unit
    return label, None


def _quoted(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


class ResultWriter:
    """Records ``time`` and the signals at ``columns`` — (bus type, slot) each — of ``buses``
    (the master's typed bus arrays, read at every :meth:`write`)."""

    def __init__(self, path: Path, names: Sequence[str], units: Sequence[str | None],
                 columns: Sequence[tuple[str, int]], buses: dict[str, np.ndarray],
                 block_rows: int | None = None, flush_interval: float = 0.25,
                 parquet: bool = False) -> None:
        self.path = Path(path)
        self.names, self.units = list(names), list(units)
        header = [column_label("time", "s")] + [column_label(n, u) for n, u in zip(names, units)]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("wb")
            self._file.write((",".join(header) + "\n").encode("utf-8"))
            self._file.flush()
        except OSError as error:
            raise ResultsError.from_os_error(error, self.path) from None
        kinds = sorted({kind for kind, _ in columns})
        self._pairs = [(kind, buses[kind]) for kind in kinds]
        self._columns = [(kinds.index(kind), slot) for kind, slot in columns]
        self._kinds = [kind for kind, _ in columns]
        # Blocks of about 4 MB (fewer wake-ups of the writer), 1024 to 16384 rows.
        width = sum(bus.itemsize * len(bus) for _, bus in self._pairs) + 8
        self._block_rows = block_rows or max(1024, min(16384, (4 << 20) // width))
        self._flush_interval = flush_interval
        if parquet and _pa is None:
            self._file.close()
            raise ResultsError(self.path.with_suffix(".parquet"), "Parquet needs pyarrow "
                               "(pip install 'ccpp-cosim[parquet]')")
        self._parquet_path = self.path.with_suffix(".parquet") if parquet else None
        self._parquet: Any = None
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=8)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="results-writer", daemon=True)
        self._thread.start()
        self._handed_off = 0
        self._new_block()
        self._last_hand_off = _time.monotonic()

    @property
    def parquet_path(self) -> Path | None:
        """The Parquet twin of the CSV, once a block was written to it (pyarrow installed)."""
        return self._parquet_path if self._parquet is not None else None

    def _new_block(self) -> None:
        self._times = np.empty(self._block_rows)
        self._blocks = [np.empty((self._block_rows, len(bus)), dtype=bus.dtype)
                        for _, bus in self._pairs]
        self._targets = [(block, bus) for block, (_, bus) in zip(self._blocks, self._pairs)]
        if len(self._targets) == 1:
            (self._block, self._bus), = self._targets
            self.write = self._write_one  # type: ignore[method-assign]
        self._row = 0

    @property
    def rows(self) -> int:
        """Rows captured so far."""
        return self._handed_off + self._row

    def write(self, time: float) -> None:
        """Capture the buses' values at ``time`` [s] (the only work done in the loop)."""
        row = self._row
        self._times[row] = time
        for block, bus in self._targets:
            block[row] = bus
        row += 1
        self._row = row
        if row == self._block_rows or not row & 63 and self._flush_due():
            self._hand_off()

    @property
    def block_rows(self) -> int:
        """Rows in a block."""
        return self._block_rows

    def shared_block(self) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], int, int]:
        """The current block, for a recorder that fills rows itself (the master's native
        stepper): its times [s], (block, bus) for each recorded bus (a row of the block is a
        copy of the bus), the next row to fill, and the rows it has."""
        return self._times, self._targets, self._row, self._block_rows

    def filled(self, row: int, hand_off: bool = True) -> bool:
        """The rows of the current block before ``row`` were filled by that recorder: with
        ``hand_off``, the block goes to the writer thread when full or due for a flush (as in
        :meth:`write`). True when a new block was started."""
        self._row = row
        if hand_off and (row == self._block_rows or self._flush_due()):
            self._hand_off()
            return self._row == 0 and row > 0
        return False

    def _write_one(self, time: float) -> None:
        """:meth:`write` where the recorded signals are all on one bus (most systems)."""
        row = self._row
        self._times[row] = time
        self._block[row] = self._bus
        row += 1
        self._row = row
        if row == self._block_rows or not row & 63 and self._flush_due():
            self._hand_off()

    def _flush_due(self) -> bool:
        return _time.monotonic() - self._last_hand_off > self._flush_interval

    def _hand_off(self) -> None:
        if self._error is not None:
            raise ResultsError.from_os_error(self._error, self.path) if isinstance(
                self._error, OSError) else ResultsError(self.path, str(self._error))
        if self._row:
            self._queue.put((self._times, self._blocks, self._row))
            self._handed_off += self._row
            self._new_block()
        self._last_hand_off = _time.monotonic()

    def close(self) -> None:
        """Write everything captured, then close the files (safe to call more than once)."""
        if self._thread.is_alive():
            try:
                if self._row:
                    self._queue.put((self._times, self._blocks, self._row))
                    self._handed_off += self._row
                    self._row = 0
            finally:
                self._queue.put(None)
                self._thread.join()
        if not self._file.closed:
            self._file.close()
        if self._error is not None:
            error, self._error = self._error, None
            raise (ResultsError.from_os_error(error, self.path) if isinstance(error, OSError)
                   else ResultsError(self.path, str(error)))

    # The writer thread.
    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                break
            if self._error is not None:
                continue
            try:
                self._write_block(*item)
            except BaseException as error:  # reported by the next hand-off or close
                self._error = error
        try:
            if self._parquet is not None:
                self._parquet.close()
        except BaseException as error:
            self._error = self._error or error

    def _column_arrays(self, times: np.ndarray, blocks: list[np.ndarray], n: int) -> list[Any]:
        return [times[:n]] + [blocks[b][:n, slot] for b, slot in self._columns]

    def _write_block(self, times: np.ndarray, blocks: list[np.ndarray], n: int) -> None:
        arrays = self._column_arrays(times, blocks, n)
        if _pa is not None:
            table = _pa.table([_pa.array(a.tolist() if a.dtype == object else a) for a in arrays],
                              names=[f"c{k}" for k in range(len(arrays))])
            sink = _pa.BufferOutputStream()
            # The block in one batch: the same text as Arrow's default batches of 1024 rows,
            # for about a fifth less of the thread's time.
            _pa_csv.write_csv(table, sink, _pa_csv.WriteOptions(include_header=False,
                                                                batch_size=max(1, n)))
            self._file.write(sink.getvalue().to_pybytes())
            if self._parquet_path is not None:
                self._write_parquet(table)
        else:
            self._file.write(self._format(arrays, n).encode("utf-8"))
        self._file.flush()

    def _format(self, arrays: list[np.ndarray], n: int) -> str:
        specs, values = ["%r"], [arrays[0].tolist()]
        for kind, array in zip(self._kinds, arrays[1:]):
            if kind == "String":
                specs.append("%s")
                values.append([_quoted(text) for text in array.tolist()])
            else:
                specs.append("%r" if kind == "Real" else "%d")
                values.append(array.tolist())
        row = ",".join(specs) + "\n"
        return (row * n) % tuple(value for line in zip(*values) for value in line)

    def _write_parquet(self, table: Any) -> None:
        table = table.rename_columns(["time"] + self.names)
        if self._parquet is None:
            units = {name: unit or "" for name, unit in zip(["time"] + self.names,
                                                            ["s"] + self.units)}
            schema = table.schema.with_metadata({"units": repr(units)})
            self._parquet = _pa_parquet.ParquetWriter(str(self._parquet_path), schema)
        self._parquet.write_table(table)


def _column(values: list[str]) -> np.ndarray:
    try:
        return np.array(values, dtype=float)
    except ValueError:  # a String signal
        return np.array(values, dtype=object)


def read_results(path: Path | str) -> tuple[dict[str, np.ndarray], dict[str, str | None]]:
    """A results CSV as arrays by signal name (units stripped), and the units by name; String
    signals as arrays of str."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            rows = [row for row in reader if row]
    except OSError as error:
        raise ResultsError.from_os_error(error, path) from None
    except StopIteration:
        raise ResultsError(path, "empty: no header line") from None
    labels = [split_label(label) for label in header]
    if any(len(row) != len(header) for row in rows):
        raise ResultsError(path, f"rows do not all have the header's {len(header)} columns")
    by_column = list(zip(*rows)) if rows else [()] * len(header)
    columns = {name: _column(list(values)) for (name, _), values in zip(labels, by_column)}
    units = {name: unit for name, unit in labels}
    return columns, units
