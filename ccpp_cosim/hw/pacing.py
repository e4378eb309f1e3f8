"""Wall-clock pacing of a co-simulation run for hardware in the loop (soft real time).

The master calls :meth:`WallClockPacer.wait` once per communication step, after the step, with the
simulation time the step reached; the pacer sleeps until that time's wall deadline
(``start + (t - t_start) / speed``) and records how late it released the step. A step released
more than ``tolerance`` after its deadline is late, wherever the lateness arose (the step's own
computing, or a sleep that woke too late): it is counted, a step already late is never waited
for, and the schedule is not shifted (the next deadlines stay on the original grid, so one slow
step does not delay the whole run).

It knows nothing about the master: a clock and a sleep function are all it uses (both injectable
for tests).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

SPIN = 2e-4    # s: the last part of each wait is spent polling the clock (sleep overshoots)


@dataclass(frozen=True)
class PacingReport:
    """Timing of a paced run. Lateness is the wall time between a step's deadline and the moment
    the pacer released it (≥ 0); a step is late when its lateness exceeds ``tolerance``."""

    steps: int
    late_steps: int
    late_fraction: float       # late_steps / steps
    worst_lateness: float      # s, of any step
    worst_late_step: int | None  # 1-based index of the latest step, None if no step was late
    mean_lateness: float       # s
    jitter_std: float          # s, standard deviation of the lateness
    tolerance: float           # s
    wall_time: float           # s, from start to the last release

    def as_dict(self) -> dict[str, float | int | None]:
        return asdict(self)

    def summary(self) -> str:
        where = f" (step {self.worst_late_step})" if self.worst_late_step is not None else ""
        return (f"{self.steps} steps, {self.late_steps} late by more than "
                f"{1e3 * self.tolerance:.2f} ms ({100 * self.late_fraction:.2f} %), worst "
                f"lateness {1e3 * self.worst_lateness:.3f} ms{where}, mean "
                f"{1e3 * self.mean_lateness:.3f} ms, jitter (std) {1e3 * self.jitter_std:.3f} ms")


class WallClockPacer:
    """Align each communication step to the wall clock; ``speed`` > 1 runs faster than real time.

    ``tolerance`` [s]: lateness up to this is not late (the release itself takes a little).
    """

    def __init__(self, t_start: float = 0.0, speed: float = 1.0, tolerance: float = 5e-4,
                 clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r} must be positive and finite")
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance = {tolerance!r} must be non-negative")
        self.t_start = t_start
        self.speed = speed
        self.tolerance = tolerance
        self._clock, self._sleep = clock, sleep
        self._wall_start: float | None = None
        self._last_release = 0.0
        self.steps = 0
        self.late_steps = 0
        self.worst_lateness = 0.0
        self.worst_step = 0
        self._sum = 0.0
        self._sum_sq = 0.0

    def start(self) -> None:
        """Start the wall clock now (called before the first step; else the first wait does it)."""
        self._wall_start = self._clock()
        self._last_release = self._wall_start

    def deadline(self, t: float) -> float:
        if self._wall_start is None:
            self.start()
        return self._wall_start + (t - self.t_start) / self.speed

    def wait(self, t: float) -> float:
        """Wait until the wall deadline of simulation time ``t`` [s]; returns the lateness [s]."""
        deadline = self.deadline(t)
        now = self._clock()
        while now < deadline:
            remaining = deadline - now
            if remaining > SPIN:
                self._sleep(remaining - SPIN)
            now = self._clock()
        lateness = max(now - deadline, 0.0)
        self.steps += 1
        self.late_steps += lateness > self.tolerance
        if lateness > self.worst_lateness:
            self.worst_lateness, self.worst_step = lateness, self.steps
        self._sum += lateness
        self._sum_sq += lateness * lateness
        self._last_release = now
        return lateness

    def report(self) -> PacingReport:
        n = self.steps
        mean = self._sum / n if n else 0.0
        variance = max(self._sum_sq / n - mean * mean, 0.0) if n else 0.0
        wall = self._last_release - self._wall_start if self._wall_start is not None else 0.0
        late_step = self.worst_step if self.worst_lateness > self.tolerance else None
        return PacingReport(n, self.late_steps, self.late_steps / n if n else 0.0,
                            self.worst_lateness, late_step, mean, math.sqrt(variance),
                            self.tolerance, wall)
