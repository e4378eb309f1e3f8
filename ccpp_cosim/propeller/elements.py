"""Blade-element forces summed into rotor loads, vectorised over (azimuth points × stations).

A section at radius r on a blade at azimuth ψ moves at u_t = Ω r along e_t (the direction of
positive rotation) and sees the axial through-flow U = V + v(r, ψ). With W = √(u_t² + U²),
q = ½ρW²c and φ the inflow angle, its forces per unit span are (thesis eqs. 2.22–2.23)

    f_x = q (C_l cos φ − C_d sin φ)         along +x (thrust)
    f_q = q (C_l sin φ + C_d cos φ)         opposing the rotation

Resolved in the hull frame (see :mod:`ccpp_cosim.propeller.geometry` for the axes), with
e_r = cos ψ e_y + sin ψ e_z and e_t = −sin ψ e_y + cos ψ e_z, the in-plane force f_t e_t
(f_t = −f_q for positive rotation) and the thrust acting at r e_r give

    thrust = Σ f_x dr,   force_y = −Σ f_t sin ψ dr,   force_z = Σ f_t cos ψ dr,
    torque = −Σ r f_t dr (the load on the motor, positive opposing positive rotation),
    moment_y = Σ r f_x sin ψ dr,   moment_z = −Σ r f_x cos ψ dr,   power = torque · Ω.

Radial forces are neglected (no radial flow in blade-element theory).

Rake ε (the blade's generator line tilted aft by ε, ITTC's rake angle: the section at radius r
sits at x = −r tan ε): each section's force normal to the span, f_x above, acts along
n = cos ε e_x + sin ε e_r at r e_r − r tan ε e_x. So, to first order in ε (the section sees the
same flow; its span dr/cos ε against the normal velocity U cos ε, second order, is left out),

    thrust = cos ε Σ f_x dr,    force_y/z gain sin ε Σ f_x dr (cos ψ, sin ψ),
    hub moment = Σ [−(r/cos ε) f_x e_t + r tan ε f_t e_r] dr,

i.e. rake turns part of each blade's thrust outward, and a once-per-revolution unbalance of the
blade thrusts (cyclic) becomes a side force towards the most loaded blade. With ε = 0 (the
presets) every sum is the unraked one bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccpp_cosim.propeller.geometry import Rotor
from ccpp_cosim.propeller.inflow import InflowState
from ccpp_cosim.propeller.sections import (fluid_factors, section_forces_and_slopes_at,
                                           section_forces_at)


@dataclass(frozen=True)
class Loads:
    """Propeller loads on the hull at the hub centre (hull axes, see geometry).

    ``thrust``, ``force_y``, ``force_z`` [N]; ``torque`` [N.m] shaft load torque, positive opposing
    positive rotation; ``moment_y``, ``moment_z`` [N.m] hub moments; ``power`` [W] = torque·ω,
    shaft power absorbed by the propeller.
    """

    thrust: float
    force_y: float
    force_z: float
    torque: float
    moment_y: float
    moment_z: float
    power: float


@njit(cache=True, inline="always")
def _add_blade(sums: np.ndarray, omega: float, v_axial: float, cos_psi: float, sin_psi: float,
               blade_pitch: float, r: np.ndarray, chord: np.ndarray, twist: np.ndarray,
               radius: float, v_axisymmetric: np.ndarray, v_cos: float, v_sin: float,
               density: float, viscosity: float, speed_of_sound: float,
               airfoil: np.ndarray, rake: np.ndarray) -> None:
    """Add one blade position's (f_x, −f_t sin ψ, f_t cos ψ, −r f_t, r f_x sin ψ, −r f_x cos ψ),
    summed over the stations, to ``sums`` [N/m, N] (each section as by
    :func:`ccpp_cosim.propeller.sections.section_forces`, bit for bit); ``rake`` = (cos ε,
    sin ε) resolves them for a raked blade (module docstring; (1, 0): unraked)."""
    harmonic = (v_cos * cos_psi + v_sin * sin_psi) / radius
    forward, speed = omega >= 0.0, abs(omega)
    density_per_viscosity, inverse_sound_speed, half_density = fluid_factors(
        density, viscosity, speed_of_sound)
    fx_sum = ft_sum = fx_moment = ft_moment = 0.0
    for k in range(r.size):
        v_through = v_axial + v_axisymmetric[k] + harmonic * r[k]
        f_x, f_t = section_forces_at(forward, speed * r[k], chord[k], v_through,
                                     blade_pitch + twist[k], density_per_viscosity,
                                     inverse_sound_speed, half_density, airfoil)
        fx_sum += f_x
        ft_sum += f_t
        fx_moment += r[k] * f_x
        ft_moment += r[k] * f_t
    _resolve(sums, fx_sum, ft_sum, fx_moment, ft_moment, cos_psi, sin_psi, rake)


@njit(cache=True, inline="always")
def _resolve(sums: np.ndarray, fx_sum: float, ft_sum: float, fx_moment: float,
             ft_moment: float, cos_psi: float, sin_psi: float, rake: np.ndarray) -> None:
    """Add a blade position's Σ f_x, Σ f_t, Σ r f_x, Σ r f_t, resolved in the hull axes (and
    for rake), to the six load sums."""
    if rake[1] == 0.0:
        sums[0] += fx_sum
        sums[1] -= ft_sum * sin_psi
        sums[2] += ft_sum * cos_psi
        sums[3] -= ft_moment
        sums[4] += fx_moment * sin_psi
        sums[5] -= fx_moment * cos_psi
        return
    cos_rake, sin_rake = rake[0], rake[1]
    radial = sin_rake * fx_sum                       # outward: the tilted normal force
    tangential_moment = fx_moment / cos_rake         # −(r/cos ε) f_x along e_t
    radial_moment = sin_rake / cos_rake * ft_moment  # r tan ε f_t along e_r
    sums[0] += cos_rake * fx_sum
    sums[1] += radial * cos_psi - ft_sum * sin_psi
    sums[2] += radial * sin_psi + ft_sum * cos_psi
    sums[3] -= ft_moment
    sums[4] += tangential_moment * sin_psi + radial_moment * cos_psi
    sums[5] += radial_moment * sin_psi - tangential_moment * cos_psi


@njit(cache=True)
def _sum_blades(omega: float, v_axial: float, azimuth: np.ndarray, blade_pitch: np.ndarray,
                r: np.ndarray, chord: np.ndarray, twist: np.ndarray, radius: float,
                v_axisymmetric: np.ndarray, v_cos: float, v_sin: float, density: float,
                viscosity: float, speed_of_sound: float, airfoil: np.ndarray,
                rake: np.ndarray) -> np.ndarray:
    """Sums of :func:`_add_blade` over blades at ``azimuth`` with pitch ``blade_pitch``."""
    sums = np.zeros(6)
    for i in range(azimuth.size):
        _add_blade(sums, omega, v_axial, math.cos(azimuth[i]), math.sin(azimuth[i]),
                   blade_pitch[i], r, chord, twist, radius, v_axisymmetric, v_cos, v_sin,
                   density, viscosity, speed_of_sound, airfoil, rake)
    return sums


@njit(cache=True)
def _sum_revolution(omega: float, v_axial: float, collective: float, cyclic1: float,
                    cyclic2: float, azimuth: np.ndarray, r: np.ndarray, chord: np.ndarray,
                    twist: np.ndarray, radius: float, v_axisymmetric: np.ndarray, v_cos: float,
                    v_sin: float, density: float, viscosity: float, speed_of_sound: float,
                    airfoil: np.ndarray, rake: np.ndarray) -> np.ndarray:
    """Sums of :func:`_add_blade` over blade positions ``azimuth`` with eq. (1) pitch."""
    sums = np.zeros(6)
    for i in range(azimuth.size):
        cos_psi, sin_psi = math.cos(azimuth[i]), math.sin(azimuth[i])
        _add_blade(sums, omega, v_axial, cos_psi, sin_psi,
                   collective + cyclic1 * cos_psi + cyclic2 * sin_psi, r, chord, twist, radius,
                   v_axisymmetric, v_cos, v_sin, density, viscosity, speed_of_sound, airfoil,
                   rake)
    return sums


@njit(cache=True)
def _sum_revolution_and_slopes(omega: float, v_axial: float, collective: float, cyclic1: float,
                               cyclic2: float, azimuth: np.ndarray, r: np.ndarray,
                               chord: np.ndarray, twist: np.ndarray, radius: float,
                               v_axisymmetric: np.ndarray, v_cos: float, v_sin: float,
                               density: float, viscosity: float, speed_of_sound: float,
                               airfoil: np.ndarray, rake: np.ndarray) -> tuple:
    """:func:`_sum_revolution` (the same sums, bit for bit) for a QPROP section, and their
    derivatives with respect to the harmonic inflow: ``slopes[0]`` ∂/∂v_cos, ``slopes[1]``
    ∂/∂v_sin, each section's through-flow moving by (r/R) cos ψ and (r/R) sin ψ."""
    sums = np.zeros(6)
    slopes = np.zeros((2, 6))
    forward, speed = omega >= 0.0, abs(omega)
    density_per_viscosity, inverse_sound_speed, half_density = fluid_factors(
        density, viscosity, speed_of_sound)
    for i in range(azimuth.size):
        cos_psi, sin_psi = math.cos(azimuth[i]), math.sin(azimuth[i])
        blade_pitch = collective + cyclic1 * cos_psi + cyclic2 * sin_psi
        harmonic = (v_cos * cos_psi + v_sin * sin_psi) / radius
        fx_sum = ft_sum = fx_moment = ft_moment = 0.0
        dfx_moment = dft_moment = dfx_second = dft_second = 0.0    # Σ r ∂f/∂U, Σ r² ∂f/∂U
        for k in range(r.size):
            v_through = v_axial + v_axisymmetric[k] + harmonic * r[k]
            f_x, f_t, df_x, df_t = section_forces_and_slopes_at(
                forward, speed * r[k], chord[k], v_through, blade_pitch + twist[k],
                density_per_viscosity, inverse_sound_speed, half_density, airfoil)
            fx_sum += f_x
            ft_sum += f_t
            fx_moment += r[k] * f_x
            ft_moment += r[k] * f_t
            r_dfx, r_dft = r[k] * df_x, r[k] * df_t
            dfx_moment += r_dfx
            dft_moment += r_dft
            dfx_second += r[k] * r_dfx
            dft_second += r[k] * r_dft
        _resolve(sums, fx_sum, ft_sum, fx_moment, ft_moment, cos_psi, sin_psi, rake)
        # ∂U/∂v_cos = (r/R) cos ψ, ∂U/∂v_sin = (r/R) sin ψ
        for row, lever in ((0, cos_psi / radius), (1, sin_psi / radius)):
            _resolve(slopes[row], lever * dfx_moment, lever * dft_moment, lever * dfx_second,
                     lever * dft_second, cos_psi, sin_psi, rake)
    return sums, slopes


def _loads(rotor: Rotor, sums: np.ndarray, weight: float, omega: float) -> Loads:
    thrust, force_y, force_z, torque, moment_y, moment_z = (weight * rotor.dr) * sums
    return Loads(float(thrust), float(force_y), float(force_z), float(torque), float(moment_y),
                 float(moment_z), float(torque) * omega)


def summed_loads(rotor: Rotor, omega: float, v_axial: float, azimuth: np.ndarray,
                 blade_pitch: np.ndarray, inflow: InflowState, weight: float) -> Loads:
    """Loads of blades at ``azimuth`` [rad] with pitch ``blade_pitch`` [rad] at the reference
    station (both shape (n,)), each counted ``weight`` times; ``inflow`` the induced velocity."""
    medium = rotor.medium
    sums = _sum_blades(float(omega), float(v_axial), np.ascontiguousarray(azimuth, dtype=float),
                       np.ascontiguousarray(blade_pitch, dtype=float), rotor.r, rotor.chord_at,
                       rotor.twist_at, rotor.radius, inflow.axisymmetric, float(inflow.v_cos),
                       float(inflow.v_sin), medium.density, medium.viscosity,
                       medium.speed_of_sound, rotor.airfoil_params, rotor.rake_factors)
    return _loads(rotor, sums, weight, float(omega))


def revolution_loads(rotor: Rotor, omega: float, v_axial: float, collective: float,
                     cyclic1: float, cyclic2: float, inflow: InflowState) -> Loads:
    """Loads averaged over the ``rotor.n_azimuth`` blade positions of a revolution, blade pitch
    by eq. (1) from settings [rad]; N_b blades, each position weighted N_b/n_azimuth."""
    medium = rotor.medium
    sums = _sum_revolution(float(omega), float(v_axial), float(collective), float(cyclic1),
                           float(cyclic2), rotor.azimuth_grid, rotor.r, rotor.chord_at,
                           rotor.twist_at, rotor.radius, inflow.axisymmetric,
                           float(inflow.v_cos), float(inflow.v_sin), medium.density,
                           medium.viscosity, medium.speed_of_sound, rotor.airfoil_params,
                           rotor.rake_factors)
    return _loads(rotor, sums, rotor.n_blades / rotor.n_azimuth, float(omega))
