"""Unit definitions for the FMUs' model descriptions (FMI 2.0 ``UnitDefinitions``).

Each unit string used by a model maps to its SI base-unit exponents and a factor to SI, so that a
tool importing the FMUs can check and convert units. A model that uses a unit not listed here fails
the build with a message naming the unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class BaseUnit:
    """Exponents of the SI base units (and rad), with ``value_SI = factor * value + offset``."""

    exponents: dict[str, int] = field(default_factory=dict)
    factor: float = 1.0
    offset: float = 0.0


def _u(factor: float = 1.0, **exponents: int) -> BaseUnit:
    return BaseUnit(exponents, factor)


UNITS: dict[str, BaseUnit] = {
    "1": _u(),
    "%": _u(0.01),
    "s": _u(s=1),
    "1/s": _u(s=-1),
    "Hz": _u(s=-1),
    "m": _u(m=1),
    "mm": _u(1e-3, m=1),
    "in": _u(0.0254, m=1),
    "m2": _u(m=2),
    "m/s": _u(m=1, s=-1),
    "m/s2": _u(m=1, s=-2),
    "kg": _u(kg=1),
    "kg/m3": _u(kg=1, m=-3),
    "Pa.s": _u(kg=1, m=-1, s=-1),
    "m2/s": _u(m=2, s=-1),
    "N": _u(kg=1, m=1, s=-2),
    "N.m": _u(kg=1, m=2, s=-2),
    "N.m.s/rad": _u(kg=1, m=2, s=-1, rad=-1),
    "N.m/A": _u(kg=1, m=2, s=-2, A=-1),
    "kg.m2": _u(kg=1, m=2),
    "W": _u(kg=1, m=2, s=-3),
    "J": _u(kg=1, m=2, s=-2),
    "V": _u(kg=1, m=2, s=-3, A=-1),
    "V/V": _u(),
    "V.s/rad": _u(kg=1, m=2, s=-2, A=-1, rad=-1),
    "A": _u(A=1),
    "A/V": _u(kg=-1, m=-2, s=3, A=2),
    "V/A": _u(kg=1, m=2, s=-3, A=-2),
    "Ohm": _u(kg=1, m=2, s=-3, A=-2),
    "H": _u(kg=1, m=2, s=-2, A=-2),
    "rad": _u(rad=1),
    "deg": _u(math.pi / 180, rad=1),
    "rad/s": _u(rad=1, s=-1),
    "rad/s2": _u(rad=1, s=-2),
    "rpm": _u(2 * math.pi / 60, rad=1, s=-1),
    "deg/s": _u(math.pi / 180, rad=1, s=-1),
    "in/V": _u(0.0254, m=1, kg=-1, s=3, A=1),
    "1/in": _u(1 / 0.0254, m=-1),
    "pulse": _u(),
    "pulse/s": _u(s=-1),
    "pulse/in": _u(1 / 0.0254, m=-1),
    "V/s": _u(kg=1, m=2, s=-4, A=-1),
    "V/rpm": _u(60 / (2 * math.pi), kg=1, m=2, s=-2, A=-1, rad=-1),
    "V.s/rpm": _u(60 / (2 * math.pi), kg=1, m=2, s=-1, A=-1, rad=-1),
    "V.s2/rpm": _u(60 / (2 * math.pi), kg=1, m=2, A=-1, rad=-1),
    "V/(rpm.s)": _u(60 / (2 * math.pi), kg=1, m=2, s=-3, A=-1, rad=-1),
    "V/deg": _u(180 / math.pi, kg=1, m=2, s=-3, A=-1, rad=-1),
    "N/rpm2": _u((60 / (2 * math.pi)) ** 2, kg=1, m=1, rad=-2),
    "N.s2": _u(kg=1, m=1),
    "m/N": _u(kg=-1, s=2),
    "rpm/s": _u(2 * math.pi / 60, rad=1, s=-2),
    "N/m": _u(kg=1, s=-2),
    "N/(m.s)": _u(kg=1, s=-3),
    "N.s/m": _u(kg=1, s=-1),
    "m.s": _u(m=1, s=1),
}


def base_unit(unit: str) -> BaseUnit:
    try:
        return UNITS[unit]
    except KeyError:
        raise KeyError(f"unit {unit!r} has no definition in ccpp_cosim.units.UNITS") from None
