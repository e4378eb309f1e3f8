"""A fixed-size ring of samples: the stepping thread writes one row per step, pages read behind.

Each row holds the simulation time [s], the wall time it was taken [s since the epoch] and the
signals' values (in their own units). The writer holds the lock only to copy one row in; a
reader copies the rows it has not seen (by sequence number) and draws from its copy, so a slow
page never holds up a step. A reader that falls more than the capacity behind gets the newest
``capacity`` rows and a count of those it missed.
"""

from __future__ import annotations

import threading

import numpy as np


class RingBuffer:
    """``capacity`` rows of (time, wall, *signals) as float64."""

    def __init__(self, signals: list[str], capacity: int = 8192) -> None:
        if capacity < 1:
            raise ValueError(f"capacity = {capacity!r} must be at least 1")
        self.signals = list(signals)
        self.capacity = capacity
        self._rows = np.zeros((capacity, 2 + len(signals)))
        self._written = 0       # rows written since the start: the next row's sequence number
        self._lock = threading.Lock()

    @property
    def written(self) -> int:
        return self._written

    def append(self, time: float, wall: float, values: np.ndarray) -> None:
        with self._lock:
            row = self._rows[self._written % self.capacity]
            row[0], row[1] = time, wall
            row[2:] = values
            self._written += 1

    def since(self, seen: int) -> tuple[np.ndarray, int, int]:
        """(rows written after the first ``seen``, the new ``seen``, rows missed)."""
        with self._lock:
            written = self._written
            start = max(seen, written - self.capacity)
            index = np.arange(start, written) % self.capacity
            rows = self._rows[index].copy()
        return rows, written, start - seen

    def latest(self) -> np.ndarray | None:
        """The newest row, or None before the first."""
        with self._lock:
            if not self._written:
                return None
            return self._rows[(self._written - 1) % self.capacity].copy()

    def column(self, rows: np.ndarray, signal: str) -> np.ndarray:
        """One signal's values out of rows returned by :meth:`since`."""
        return rows[:, 2 + self.signals.index(signal)]
