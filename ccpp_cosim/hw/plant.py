"""The plant interface the rig emulator drives, and its adapter to the project's plant models.

A rig plant takes the commands held over ``dt`` and returns what the rig's sensors read at the end:
:class:`PlantCommand` in (SI) → :class:`PlantReading` out. The emulator knows nothing else about
the physics; any object with ``reset()`` and ``advance(command, dt)`` will do (tests use small
closed-form stand-ins).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from ccpp_cosim.master.spec import SystemSpec


@dataclass(frozen=True)
class PlantCommand:
    """Inputs of the rig over one interval: amplifier reference [V], drive enable, direction
    (+1/−1), actuator pulse rates [pulse/s] and directions (+1/−1/0)."""

    v_ref: float = 0.0
    enable: bool = False
    direction: int = 1
    pulse_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    directions: tuple[int, int, int] = (0, 0, 0)

    def safe(self) -> PlantCommand:
        """Motor disabled, no step pulses (actuators held by their holding torque)."""
        return PlantCommand(0.0, False, self.direction, (0.0, 0.0, 0.0), (0, 0, 0))

    @property
    def is_safe(self) -> bool:
        return not self.enable and self.v_ref == 0.0 and not any(self.pulse_rates)


@dataclass(frozen=True)
class PlantReading:
    """The rig's sensors: Hall speed [rpm] and potentiometer voltages [V]."""

    hall_speed_rpm: float
    v_pots: tuple[float, float, float]


class RigPlant(Protocol):
    def reset(self) -> PlantReading:
        """Back to the initial state; returns the sensors' reading there."""

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        """Advance by ``dt`` [s] with ``command`` held; returns the reading at the end."""


class StandInPlant:
    """A rig with closed-form physics and next to no computing time: the speed is a first-order
    lag of ``gain_rpm_per_v``·v_ref (signed, when enabled), each potentiometer integrates its
    actuator's pulses. Exact for inputs held over a step. For link tests and benchmarks, where the
    plant must not stand for more than a firmware's response time."""

    def __init__(self, gain_rpm_per_v: float = 300.0, time_constant: float = 0.1,
                 pot_v_per_pulse: float = 1e-3, pot_start_v: float = 1.0) -> None:
        self.gain_rpm_per_v, self.time_constant = gain_rpm_per_v, time_constant
        self.pot_v_per_pulse, self.pot_start_v = pot_v_per_pulse, pot_start_v

    def reset(self) -> PlantReading:
        self.speed = 0.0
        self.pots = [self.pot_start_v] * 3
        return self._reading()

    def _reading(self) -> PlantReading:
        return PlantReading(self.speed, tuple(self.pots))

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        target = (self.gain_rpm_per_v * command.v_ref * command.direction
                  if command.enable else 0.0)
        self.speed = target + (self.speed - target) * math.exp(-dt / self.time_constant)
        for j in range(3):
            self.pots[j] += (self.pot_v_per_pulse * command.pulse_rates[j]
                             * command.directions[j] * dt)
        return self._reading()


class SystemRigPlant:
    """The rig as the plant of a system file: the components its ``[hil]`` table names
    (motor, swash-plate linkage, propeller in the default system), with their parameters and
    the connections among them, stepped in process by the master (:class:`Subsystem`).

    So the emulator serves exactly the plant that the all-simulated run steps; the commands and
    readings are the boundary variables of that plant, by the rig interface's names.
    """

    def __init__(self, system: "SystemSpec") -> None:
        from ccpp_cosim.master.subsystem import Subsystem

        if system.hil is None:
            raise ValueError(f"{system.name}: no [hil] table naming the plant components")
        self.subsystem = Subsystem(system, system.hil.replaces)
        missing = ({"v_ref", "enable", "direction"} | {f"pulse_rate_{j}" for j in (1, 2, 3)}
                   | {f"direction_{j}" for j in (1, 2, 3)}) - set(self.subsystem.inputs)
        missing |= ({"hall_speed_rpm"} | {f"V_pot_{j}" for j in (1, 2, 3)}) - set(
            self.subsystem.outputs)
        if missing:
            raise ValueError(f"{system.name}: the plant lacks rig signals {sorted(missing)}")

    @staticmethod
    def _reading(values: dict[str, float]) -> PlantReading:
        return PlantReading(values["hall_speed_rpm"],
                            tuple(values[f"V_pot_{j}"] for j in (1, 2, 3)))

    def reset(self) -> PlantReading:
        return self._reading(self.subsystem.reset())

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        inputs = {"v_ref": command.v_ref, "enable": float(command.enable),
                  "direction": float(command.direction)}
        for j in (1, 2, 3):
            inputs[f"pulse_rate_{j}"] = command.pulse_rates[j - 1]
            inputs[f"direction_{j}"] = float(command.directions[j - 1])
        return self._reading(self.subsystem.advance(inputs, dt))

    def close(self) -> None:
        self.subsystem.close()


def plant_step(plant: RigPlant) -> float:
    """The plant's own step [s] where it has one (a system plant advances in whole base steps,
    so it is stepped in multiples of it), else 1 ms."""
    subsystem = getattr(plant, "subsystem", None)
    step = getattr(getattr(subsystem, "spec", None), "step", None)
    return float(step) if step else 1e-3


def project_plant(motor_mode: int | None = None, system: str | None = None) -> SystemRigPlant:
    """The plant of a built-in system or system file (default: the default system), with the
    motor's ``mode`` (0 switching, 1 average, 2 first-order) overridden if given."""
    from ccpp_cosim import systems
    from ccpp_cosim.master import load_system
    from ccpp_cosim.master.spec import apply_values

    spec = load_system(systems.resolve(system))
    if motor_mode is not None and spec.hil is not None:
        spec = apply_values(spec, {f"{c.name}.mode": motor_mode for c in spec.components
                                   if c.name in spec.hil.replaces and "mode" in c.parameters})
    return SystemRigPlant(spec)
