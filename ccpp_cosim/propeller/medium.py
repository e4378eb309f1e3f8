"""The fluid the propeller turns in: density, dynamic viscosity and speed of sound."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ccpp_cosim.model import ModelError


@dataclass(frozen=True)
class Medium:
    """A Newtonian fluid at rest.

    ``density`` [kg/m3], ``viscosity`` dynamic viscosity [Pa.s], ``speed_of_sound`` [m/s]
    (only the airfoil's Prandtl–Glauert and drag-rise terms use it).
    """

    name: str
    density: float
    viscosity: float
    speed_of_sound: float

    def __post_init__(self) -> None:
        for field_name in ("density", "viscosity", "speed_of_sound"):
            value = getattr(self, field_name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ModelError(f"medium {self.name}: {field_name} = {value!r} must be positive "
                                 "and finite")


def air() -> Medium:
    """Dry air at 15 °C, sea level (ISA): the thesis bench."""
    return Medium("air", density=1.225, viscosity=1.81e-5, speed_of_sound=340.3)


def sea_water() -> Medium:
    """Sea water at 15 °C, 35 g/kg salinity: the underwater vehicle."""
    return Medium("sea water", density=1025.9, viscosity=1.22e-3, speed_of_sound=1507.0)
