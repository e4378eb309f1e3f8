"""Rotor-position functions of the motor and its Hall commutation (compiled, pure functions).

Conventions (electrical angle θe = p·θm, positive rotation = increasing θe):

- back-EMF shape of phase a, ``f_a(θe)`` in [−1, 1]: flat +1 on [30°, 150°), ramp down to −1 on
  [150°, 210°), flat −1 on [210°, 330°), ramp up through 0 at 0°; phases b and c lag by 120° and
  240°. Flat tops are 120° wide. Phase EMF ``e_k = (ke/2)·ω·f_k``; torque ``(kt/2)·Σ f_k i_k``.
- Hall sensors: ``H_a = 1`` on [−30°, 150°), ``H_b`` and ``H_c`` shifted by 120° and 240°. Their
  edges fall every 60° at 30° + n·60°, exactly the six-step commutation instants.
- Six-step, 120° conduction: sector n = the 60° interval starting at 30° + n·60°; in each sector
  the phase on its positive flat top is switched to the + rail and the phase on its negative flat
  top to the − rail; the third is open. Direction −1 swaps the rails (negative torque).
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.bldc.jit import kernel

TWO_PI = 2.0 * math.pi
SECTOR_WIDTH = math.pi / 3.0
FIRST_EDGE = math.pi / 6.0

#: Hall code 4·H_a + 2·H_b + H_c → sector (−1: invalid code 000 or 111)
HALL_TO_SECTOR = np.array([-1, 4, 2, 3, 0, 5, 1, -1], dtype=np.int64)
#: sector → (s_a, s_b, s_c), +1 upper switch on, −1 lower switch on, 0 open (direction +1)
SECTOR_PATTERN = np.array([[1, -1, 0], [1, 0, -1], [0, 1, -1],
                           [-1, 1, 0], [-1, 0, 1], [0, -1, 1]], dtype=np.int64)


@kernel
def wrap_angle(angle: float) -> float:
    """Angle [rad] wrapped to [0, 2π)."""
    if 0.0 <= angle < TWO_PI:
        return angle
    wrapped = angle - TWO_PI * math.floor(angle / TWO_PI)
    return 0.0 if wrapped >= TWO_PI or wrapped < 0.0 else wrapped


@kernel
def _shift(wrapped: float, offset: float) -> float:
    """``wrapped`` + ``offset`` back into [0, 2π), for wrapped in [0, 2π) and |offset| < 2π."""
    shifted = wrapped + offset
    if shifted >= TWO_PI:
        return shifted - TWO_PI
    if shifted < 0.0:
        return shifted + TWO_PI
    return shifted


@kernel
def _trapezoid_wrapped(th: float) -> float:
    ramp = math.pi / 6.0
    if th < ramp:
        return th / ramp
    if th < 5.0 * ramp:
        return 1.0
    if th < 7.0 * ramp:
        return 1.0 - (th - 5.0 * ramp) / ramp
    if th < 11.0 * ramp:
        return -1.0
    return (th - 12.0 * ramp) / ramp


@kernel
def trapezoid(theta_e: float) -> float:
    """Back-EMF shape of phase a at electrical angle ``theta_e`` [rad], in [−1, 1]."""
    return _trapezoid_wrapped(wrap_angle(theta_e))


@kernel
def emf_shapes(theta_e: float) -> tuple[float, float, float]:
    """Back-EMF shapes (f_a, f_b, f_c) [1] at ``theta_e`` [rad]."""
    th = wrap_angle(theta_e)
    third = TWO_PI / 3.0
    return (_trapezoid_wrapped(th), _trapezoid_wrapped(_shift(th, -third)),
            _trapezoid_wrapped(_shift(th, third)))


@kernel
def hall_states(theta_e: float) -> tuple[int, int, int]:
    """Hall sensor states (H_a, H_b, H_c), each 0 or 1, at ``theta_e`` [rad]."""
    th = _shift(wrap_angle(theta_e), FIRST_EDGE)
    third = TWO_PI / 3.0
    ha = 1 if th < math.pi else 0
    hb = 1 if _shift(th, -third) < math.pi else 0
    hc = 1 if _shift(th, third) < math.pi else 0
    return ha, hb, hc


@kernel
def hall_sector(theta_e: float) -> int:
    """Commutation sector 0..5 as the amplifier decodes it from the Hall states at ``theta_e``."""
    ha, hb, hc = hall_states(theta_e)
    return HALL_TO_SECTOR[4 * ha + 2 * hb + hc]


@kernel
def phase_pattern(sector: int, direction: float, enabled: bool) -> tuple[int, int, int]:
    """Switch states (s_a, s_b, s_c) of the six-step bridge; all 0 when disabled."""
    if not enabled or sector < 0:
        return 0, 0, 0
    sign = 1 if direction > 0 else -1
    return (sign * SECTOR_PATTERN[sector, 0], sign * SECTOR_PATTERN[sector, 1],
            sign * SECTOR_PATTERN[sector, 2])


@kernel
def time_to_edge(theta_e: float, omega_e: float) -> float:
    """Time [s] until the next Hall edge at constant electrical speed ``omega_e`` [rad/s]."""
    if omega_e == 0.0:
        return math.inf
    shifted = wrap_angle(theta_e - FIRST_EDGE)
    into_sector = shifted - SECTOR_WIDTH * math.floor(shifted / SECTOR_WIDTH)
    if omega_e > 0.0:
        return (SECTOR_WIDTH - into_sector) / omega_e
    if into_sector <= 0.0:
        return SECTOR_WIDTH / -omega_e
    return into_sector / -omega_e


@kernel
def sector_of_angle(theta_e: float) -> int:
    """Sector 0..5 computed from the angle: the same sectors the Hall decode gives
    (:func:`hall_sector`), one floor instead of three sensors; for the reduced models."""
    shifted = wrap_angle(theta_e - FIRST_EDGE)
    sector = int(math.floor(shifted / SECTOR_WIDTH))
    return 5 if sector > 5 else sector


@kernel
def time_since_edge(theta_e: float, omega_e: float, h: float) -> float:
    """Time [s], at most ``h``, since the Hall edge just crossed at electrical speed ``omega_e``."""
    if omega_e == 0.0:
        return 0.0
    shifted = wrap_angle(theta_e - FIRST_EDGE)
    into_sector = shifted - SECTOR_WIDTH * math.floor(shifted / SECTOR_WIDTH)
    travelled = into_sector if omega_e > 0.0 else SECTOR_WIDTH - into_sector
    return min(travelled / abs(omega_e), h)

