"""Live figures of the rig link, readable from any thread, and the operator's controls.

Each hardware proxy owns one :class:`LinkMonitor`, registered here when its link opens. The
stepping thread publishes an immutable :class:`LinkSnapshot` after every exchange (one object
built and one reference assigned: reading it never takes a lock the stepping thread waits for);
any other thread — an operator console polling at 20 Hz, the run record at the end — reads
:meth:`LinkMonitor.snapshot`. The pacer of a HIL run (:mod:`ccpp_cosim.hw.hil_pacer`) adds its
late steps to the same snapshot.

The controls are thread-safe and act on the rig from the calling thread, not at the stepping
thread's next step:

- :meth:`LinkMonitor.emergency_stop` — SAFE sent at once (motor disabled, actuators held), the
  run then ends at its current or next step with an error naming the reason;
- :meth:`LinkMonitor.disarm` — SAFE sent at once; the run goes on, the rig held IDLE (each step
  exchanges a HEARTBEAT for its telemetry instead of a COMMAND) until :meth:`LinkMonitor.arm`,
  after which the next step arms the rig and commands resume.

Finding the monitor: :func:`latest` (the most recently opened link in this process) or
:func:`monitors` (the last few, oldest first).
"""

from __future__ import annotations

import bisect
import itertools
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from types import ModuleType

import numpy as np

#: Upper edges of the round-trip histogram's bins [s]: 10 µs wide to 10 ms, 100 µs to 100 ms,
#: 1 ms to 1 s; one more bin takes anything longer.
RTT_BIN_EDGES: tuple[float, ...] = tuple(
    [k * 1e-5 for k in range(1, 1001)] + [k * 1e-4 for k in range(101, 1001)]
    + [k * 1e-3 for k in range(101, 1001)])
KEPT = 8          # monitors kept after their link closed (their last snapshot stays readable)
PERCENTILES = (0.5, 0.99, 0.999)


class RoundTrips:
    """Round-trip times [s] of one link: count, mean, standard deviation, extremes and
    percentiles (from a fixed histogram: memory does not grow with the run's length; a
    percentile is the upper edge of its bin, so it errs at most one bin high)."""

    def __init__(self) -> None:
        self.count = 0
        self.last = 0.0
        self.min = math.inf
        self.max = 0.0
        self._sum = 0.0
        self._sum_sq = 0.0
        self._bins = np.zeros(len(RTT_BIN_EDGES) + 1, dtype=np.int64)

    def add(self, seconds: float) -> None:
        self.count += 1
        self.last = seconds
        self.min = min(self.min, seconds)
        self.max = max(self.max, seconds)
        self._sum += seconds
        self._sum_sq += seconds * seconds
        self._bins[bisect.bisect_left(RTT_BIN_EDGES, seconds)] += 1

    @property
    def mean(self) -> float:
        return self._sum / self.count if self.count else 0.0

    @property
    def std(self) -> float:
        if not self.count:
            return 0.0
        return math.sqrt(max(self._sum_sq / self.count - self.mean ** 2, 0.0))

    def percentiles(self, fractions: tuple[float, ...] = PERCENTILES) -> tuple[float, ...]:
        """The round trips [s] that each of ``fractions`` (0–1) of the exchanges did not
        exceed (the largest one seen caps the bin's edge)."""
        if not self.count:
            return tuple(0.0 for _ in fractions)
        totals = np.cumsum(self._bins)
        ranks = [max(1, math.ceil(f * self.count)) for f in fractions]
        found = np.searchsorted(totals, ranks)
        return tuple(min(RTT_BIN_EDGES[i], self.max) if i < len(RTT_BIN_EDGES) else self.max
                     for i in found)


@dataclass(frozen=True)
class LinkSnapshot:
    """The link and the rig as the last exchange left them. Times in s, speeds in rpm, volts.

    ``steps``: exchanges attempted (one per communication step); ``missed_steps``: steps with
    no valid reply (outputs held); ``retries``: requests sent again after a timeout;
    ``round_trip_*``: wall time of a step's successful exchange; ``counters``: the host end's
    :class:`~ccpp_cosim.hw.link.LinkCounters` (frames, CRC and framing errors, gaps, duplicates,
    late, stale, timeouts, NACKs); ``late_steps`` …: the pacer's (steps released late by more than
    its tolerance, worst lateness), zero in an unpaced run; ``rig_clock_lag``: how far the rig's
    clock has fallen behind the host's since the first reply (a rig, or a rig stub's plant, that
    cannot keep real time; None for a lockstep rig, whose clock is the plant's).
    """

    port: str = ""
    open: bool = False
    armed: bool = False
    held: bool = False                 # disarmed by the operator, run going on
    stop_requested: str = ""           # the reason of an emergency stop, once requested
    rig_state: int = 0
    fault_flags: int = 0
    rig_time: float = 0.0
    hall_speed_rpm: float = 0.0
    v_pots: tuple[float, float, float] = (0.0, 0.0, 0.0)
    steps: int = 0
    missed_steps: int = 0
    retries: int = 0
    round_trip_last: float = 0.0
    round_trip_mean: float = 0.0
    round_trip_std: float = 0.0
    round_trip_min: float = 0.0
    round_trip_max: float = 0.0
    round_trip_p50: float = 0.0
    round_trip_p99: float = 0.0
    round_trip_p999: float = 0.0
    rig_clock_lag: float | None = None
    rig_clock_lag_max: float | None = None
    counters: dict[str, int] = field(default_factory=dict)
    paced: bool = False
    paced_steps: int = 0
    late_steps: int = 0
    worst_lateness: float = 0.0
    published: float = 0.0             # time.monotonic() of the snapshot

    def as_dict(self) -> dict[str, object]:
        return asdict(self)

    def summary(self) -> str:
        c = self.counters
        lag = (f", rig clock behind by up to {1e3 * self.rig_clock_lag_max:.1f} ms"
               if self.rig_clock_lag_max is not None else "")
        return (f"link {self.port}: {self.steps} exchanges, {self.missed_steps} missed, "
                f"{self.retries} retries, round trip mean {1e3 * self.round_trip_mean:.3f} ms "
                f"(p99 {1e3 * self.round_trip_p99:.3f}, max {1e3 * self.round_trip_max:.3f}), "
                f"CRC errors {c.get('crc_errors', 0)}, framing errors "
                f"{c.get('framing_errors', 0)}, timeouts {c.get('timeouts', 0)}{lag}")


class LinkMonitor:
    """One link's live figures and its operator controls (see the module docstring).

    ``send_safe`` sends SAFE on the link from the calling thread and returns whether it could.
    """

    def __init__(self, port: str, send_safe: Callable[[], bool]) -> None:
        self.port = port
        self._send_safe = send_safe
        self._snapshot = LinkSnapshot(port=port, published=time.monotonic())
        self._pacing: tuple[bool, int, int, float] = (False, 0, 0, 0.0)
        self._hold = False
        self._stop_reason = ""

    # ------------------------------------------------------------ figures

    def snapshot(self) -> LinkSnapshot:
        """The latest figures; never blocks (safe at any rate, from any thread)."""
        snap = self._snapshot
        paced, steps, late, worst = self._pacing
        if (paced, steps, late, worst) == (snap.paced, snap.paced_steps, snap.late_steps,
                                           snap.worst_lateness):
            return snap
        return replace(snap, paced=paced, paced_steps=steps, late_steps=late,
                        worst_lateness=worst)

    def publish(self, snapshot: LinkSnapshot) -> None:
        """Called by the stepping thread after each exchange."""
        self._snapshot = snapshot

    def publish_pacing(self, paced: bool, steps: int, late_steps: int,
                       worst_lateness: float) -> None:
        """Called by the run's pacer after each step."""
        self._pacing = (paced, steps, late_steps, worst_lateness)

    # ------------------------------------------------------------ controls

    @property
    def held(self) -> bool:
        return self._hold

    @property
    def stop_reason(self) -> str:
        return self._stop_reason

    def emergency_stop(self, reason: str = "operator") -> bool:
        """Make the rig safe now and end the run; True if SAFE went out on the link (else the
        link is closed, and the rig is already safe or its watchdog makes it so)."""
        self._stop_reason = reason or "operator"
        self._hold = True
        return self._send_safe()

    def disarm(self) -> bool:
        """Make the rig safe now; the run goes on with the rig held IDLE until :meth:`arm`."""
        self._hold = True
        return self._send_safe()

    def arm(self) -> bool:
        """Let the next step arm the rig and resume commands; False after an emergency stop
        (which ends the run) or once the link is closed."""
        if self._stop_reason or not self._snapshot.open:
            return False
        self._hold = False
        return True


#: The process's one registry, in ``sys.modules`` under this name: an FMU's bundled copy of
#: this module lives in a namespace of its own (ccpp_cosim/export/runtime_boot.py), so a
#: module-level list would hold only that copy's links; the host and every copy share this one
#: (its monitors and snapshots are then of the copy's classes: use them by attribute).
REGISTRY = "_ccpp_cosim_rig_links"


def _registry() -> ModuleType:
    registry = sys.modules.get(REGISTRY)
    if registry is None:
        fresh = ModuleType(REGISTRY, "rig link monitors of this process (ccpp_cosim.hw.monitor)")
        fresh.entries = deque(maxlen=KEPT)
        fresh.lock = threading.Lock()
        fresh.counter = itertools.count(1)
        registry = sys.modules.setdefault(REGISTRY, fresh)
    return registry


def register(monitor: LinkMonitor) -> int:
    """Make ``monitor`` findable; returns its generation (increasing in this process)."""
    registry = _registry()
    with registry.lock:
        generation = next(registry.counter)
        registry.entries.append((generation, monitor))
    return generation


def generation() -> int:
    """The generation of the newest registered monitor (0 if none)."""
    registry = _registry()
    with registry.lock:
        return registry.entries[-1][0] if registry.entries else 0


def monitors(since: int = 0) -> list[LinkMonitor]:
    """The monitors registered after generation ``since``, oldest first (at most the last
    :data:`KEPT`)."""
    registry = _registry()
    with registry.lock:
        return [m for g, m in registry.entries if g > since]


def latest() -> LinkMonitor | None:
    """The monitor of the most recently opened link in this process, or None."""
    registry = _registry()
    with registry.lock:
        return registry.entries[-1][1] if registry.entries else None
