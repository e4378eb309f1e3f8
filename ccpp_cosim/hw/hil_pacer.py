"""The pacer of every hardware-in-the-loop run: wall-clock pacing (or none, for a lockstep
emulator) and the run's link figures, in one report that the master records in ``run.json``.

The master records its pacer's ``report().as_dict()`` as ``run.json``'s ``pacing``; a
:class:`HilPacer` adds ``paced`` and ``links``: the final :class:`~ccpp_cosim.hw.monitor.LinkSnapshot`
of each rig link opened while it existed (round trips, missed steps, retries, CRC and other
errors, the rig's clock lag), so the link's counters are on record for every HIL run, paced or
not. After each step it also gives its late steps to the links' monitors, for a live display.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ccpp_cosim.hw import monitor as link_monitor
from ccpp_cosim.hw.pacing import PacingReport, WallClockPacer


@dataclass(frozen=True)
class HilReport:
    """A HIL run's timing and link figures; ``pacing`` is None in an unpaced run."""

    steps: int
    pacing: PacingReport | None
    links: tuple[link_monitor.LinkSnapshot, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        timing = self.pacing.as_dict() if self.pacing is not None else {"steps": self.steps}
        return {"paced": self.pacing is not None, **timing,
                "links": [link.as_dict() for link in self.links]}

    def summary(self) -> str:
        timing = (self.pacing.summary() if self.pacing is not None
                  else f"{self.steps} steps, not paced")
        return "\n".join([timing, *(link.summary() for link in self.links)])


class HilPacer:
    """Pacing for a HIL run (``paced``: align each step to the wall clock, as
    :class:`~ccpp_cosim.hw.pacing.WallClockPacer` with the other arguments; else let the steps
    run as fast as the rig answers) and the record of the links opened after it was made."""

    def __init__(self, paced: bool = True, **pacer_options: Any) -> None:
        self._pacer = WallClockPacer(**pacer_options) if paced else None
        self._since = link_monitor.generation()
        self._monitors: list[link_monitor.LinkMonitor] = []
        self.steps = 0

    @property
    def paced(self) -> bool:
        return self._pacer is not None

    def start(self) -> None:
        self._monitors = link_monitor.monitors(self._since)
        if self._pacer is not None:
            self._pacer.start()

    def wait(self, t: float) -> float:
        """Wait for the wall deadline of ``t`` [s] (paced) and pass the late steps on; returns
        the lateness [s] (0 unpaced)."""
        self.steps += 1
        pacer = self._pacer
        lateness = pacer.wait(t) if pacer is not None else 0.0
        if pacer is not None:
            for monitor in self._monitors:
                monitor.publish_pacing(True, pacer.steps, pacer.late_steps, pacer.worst_lateness)
        return lateness

    def report(self) -> HilReport:
        links = tuple(m.snapshot() for m in link_monitor.monitors(self._since))
        return HilReport(self.steps, self._pacer.report() if self._pacer is not None else None,
                         links)
