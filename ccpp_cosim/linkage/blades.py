"""Instantaneous blade pitch over the revolution (paper eq. 1).

    θ(ψ) = θColl + θCyc1 · sin(ψ + 90°) + θCyc2 · sin(ψ)

Convention: the azimuth ψ and the shaft angle increase in the direction of rotation from the
reference azimuth at which cyclic 1 acts fully (ψ = 0: θ = θColl + θCyc1; ψ = 90°: θColl + θCyc2).
Blade i (1 … 4) sits at ψ_i = shaft_angle + (i − 1) · 90°, i.e. each blade leads the one before it
by a quarter turn.
"""

from __future__ import annotations

import math

from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)

N_BLADES = 4


@njit(cache=True)
def blade_azimuth(shaft_angle_rad: float, i: int, n_blades: int = N_BLADES) -> float:
    """Azimuth [rad] of blade i + 1 of n at the given shaft angle [rad], wrapped to [0, 2π)."""
    return (shaft_angle_rad + i * 2.0 * math.pi / n_blades) % (2.0 * math.pi)


def blade_azimuths(shaft_angle_rad: float, n_blades: int = N_BLADES) -> list[float]:
    """Azimuth [rad] of blades 1 … n at the given shaft angle [rad], each wrapped to [0, 2π)."""
    return [blade_azimuth(float(shaft_angle_rad), i, n_blades) for i in range(n_blades)]


@njit(cache=True)
def blade_pitch(collective_rad: float, cyclic1_rad: float, cyclic2_rad: float,
                azimuth_rad: float) -> float:
    """Eq. 1: pitch [rad] of the blade at ``azimuth_rad`` for the settings [rad]."""
    return (collective_rad + cyclic1_rad * math.sin(azimuth_rad + math.pi / 2.0)
            + cyclic2_rad * math.sin(azimuth_rad))


def blade_pitches(collective_rad: float, cyclic1_rad: float, cyclic2_rad: float,
                  shaft_angle_rad: float, n_blades: int = N_BLADES) -> list[float]:
    """Eq. 1 for every blade: pitch [rad] of blades 1 … n at the shaft angle [rad]."""
    return [blade_pitch(float(collective_rad), float(cyclic1_rad), float(cyclic2_rad), psi)
            for psi in blade_azimuths(shaft_angle_rad, n_blades)]
