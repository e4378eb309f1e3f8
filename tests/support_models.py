"""Test-only models for the master's fault and timing tests (imported by name in systems)."""

from __future__ import annotations

import os
import time

from ccpp_cosim.model import Model, real


class FailingModel(Model):
    """Raises a plain RuntimeError (a bug, not a ModelError) at ``fail_time`` [s]."""

    variables = (
        real("y", "output", 0.0, "1", "ramp"),
        real("fail_time", "parameter", 0.05, "s", "when to raise"),
    )

    def step(self, t: float, dt: float) -> None:
        if t + dt > self.fail_time + 1e-12:
            raise RuntimeError("deliberate failure")
        self.y = t + dt


#: Environment variable naming a file: a held SlowModel waits at its first step until it exists.
GATE_VARIABLE = "CCPP_TEST_GATE"


class SlowModel(Model):
    """Sleeps ``delay`` [s] per step: a long run to interrupt. With ``held`` > 0 its first step
    also waits until the file named by ``$CCPP_TEST_GATE`` exists, so a test decides when (and
    whether) such runs can finish, whatever the machine's speed."""

    variables = (
        real("y", "output", 0.0, "s", "time"),
        real("delay", "parameter", 0.002, "s", "wall time per step"),
        real("held", "parameter", 0.0, "1", "> 0: wait for the gate file before the first step"),
    )

    def step(self, t: float, dt: float) -> None:
        gate = os.environ.get(GATE_VARIABLE)
        while self.held > 0 and gate and not os.path.exists(gate):
            time.sleep(0.01)
        time.sleep(self.delay)
        self.y = t + dt


class CurrentSink(Model):
    """An input in amperes, to check that the master refuses a V → A connection."""

    variables = (
        real("i", "input", 0.0, "A", "current in"),
        real("q", "output", 0.0, "A.s", "charge"),
    )

    def step(self, t: float, dt: float) -> None:
        self.q += self.i * dt
