"""Small signal blocks: sources and linear elements with closed-form responses.

They are the test components of the master (a chain of first-order lags has a known analytic
response) and the building blocks of scenario signals.
"""

from __future__ import annotations

import math

from ccpp_cosim.model import Model, real


class FirstOrderLag(Model):
    """First-order lag T·dy/dt = K·u − y, integrated exactly for an input held over the step.

    Inputs: ``u`` [1]. Outputs: ``y`` [1]. Parameters: ``K`` gain [1], ``T`` time constant [s],
    ``y0`` initial output [1].
    """

    variables = (
        real("u", "input", 0.0, "1", "input signal"),
        real("y", "output", 0.0, "1", "output signal"),
        real("K", "parameter", 1.0, "1", "static gain"),
        real("T", "parameter", 0.1, "s", "time constant"),
        real("y0", "parameter", 0.0, "1", "initial output"),
    )

    def initialize(self, start_time: float) -> None:
        self.require_positive("T")
        self.require_finite(["K", "y0"])
        self.y = self.y0

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        decay = math.exp(-dt / self.T)
        self.y = self.K * self.u + (self.y - self.K * self.u) * decay


class StepSource(Model):
    """A step from ``initial`` to ``final`` at ``t_step``; the output is the value over the next step.

    Outputs: ``y`` [1]. Parameters: ``initial`` [1], ``final`` [1], ``t_step`` [s].
    """

    variables = (
        real("y", "output", 0.0, "1", "step signal"),
        real("initial", "parameter", 0.0, "1", "value before the step", tunable=True),
        real("final", "parameter", 1.0, "1", "value from the step on", tunable=True),
        real("t_step", "parameter", 0.0, "s", "time of the step"),
    )

    def _value(self, t: float) -> float:
        return self.final if t >= self.t_step else self.initial

    def initialize(self, start_time: float) -> None:
        self.y = self._value(start_time)

    def step(self, t: float, dt: float) -> None:
        self.y = self._value(t + dt)


class Gain(Model):
    """Static gain y = k·u (direct feedthrough, evaluated at the end of the step).

    Inputs: ``u`` [1]. Outputs: ``y`` [1]. Parameters: ``k`` [1].
    """

    variables = (
        real("u", "input", 0.0, "1", "input signal"),
        real("y", "output", 0.0, "1", "output signal"),
        real("k", "parameter", 1.0, "1", "gain", tunable=True),
    )

    def initialize(self, start_time: float) -> None:
        self.y = self.k * self.u

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        self.y = self.k * self.u


class TorqueSum(Model):
    """Sum of two torques, T_sum = T_1 + T_2 (direct feedthrough, evaluated at the end of the step).

    The load-torque disturbance of a scenario: the propeller's torque on ``T_1``, a disturbance
    set by events on ``T_2``, the sum to the motor's load input.

    Inputs: ``T_1`` [N.m], ``T_2`` [N.m]. Outputs: ``T_sum`` [N.m].
    """

    variables = (
        real("T_1", "input", 0.0, "N.m", "first torque"),
        real("T_2", "input", 0.0, "N.m", "second torque (e.g. a load disturbance)"),
        real("T_sum", "output", 0.0, "N.m", "sum of the two torques"),
    )

    def initialize(self, start_time: float) -> None:
        self.require_finite_inputs()
        self.T_sum = self.T_1 + self.T_2

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        self.T_sum = self.T_1 + self.T_2
