"""The plant interface the rig emulator drives, and its adapter to the project's plant models.

A rig plant takes the commands held over ``dt`` and returns what the rig's sensors read at the end:
:class:`PlantCommand` in (SI) → :class:`PlantReading` out. The emulator knows nothing else about
the physics; any object with ``reset()`` and ``advance(command, dt)`` will do (tests use small
closed-form stand-ins).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Protocol

from ccpp_cosim.model import Model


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


class ModelRigPlant:
    """The rig as the project's plant models: motor, swash-plate linkage and propeller.

    Wiring (the same as the all-simulated default system): the motor's ``theta_m`` is the linkage's
    and propeller's ``shaft_angle``, its ``omega_m`` the propeller's ``omega``, the propeller's
    ``torque`` the motor's ``T_load``, the linkage's (manual mode) ``blade_pitch_1..4`` the
    propeller's (if there is one); the
    vehicle is held (``v_axial`` = 0 m/s), as on the test rig. Each interval is split into
    sub-steps no longer than ``max_substep`` [s].
    """

    def __init__(self, motor: Model, linkage: Model, propeller: Model | None = None,
                 max_substep: float = 1e-3) -> None:
        self.motor, self.linkage, self.propeller = motor, linkage, propeller
        self.max_substep = max_substep
        self.time = 0.0

    def _read(self) -> PlantReading:
        return PlantReading(float(self.motor.hall_speed_rpm),
                            tuple(float(getattr(self.linkage, f"V_pot_{j}")) for j in (1, 2, 3)))

    def _couple(self) -> None:
        shaft = float(self.motor.theta_m)
        self.linkage.shaft_angle = shaft
        if self.propeller is not None:
            self.propeller.omega = float(self.motor.omega_m)
            self.propeller.shaft_angle = shaft
            self.propeller.v_axial = 0.0
            for k in (1, 2, 3, 4):
                setattr(self.propeller, f"blade_pitch_{k}",
                        float(getattr(self.linkage, f"blade_pitch_{k}")))

    def reset(self) -> PlantReading:
        self.time = 0.0
        self.linkage.manual = True
        self.motor.initialize(0.0)
        self.linkage.initialize(0.0)
        if self.propeller is not None:
            self._couple()
            self.propeller.initialize(0.0)
            self.motor.T_load = float(self.propeller.torque)
        self._couple()
        return self._read()

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        self.motor.v_ref, self.motor.enable, self.motor.direction = (
            command.v_ref, command.enable, command.direction)
        for j in (1, 2, 3):
            setattr(self.linkage, f"pulse_rate_{j}", command.pulse_rates[j - 1])
            setattr(self.linkage, f"direction_{j}", command.directions[j - 1])
        for _ in range(n):
            self._couple()
            self.linkage.step(self.time, h)
            if self.propeller is not None:
                self.propeller.step(self.time, h)
                self.motor.T_load = float(self.propeller.torque)
            self.motor.step(self.time, h)
            self.time += h
        self._couple()
        return self._read()


def project_plant(motor_mode: int = 1, max_substep: float | None = None) -> ModelRigPlant:
    """The project's motor (``mode`` 0 switching, 1 average, 2 first-order), linkage and propeller.

    Raises ImportError naming the missing package if a plant model is not there yet.
    """
    motor_cls = _model_class("ccpp_cosim.bldc", "BldcMotor")
    linkage_cls = _model_class("ccpp_cosim.linkage", "SwashPlateLinkage")
    try:
        propeller_cls = _model_class("ccpp_cosim.propeller", "Propeller")
    except ImportError:
        propeller_cls = None
    motor = motor_cls(mode=motor_mode)
    linkage = linkage_cls()
    propeller = propeller_cls() if propeller_cls is not None else None
    if max_substep is None:
        max_substep = 2e-5 if motor_mode == 0 else 1e-3
    return ModelRigPlant(motor, linkage, propeller, max_substep)


def _model_class(module: str, name: str) -> type[Model]:
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as error:
        raise ImportError(f"rig plant needs {module}.{name}: {error}") from error
