"""Forces per unit span of a blade section from its velocities and pitch (thesis eqs. 2.20–2.23).

With W = √(u_t² + U²) the relative speed, φ = atan2(U, |u_t|) the inflow angle and
α = θ − φ the angle of attack,

    f_x = ½ρcW (C_l |u_t| − C_d U) = q (C_l cos φ − C_d sin φ)      along +x (thrust)
    f_q = ½ρcW (C_l U + C_d |u_t|) = q (C_l sin φ + C_d cos φ)      opposing the rotation

Negative shaft speed is the reflection t → −t of the section frame: the same section met
trailing edge first at pitch −θ; f_q then acts along +t.

The arithmetic is split so that the loops over many sections (:mod:`elements`, :mod:`inflow`)
compute what does not change from section to section once per call (:func:`fluid_factors`): :func:`section_forces` is
:func:`section_forces_at` with those quantities (|Ω|, ρ/μ, 1/a, ½ρ) computed for one section,
so both give the same result bit for bit. Re = (W c)·(ρ/μ) and M = W·(1/a).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim.propeller.airfoil import (qprop_coefficients_and_slopes,
                                          qprop_coefficients_inline)


@njit(cache=True, inline="always")
def fluid_factors(density: float, viscosity: float,
                  speed_of_sound: float) -> tuple[float, float, float]:
    """(ρ/μ [s/m2], 1/a [s/m], ½ρ [kg/m3]): what :func:`section_forces_at` takes of the fluid,
    computed once per loop over sections."""
    return density / viscosity, 1.0 / speed_of_sound, 0.5 * density


@njit(cache=True, inline="always")
def section_forces_at(forward: bool, speed_t: float, chord: float, v_through: float,
                      local_pitch: float, density_per_viscosity: float,
                      inverse_sound_speed: float, half_density: float,
                      airfoil: np.ndarray) -> tuple[float, float]:
    """:func:`section_forces` from quantities a loop computes once: ``forward`` = (Ω ≥ 0),
    ``speed_t`` = |Ω| r [m/s], ``local_pitch`` θ [rad] (before the reflection for Ω < 0),
    ``density_per_viscosity`` ρ/μ [s/m2], ``inverse_sound_speed`` 1/a [s/m], ``half_density``
    ½ρ [kg/m3]."""
    return section_forces_at_angle(forward, speed_t, chord, v_through, local_pitch,
                                   math.atan2(v_through, speed_t), density_per_viscosity,
                                   inverse_sound_speed, half_density, airfoil)


@njit(cache=True, inline="always")
def section_forces_at_angle(forward: bool, speed_t: float, chord: float, v_through: float,
                            local_pitch: float, phi: float, density_per_viscosity: float,
                            inverse_sound_speed: float, half_density: float,
                            airfoil: np.ndarray) -> tuple[float, float]:
    """:func:`section_forces_at` with the inflow angle ``phi`` = φ [rad] given (by a caller
    that knows it, e.g. the inflow solve, whose unknown it is; else atan2(U, |Ω| r))."""
    w = math.sqrt(speed_t * speed_t + v_through * v_through)
    alpha = (local_pitch if forward else -local_pitch) - phi
    cl, cd = qprop_coefficients_inline(alpha, w * chord * density_per_viscosity,
                                       w * inverse_sound_speed, airfoil)
    half_rho_c_w = half_density * chord * w
    f_x = half_rho_c_w * (cl * speed_t - cd * v_through)
    f_q = half_rho_c_w * (cl * v_through + cd * speed_t)
    return f_x, (-f_q if forward else f_q)


@njit(cache=True)
def section_forces(omega: float, r: float, chord: float, v_through: float, pitch: float,
                   density: float, viscosity: float, speed_of_sound: float,
                   airfoil: np.ndarray) -> tuple[float, float]:
    """(f_x, f_t) [N/m]: force per unit span of one blade along +x and along the direction of
    positive rotation, for shaft speed ``omega`` [rad/s] (any sign), radius ``r`` [m], ``chord``
    [m], axial through-flow ``v_through`` = V + v [m/s], local ``pitch`` [rad], fluid
    ``density`` [kg/m3], ``viscosity`` [Pa.s], ``speed_of_sound`` [m/s], QPROP ``airfoil``
    coefficients (:attr:`QpropAirfoil.params`)."""
    density_per_viscosity, inverse_sound_speed, half_density = fluid_factors(
        density, viscosity, speed_of_sound)
    return section_forces_at(omega >= 0.0, abs(omega) * r, chord, v_through, pitch,
                             density_per_viscosity, inverse_sound_speed, half_density, airfoil)


@njit(cache=True, inline="always")
def section_forces_and_slopes_at(forward: bool, speed_t: float, chord: float,
                                 v_through: float, local_pitch: float,
                                 density_per_viscosity: float, inverse_sound_speed: float,
                                 half_density: float, airfoil: np.ndarray) -> tuple:
    """(f_x, f_t, ∂f_x/∂U, ∂f_t/∂U) [N/m, N/m, N.s/m2, N.s/m2]: :func:`section_forces_at`
    for a QPROP section (not a table) and the forces' derivatives with respect to the axial
    through-flow U = ``v_through``, by the chain rule: ∂α/∂U = −|u_t|/W², ∂ln W/∂U = U/W²
    (:func:`ccpp_cosim.propeller.airfoil.qprop_coefficients_and_slopes`)."""
    w = math.sqrt(speed_t * speed_t + v_through * v_through)
    alpha = (local_pitch if forward else -local_pitch) - math.atan2(v_through, speed_t)
    cl, cd, dcl_dalpha, dcl_dlog_w, dcd_dalpha, dcd_dlog_w = qprop_coefficients_and_slopes(
        alpha, w * chord * density_per_viscosity, w * inverse_sound_speed, airfoil)
    half_rho_c_w = half_density * chord * w
    axial = cl * speed_t - cd * v_through
    quadrature = cl * v_through + cd * speed_t
    f_x = half_rho_c_w * axial
    f_q = half_rho_c_w * quadrature
    if w == 0.0:
        return f_x, (-f_q if forward else f_q), 0.0, 0.0
    inverse_w_sq = 1.0 / (w * w)
    dalpha, dlog_w = -speed_t * inverse_w_sq, v_through * inverse_w_sq
    dcl = dcl_dalpha * dalpha + dcl_dlog_w * dlog_w
    dcd = dcd_dalpha * dalpha + dcd_dlog_w * dlog_w
    df_x = half_rho_c_w * (axial * dlog_w + dcl * speed_t - dcd * v_through - cd)
    df_q = half_rho_c_w * (quadrature * dlog_w + dcl * v_through + cl + dcd * speed_t)
    if forward:
        return f_x, -f_q, df_x, -df_q
    return f_x, f_q, df_x, df_q
