"""Average-value model: the same motor and drive as an equivalent DC machine (compiled kernel).

Two phases in series on their flat tops, no commutation ripple:

    2L di/dt = u_line − 2R i − ke ω,   T_e = kt i,   J dω/dt = T_e − T_load − T_friction

State: equivalent current i [A] (positive-sense: positive i gives positive torque), ω [rad/s],
θm [rad], amplifier integrator, energy accumulators. Enabled: u_line = direction · d · V_bus with
the same amplifier as the switching model (measured current direction·i). Disabled: all switches
open, the current freewheels against the bus through two diodes (u_line = −V_bus·sign i) until it
reaches zero (the substep ends there); it flows again only if the back-EMF exceeds the bus
(|ke ω| > V_bus, rectification). RK4 at ``dt_average``.

Bus power: u_line·i less the commutation energy the diodes return to the bus
(:func:`commutation_return_power`), so that the energy balance closes and the bus current and
efficiency are the switching model's (fmus/bldc/README.md, "Energy").
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.amplifier import amplifier_duty
from ccpp_cosim.bldc.commutation import sector_of_angle, time_since_edge, wrap_angle
from ccpp_cosim.bldc.hall import record_edge
from ccpp_cosim.bldc.layout import (
    P_KE, P_KT, P_L, P_LOCK, P_PP, P_R, P_VBUS, U_DIR, U_ENABLE, U_TLOAD, U_VREF,
    X_E_CU, X_E_FRIC, X_E_IN, X_E_LOAD, X_IA, X_INT, X_OMEGA, X_THETA, X_TIME)
from ccpp_cosim.bldc.mechanics import acceleration, stick, time_to_stop
from ccpp_cosim.bldc.phases import reduced_outputs


@kernel
def _line_voltage(i: float, x_int: float, p, u, diode_u: float) -> tuple[float, float, float, bool]:
    """(u_line [V], duty [1], integrator rate [1/s], conducting)."""
    if u[U_ENABLE] != 0.0:
        direction = 1.0 if u[U_DIR] > 0.0 else -1.0
        duty, rate = amplifier_duty(x_int, direction * i, u[U_VREF], p)
        return direction * duty * p[P_VBUS], duty, rate, True
    return diode_u, 0.0, 0.0, diode_u != 0.0


@kernel
def _diode_voltage(x, p) -> float:
    """Line voltage the freewheel diodes impose with all switches open (0: no conduction)."""
    v_bus = p[P_VBUS]
    i = x[X_IA]
    if i > 0.0:
        return -v_bus
    if i < 0.0:
        return v_bus
    emf = p[P_KE] * x[X_OMEGA]
    if emf > v_bus:
        return v_bus
    if emf < -v_bus:
        return -v_bus
    return 0.0


@kernel
def commutation_drop_rate(i_torque: float, omega_fwd: float, duty: float, p) -> float:
    """Mean rate [A/s] at which the six-step commutations pull the torque current down.

    At each of the 6·p commutations per revolution the off-going phase freewheels through the
    diode to the opposite rail while the on-coming phase builds up; with R neglected over that
    short interval and the back-EMFs at their flat-top values E = ke·ω/2, the current of the phase
    that keeps conducting (the torque current) jumps by φ·I relative to two-phase conduction,
    alternating between the two kinds of commutation of this bridge (PWM leg at d·V_bus):

        off-going phase on the − rail:  φ = (2dV − V − 4E)/(2V − dV + 2E) − 3(dV − 2E)/(2(2V − dV + 2E))
        off-going phase on the + rail:  φ = (dV − 4E)/(dV + 2E) − 3(dV − 2E)/(2(dV + 2E))

    (both −1/2 in steady state: the dip the switching model shows). The current then recovers
    along a sawtooth, so the jump is taken on the peak I = i/(1 + φ/2) of a current whose mean
    is i. Only while motoring forward (i_torque > 0, omega_fwd > 0); zero otherwise."""
    if i_torque <= 0.0 or omega_fwd <= 0.0:
        return 0.0
    v_bus = p[P_VBUS]
    dv = duty * v_bus
    e = 0.5 * p[P_KE] * omega_fwd
    surplus = dv - 2.0 * e
    low_side = 2.0 * v_bus - dv + 2.0 * e
    high_side = dv + 2.0 * e
    phi_low = (2.0 * dv - v_bus - 4.0 * e - 1.5 * surplus) / low_side
    phi_high = (dv - 4.0 * e - 1.5 * surplus) / high_side
    phi = min(max(0.5 * (phi_low + phi_high), -1.0), 0.0)
    per_commutation = phi * i_torque / (1.0 + 0.5 * phi)
    commutations_per_second = 3.0 * p[P_PP] * omega_fwd / math.pi
    return per_commutation * commutations_per_second


@kernel
def commutation_return_power(i: float, drop: float, p) -> float:
    """Mean power [W] the commutations send back into the bus (≤ 0: drawn negatively), at
    equivalent current ``i`` [A] and commutation drop rate ``drop`` [A/s] (the signed term of
    di/dt, :func:`commutation_drop_rate`).

    The drop is the current the off-going phase carries out of the conducting pair at each
    commutation: it runs on through the freewheel diode of the opposite rail (a phase leaving
    the − rail into the + rail, and the reverse), against the bus voltage, until it has died.
    In the switching model this is the negative V_bus·i_k of that phase in the bus power; there
    is no other loss at commutation (ideal switches and diodes). The pair's magnetic energy L·i²
    falls at −2L·i·drop on that account, and the bus takes it back."""
    return 2.0 * p[P_L] * i * drop


@kernel
def _rates(i: float, omega: float, x_int: float, p, u, diode_u: float):
    """Right-hand side at (i [A], ω [rad/s], integrator [1]): returns
    ((di/dt, dω/dt, dθ/dt, d x_int/dt, P_in, P_copper, P_load, P_friction), (T_e, u_line, duty,
    conducting, P_in)); P_in [W] is the power from the bus: u_line·i less what the commutations
    return to it."""
    r2 = 2.0 * p[P_R]
    t_e = p[P_KT] * i
    t_load = u[U_TLOAD]
    u_line, duty, rate, conducting = _line_voltage(i, x_int, p, u, diode_u)
    accel, t_f = acceleration(omega, t_e, t_load, p)
    if conducting:
        di = (u_line - r2 * i - p[P_KE] * omega) / (2.0 * p[P_L])
        p_in = u_line * i
        if u[U_ENABLE] != 0.0:
            direction = 1.0 if u[U_DIR] > 0.0 else -1.0
            drop = direction * commutation_drop_rate(direction * i, direction * omega, duty, p)
            di += drop
            p_in += commutation_return_power(i, drop, p)
    else:
        di = 0.0
        p_in = 0.0
    dtheta = 0.0 if p[P_LOCK] != 0.0 else omega
    return ((di, accel, dtheta, rate, p_in, r2 * i * i, t_load * omega, t_f * omega),
            (t_e, u_line, duty, conducting, p_in))


@kernel
def advance_average(x, p, u, t0: float, dt: float, h_max: float, y) -> None:
    """Advance state ``x`` from ``t0`` over ``dt`` [s] in RK4 steps ≤ ``h_max``; write ``y``."""
    pp = p[P_PP]
    if u[U_ENABLE] == 0.0:
        x[X_INT] = 0.0
    i = x[X_IA]
    w = x[X_OMEGA]
    th = x[X_THETA]
    xi = x[X_INT]
    energies = np.zeros(4)
    t = t0
    t_end = t0 + dt
    sector = sector_of_angle(pp * th)
    while t_end - t > 1e-12 * max(1.0, abs(t_end)):
        h = min(h_max, t_end - t)
        if u[U_ENABLE] != 0.0:
            diode_u = 0.0
        else:
            x[X_IA] = i
            x[X_OMEGA] = w
            diode_u = _diode_voltage(x, p)
        k1 = _rates(i, w, xi, p, u, diode_u)[0]
        if diode_u != 0.0 and i * k1[0] < 0.0 and -i / k1[0] < h:
            # end just past the diode's turn-off, as the switching model does: stepping over
            # it would drive the current through zero against the bus and then drop it
            h = max(-i / k1[0] * (1.0 + 1e-3), 1e-12)
        t_stop = time_to_stop(w, k1[1], p)
        stops = t_stop <= h
        if stops:  # Coulomb friction brings the shaft to rest within the substep: end there
            h = max(t_stop, 1e-12)
        k2 = _rates(i + 0.5 * h * k1[0], w + 0.5 * h * k1[1], xi + 0.5 * h * k1[3], p, u,
                    diode_u)[0]
        k3 = _rates(i + 0.5 * h * k2[0], w + 0.5 * h * k2[1], xi + 0.5 * h * k2[3], p, u,
                    diode_u)[0]
        k4, extra = _rates(i + h * k3[0], w + h * k3[1], xi + h * k3[3], p, u, diode_u)
        sixth = h / 6.0
        omega_before = w
        i += sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        w += sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        th += sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        xi += sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        for j in range(4):
            energies[j] += sixth * (k1[4 + j] + 2.0 * k2[4 + j] + 2.0 * k3[4 + j] + k4[4 + j])
        if diode_u != 0.0 and i * diode_u > 0.0:
            i = 0.0
        w = stick(omega_before, w, extra[0], u[U_TLOAD], p, stops)
        th = wrap_angle(th)
        xi = min(max(xi, -1.0), 1.0)
        new_sector = sector_of_angle(pp * th)
        if new_sector != sector:
            record_edge(x, sector, new_sector, t + h - time_since_edge(pp * th, pp * w, h))
            sector = new_sector
        t += h
    x[X_IA] = i
    x[X_OMEGA] = w
    x[X_THETA] = th
    x[X_INT] = xi
    x[X_E_IN] += energies[0]
    x[X_E_CU] += energies[1]
    x[X_E_LOAD] += energies[2]
    x[X_E_FRIC] += energies[3]
    x[X_TIME] = t_end
    average_outputs(x, p, u, y)


@kernel
def average_outputs(x, p, u, y) -> None:
    """Outputs ``y`` consistent with state ``x`` and inputs ``u``."""
    diode_u = 0.0 if u[U_ENABLE] != 0.0 else _diode_voltage(x, p)
    t_e, u_line, duty, conducting, p_bus = _rates(x[X_IA], x[X_OMEGA], x[X_INT], p, u,
                                                  diode_u)[1]
    reduced_outputs(x, p, x[X_IA], u_line, conducting, duty, t_e, p_bus, y)
