"""The thesis's first-order speed model, eq. 4.1: dω/dt = k_g·(ω_des − ω), k_g = 20 1/s (compiled).

Meaning of the reference in this mode: the speed demand is the no-load speed the voltage-mode
drive would reach at that reference, ω_des = direction · (v_ref / v_ref_full) · V_bus / ke
(0–10 V ↔ 0–99.8 rad/s with the defaults); disabled, ω_des = 0. The speed follows the demand
whatever the load (the thesis's ideal motor); the load only changes the torque the motor is
reported to produce, T_e = J dω/dt + T_load + T_friction (eq. 23 solved for T_e), with the
equivalent current i = T_e / kt and line voltage 2R i + ke ω (no inductive term: the model has no
electrical dynamics, so its stored energy is the kinetic ½Jω² alone). The speed is integrated
exactly per substep; the energies (bus input u_line·i, copper 2R i², load, friction) by Simpson's
rule over each substep on that exact trajectory.
"""

from __future__ import annotations

import math

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.commutation import sector_of_angle, time_since_edge, wrap_angle
from ccpp_cosim.bldc.hall import record_edge
from ccpp_cosim.bldc.layout import (
    P_J, P_KE, P_KG, P_KT, P_LOCK, P_PP, P_R, P_VBUS, P_VFULL, U_DIR, U_ENABLE, U_TLOAD, U_VREF,
    X_E_IN, X_IA, X_OMEGA, X_THETA, X_TIME)
from ccpp_cosim.bldc.mechanics import friction_torque
from ccpp_cosim.bldc.phases import reduced_outputs


@kernel
def speed_demand(p, u) -> float:
    """ω_des [rad/s] from the reference, the direction and the enable input."""
    if u[U_ENABLE] == 0.0 or p[P_LOCK] != 0.0:
        return 0.0
    fraction = min(max(u[U_VREF] / p[P_VFULL], 0.0), 1.0)
    direction = 1.0 if u[U_DIR] > 0.0 else -1.0
    return direction * fraction * p[P_VBUS] / p[P_KE]


@kernel
def _torque(omega: float, omega_des: float, p, u) -> tuple[float, float]:
    """(T_e [N.m], friction torque [N.m]) the speed trajectory needs at ``omega`` [rad/s]."""
    t_load = u[U_TLOAD]
    drive = p[P_J] * (p[P_KG] * (omega_des - omega))
    t_f = friction_torque(omega, drive, p)
    return drive + t_load + t_f, t_f


@kernel
def _powers(omega: float, omega_des: float, p, u) -> tuple[float, float, float, float]:
    """(bus input, copper, load, friction) powers [W] at ``omega`` [rad/s]."""
    t_e, t_f = _torque(omega, omega_des, p, u)
    i_eq = t_e / p[P_KT]
    copper = 2.0 * p[P_R] * i_eq * i_eq
    return (copper + p[P_KE] * omega * i_eq, copper, u[U_TLOAD] * omega, t_f * omega)


@kernel
def advance_first_order(x, p, u, t0: float, dt: float, h_max: float, y) -> None:
    """Advance from ``t0`` over ``dt`` [s] (substeps ≤ ``h_max`` for the Hall edges); write ``y``."""
    k_g = p[P_KG]
    pp = p[P_PP]
    omega_des = speed_demand(p, u)
    t = t0
    t_end = t0 + dt
    sector = sector_of_angle(pp * x[X_THETA])
    while t_end - t > 1e-12 * max(1.0, abs(t_end)):
        h = min(h_max, t_end - t)
        gap = x[X_OMEGA] - omega_des
        decay = math.exp(-k_g * h)
        start = _powers(x[X_OMEGA], omega_des, p, u)
        middle = _powers(omega_des + gap * math.exp(-0.5 * k_g * h), omega_des, p, u)
        x[X_THETA] = wrap_angle(x[X_THETA] + omega_des * h + gap * (1.0 - decay) / k_g)
        x[X_OMEGA] = omega_des + gap * decay
        end = _powers(x[X_OMEGA], omega_des, p, u)
        for j in range(4):  # X_E_IN, X_E_CU, X_E_LOAD, X_E_FRIC
            x[X_E_IN + j] += h / 6.0 * (start[j] + 4.0 * middle[j] + end[j])
        new_sector = sector_of_angle(pp * x[X_THETA])
        if new_sector != sector:
            record_edge(x, sector, new_sector,
                        t + h - time_since_edge(pp * x[X_THETA], pp * x[X_OMEGA], h))
            sector = new_sector
        t += h
    x[X_TIME] = t_end
    first_order_outputs(x, p, u, y)


@kernel
def first_order_outputs(x, p, u, y) -> None:
    """Outputs ``y``: torque and electrical quantities implied by the speed trajectory."""
    omega = x[X_OMEGA]
    t_e = _torque(omega, speed_demand(p, u), p, u)[0]
    i_eq = t_e / p[P_KT]
    x[X_IA] = i_eq
    u_line = 2.0 * p[P_R] * i_eq + p[P_KE] * omega
    duty = min(abs(u_line) / p[P_VBUS], 1.0)
    reduced_outputs(x, p, i_eq, u_line, True, duty, t_e, u_line * i_eq, y)
