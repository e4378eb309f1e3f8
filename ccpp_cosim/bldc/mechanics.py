"""Shaft mechanics, eq. 23 with friction: J dω/dt = T_e − T_load − T_friction (compiled).

Friction T_f = B·ω + T_c·sign(ω); at standstill static friction holds the shaft up to T_c.
"""

from __future__ import annotations

import math

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.layout import P_B, P_J, P_LOCK, P_TC


@kernel
def friction_torque(omega: float, drive_torque: float, p) -> float:
    """Friction torque [N.m] at speed ``omega`` [rad/s]; ``drive_torque`` = T_e − T_load [N.m]."""
    if omega > 0.0:
        return p[P_B] * omega + p[P_TC]
    if omega < 0.0:
        return p[P_B] * omega - p[P_TC]
    tc = p[P_TC]
    return tc if drive_torque > tc else (-tc if drive_torque < -tc else drive_torque)


@kernel
def acceleration(omega: float, t_e: float, t_load: float, p) -> tuple[float, float]:
    """(dω/dt [rad/s2], friction torque [N.m]); zero acceleration when the rotor is locked."""
    if p[P_LOCK] != 0.0:
        return 0.0, 0.0
    drive = t_e - t_load
    t_f = friction_torque(omega, drive, p)
    return (drive - t_f) / p[P_J], t_f


@kernel
def static_friction_holds(t_e: float, t_load: float, p) -> bool:
    """True if static friction T_c can hold the shaft against T_e − T_load [N.m]."""
    drive = t_e - t_load
    return -p[P_TC] <= drive <= p[P_TC]


@kernel
def stick(omega_before: float, omega_after: float, t_e: float, t_load: float, p,
          reached_zero: bool = False) -> float:
    """Speed after a step: zero if it crossed zero, or the step was cut to end where it reaches
    zero (``reached_zero``), and static friction can hold the shaft there."""
    if reached_zero or omega_before * omega_after < 0.0 or omega_after == 0.0:
        if static_friction_holds(t_e, t_load, p):
            return 0.0
    return omega_after


@kernel
def time_to_stop(omega: float, omega_rate: float, p) -> float:
    """Time [s] until a shaft decelerating at ``omega_rate`` [rad/s2] from ``omega`` [rad/s]
    reaches zero at that rate, when Coulomb friction could then hold it (inf otherwise)."""
    if p[P_TC] > 0.0 and omega * omega_rate < 0.0:
        return -omega / omega_rate
    return math.inf
