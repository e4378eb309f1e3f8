"""Forces per unit span of a blade section from its velocities and pitch (thesis eqs. 2.20–2.23).

With W = √(u_t² + U²) the relative speed, φ = atan2(U, |u_t|) the inflow angle and
α = θ − φ the angle of attack,

    f_x = ½ρcW (C_l |u_t| − C_d U) = q (C_l cos φ − C_d sin φ)      along +x (thrust)
    f_q = ½ρcW (C_l U + C_d |u_t|) = q (C_l sin φ + C_d cos φ)      opposing the rotation

Negative shaft speed is the reflection t → −t of the section frame: the same section met
trailing edge first at pitch −θ; f_q then acts along +t.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim.propeller.airfoil import qprop_coefficients


@njit(cache=True)
def section_forces(omega: float, r: float, chord: float, v_through: float, pitch: float,
                   density: float, viscosity: float, speed_of_sound: float,
                   airfoil: np.ndarray) -> tuple[float, float]:
    """(f_x, f_t) [N/m]: force per unit span of one blade along +x and along the direction of
    positive rotation, for shaft speed ``omega`` [rad/s] (any sign), radius ``r`` [m], ``chord``
    [m], axial through-flow ``v_through`` = V + v [m/s], local ``pitch`` [rad], fluid
    ``density`` [kg/m3], ``viscosity`` [Pa.s], ``speed_of_sound`` [m/s], QPROP ``airfoil``
    coefficients (:attr:`QpropAirfoil.params`)."""
    speed_t = abs(omega) * r
    w = math.sqrt(speed_t * speed_t + v_through * v_through)
    alpha = (pitch if omega >= 0.0 else -pitch) - math.atan2(v_through, speed_t)
    cl, cd = qprop_coefficients(alpha, density * w * chord / viscosity, w / speed_of_sound,
                                airfoil)
    half_rho_c_w = 0.5 * density * chord * w
    f_x = half_rho_c_w * (cl * speed_t - cd * v_through)
    f_q = half_rho_c_w * (cl * v_through + cd * speed_t)
    return f_x, (-f_q if omega >= 0.0 else f_q)
