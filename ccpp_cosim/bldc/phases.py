"""Phase quantities of the reduced models, rebuilt from the equivalent DC circuit (compiled).

The average-value and first-order modes carry one equivalent current i (positive-sense: torque
kt·i) and the line voltage u_line across the conducting pair. With 120° conduction on the flat
tops, the phases the Hall sector selects carry ±i, the third carries none; their phase voltages
are ±u_line/2 and the open phase shows its own back-EMF. No commutation ripple, by construction.
"""

from __future__ import annotations

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.commutation import emf_shapes, hall_sector, hall_states, phase_pattern, wrap_angle
from ccpp_cosim.bldc.hall import hall_speed
from ccpp_cosim.bldc.layout import (
    P_KE, P_PP, P_VBUS, X_OMEGA, X_THETA, X_TIME, Y_DUTY, Y_EA, Y_HA, Y_HALL_SPEED, Y_IA, Y_IDC,
    Y_PELEC, Y_TE, Y_THETA_E, Y_VA, Y_VN)


@kernel
def reduced_outputs(x, p, i_eq: float, u_line: float, conducting: bool, duty: float,
                    t_e: float, p_bus: float, y) -> None:
    """Write outputs ``y`` from the equivalent current ``i_eq`` [A], line voltage [V] and the
    power ``p_bus`` [W] the drive draws from the bus."""
    theta_e = wrap_angle(p[P_PP] * x[X_THETA])
    shapes = emf_shapes(theta_e)
    sa, sb, sc = phase_pattern(hall_sector(theta_e), 1.0, True)
    signs = (sa, sb, sc)
    half_e = 0.5 * p[P_KE] * x[X_OMEGA]
    for k in range(3):
        e_k = half_e * shapes[k]
        y[Y_EA + k] = e_k
        y[Y_IA + k] = signs[k] * i_eq if conducting else 0.0
        y[Y_VA + k] = 0.5 * signs[k] * u_line if (conducting and signs[k] != 0) else e_k
    ha, hb, hc = hall_states(theta_e)
    y[Y_HA] = ha
    y[Y_HA + 1] = hb
    y[Y_HA + 2] = hc
    y[Y_TE] = t_e
    y[Y_PELEC] = p_bus
    y[Y_IDC] = p_bus / p[P_VBUS]
    y[Y_THETA_E] = theta_e
    y[Y_HALL_SPEED] = hall_speed(x, p, x[X_TIME])
    y[Y_DUTY] = duty
    y[Y_VN] = 0.5 * abs(u_line) if conducting else 0.5 * p[P_VBUS]
