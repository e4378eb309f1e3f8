"""Rigid swash-plate model of the linkage: an independent cross-check of the Table 1 polynomials.

Three actuators push a rigid swash plate axially at radius R_a and azimuths φ_j = 0°, −120°, +120°
(actuator 1 on the mirror axis; the signs of p22 < 0 < p32 put actuator 2 at −120°). The plate
translates by h and tilts by β about a diameter; actuator j then sits at

    L_j = h + R_a · sin β · cos(φ_j − ψ_t)

with ψ_t the azimuth of the tilt, (cos ψ_t, sin ψ_t) ∝ (c, b). The collective moves the plate
through the pitch horns of radius r_h: h = −r_h · sin(θ_Cmax · a); the tilt is β = β_max · |(b, c)|.
With β_max = 20° (the cyclic range) the two lengths follow from the linear terms of Table 1:
r_h = −mean(p_j1) / θ_Cmax and R_a = k_t / β_max, k_t the mean tilt gain of the three actuators.
The constant terms p_j0 are zero here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ccpp_cosim.linkage.polynomial import linear_part
from ccpp_cosim.linkage.settings import COLLECTIVE_MAX_DEG, CYCLIC_MAX_DEG, normalised_inputs

ACTUATOR_AZIMUTHS_RAD = (0.0, -2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0)


def _table_gains() -> tuple[float, float]:
    """Collective gain k_a [in] and tilt gain k_t [in] as the linear terms of Table 1 give them."""
    _, matrix = linear_part()
    k_a = float(np.mean(matrix[:, 0]))
    # Each actuator's (b, c) gains are k_t·(sin φ_j, cos φ_j): k_t is their common length.
    k_t = float(np.mean(np.hypot(matrix[:, 1], matrix[:, 2])))
    return k_a, k_t


@dataclass(frozen=True)
class RigidSwashPlate:
    """Rigid plate, three actuators 120° apart. Lengths [in], angles [rad]."""

    collective_max_rad: float = math.radians(COLLECTIVE_MAX_DEG)
    tilt_max_rad: float = math.radians(CYCLIC_MAX_DEG)
    horn_radius_in: float = field(default=float("nan"))
    actuator_radius_in: float = field(default=float("nan"))

    def __post_init__(self) -> None:
        k_a, k_t = _table_gains()
        if math.isnan(self.horn_radius_in):
            object.__setattr__(self, "horn_radius_in", -k_a / self.collective_max_rad)
        if math.isnan(self.actuator_radius_in):
            object.__setattr__(self, "actuator_radius_in", k_t / self.tilt_max_rad)

    def displacements(self, collective_deg: float, cyclic1_deg: float,
                      cyclic2_deg: float) -> np.ndarray:
        """Settings [deg] → actuator displacements L_1..3 [in] of the rigid plate."""
        a, b, c = normalised_inputs(collective_deg, cyclic1_deg, cyclic2_deg)
        shift = -self.horn_radius_in * math.sin(self.collective_max_rad * a)
        tilt = self.tilt_max_rad * math.hypot(b, c)
        tilt_azimuth = math.atan2(b, c)
        return np.array([shift + self.actuator_radius_in * math.sin(tilt)
                         * math.cos(phi - tilt_azimuth) for phi in ACTUATOR_AZIMUTHS_RAD])
