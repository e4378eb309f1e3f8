"""A rotor's steady thrust against shaft speed and collective pitch, from the propeller model.

The vehicle's flight controller needs the inverse of the rotor: the speed that gives a thrust at
fixed pitch (the thesis's F = k_n ω², eq. 4.2, with k_n taken from the propeller model at the
nominal operating point), and the pitch that gives a thrust at constant speed (a table of the
propeller model's revolution-averaged thrust over the pitch range, inverted by interpolation).
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller.model import Propeller

#: Pitch spacing of the thrust table [deg].
PITCH_TABLE_STEP = 0.5


class RotorThrustMap:
    """Thrust of one rotor of the propeller preset ``rotor`` (with section ``airfoil``) at zero
    advance speed; ``pitch_min``..``pitch_max`` [deg] the pitch range of the table."""

    def __init__(self, rotor: int, airfoil: int, pitch_min: float, pitch_max: float,
                 omega_table: float) -> None:
        self._propeller = Propeller(rotor=rotor, airfoil=airfoil, pitch_input=1)
        self._propeller.initialize(0.0)
        self.omega_table = omega_table
        n = max(2, int(round((pitch_max - pitch_min) / PITCH_TABLE_STEP)) + 1)
        self.pitch = np.linspace(pitch_min, pitch_max, n)
        self.thrust = np.array([self.thrust_at(omega_table, p) for p in self.pitch])
        if not np.all(np.diff(self.thrust) > 0):
            raise ModelError(f"the rotor's thrust does not rise monotonically with pitch over "
                             f"[{pitch_min}, {pitch_max}] deg at {omega_table:.6g} rad/s; "
                             f"narrow pitch_min/pitch_max")

    def thrust_at(self, omega: float, pitch: float) -> float:
        """Revolution-averaged thrust [N] at ``omega`` [rad/s] and collective ``pitch`` [deg]."""
        prop = self._propeller
        prop.omega, prop.collective = float(omega), float(pitch)
        prop.step(0.0, 1e-3)
        return float(prop.thrust_mean)

    def k_n(self, pitch: float) -> float:
        """Thrust factor k_n = F/ω² [N.s2/rad2] at fixed ``pitch`` [deg] (thesis eq. 4.2)."""
        return self.thrust_at(self.omega_table, pitch) / self.omega_table ** 2

    def pitch_for_thrust(self, thrust: float) -> float:
        """Pitch [deg] giving ``thrust`` [N] at the table speed, clipped to the pitch range."""
        return float(np.interp(thrust, self.thrust, self.pitch))

    @staticmethod
    def speed_for_thrust(thrust: float, k_n: float) -> float:
        """Speed [rad/s] for ``thrust`` [N] by F = k_n ω² (0 for no thrust)."""
        return math.sqrt(max(thrust, 0.0) / k_n)
