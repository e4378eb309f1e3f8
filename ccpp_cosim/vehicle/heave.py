"""Vertical motion of a rigid vehicle: m dv/dt = F − m g − c v, dz/dt = v, with a ground at z = 0.

Integrated exactly for a thrust F held over the step. The ground is inelastic: a vehicle that
reaches z = 0 moving down stops there, and one resting on it stays until F exceeds m g.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)


@dataclass(frozen=True)
class HeaveState:
    """Altitude ``z`` [m] (up positive, ground at 0), climb rate ``v`` [m/s], ``on_ground``."""

    z: float
    v: float
    on_ground: bool


@njit(cache=True)
def heave_step(z: float, v: float, on_ground: bool, thrust: float, mass: float, gravity: float,
               drag: float, dt: float) -> tuple[float, float, bool, float]:
    """:func:`advance_heave` on the state's parts: (z [m], v [m/s], on_ground) after ``dt`` [s]
    and the mean acceleration [m/s2]."""
    net = thrust - mass * gravity
    if on_ground and net <= 0.0:
        return 0.0, 0.0, True, 0.0
    a0 = net / mass
    if drag > 0.0:
        rate = drag / mass
        decay = math.exp(-rate * dt)
        v_end = a0 / rate + (v - a0 / rate) * decay
        z_end = z + a0 / rate * dt + (v - a0 / rate) * (1.0 - decay) / rate
    else:
        v_end = v + a0 * dt
        z_end = z + v * dt + 0.5 * a0 * dt * dt
    if z_end <= 0.0:
        return 0.0, 0.0, True, (0.0 - v) / dt
    return z_end, v_end, False, (v_end - v) / dt


def advance_heave(state: HeaveState, thrust: float, mass: float, gravity: float, drag: float,
                  dt: float) -> tuple[HeaveState, float]:
    """The state after ``dt`` [s] under total thrust ``thrust`` [N] and linear drag coefficient
    ``drag`` [N.s/m] on a vehicle of ``mass`` [kg]; also the mean acceleration [m/s2]."""
    z, v, on_ground, a = heave_step(float(state.z), float(state.v), bool(state.on_ground),
                                    float(thrust), float(mass), float(gravity), float(drag),
                                    float(dt))
    return HeaveState(z, v, on_ground), a
