"""Stepper-driven linear actuator (lead screw), position counted in pulses (paper eq. 14).

The stepper drive moves the screw one pulse per step pulse, in the commanded direction; the
amplifiers are set to 3200 pulses per inch. Speed is the pulse rate [pulse/s], limited by the
drive's maximum rate. Pulses arrive at the held rate over a step; the fraction of a pulse left at
the end of a step is carried to the next, so the long-run speed equals the rate exactly. The screw
stops at its travel limits (the drive keeps pulsing, the stepper does not advance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)

PULSES_PER_INCH = 3200
#: eq. 14: displacement of one pulse, 3.125·10⁻⁴ in.
INCH_PER_PULSE = 1.0 / PULSES_PER_INCH


def pulses_from_inches(displacement_in: float) -> int:
    """Eq. 14: displacement [in] → the nearest whole number of pulses [pulse]."""
    return int(round(displacement_in * PULSES_PER_INCH))


_PULSE_TOLERANCE = 1e-9  # [pulse]


# The moves on (position [pulse], fraction of a pulse carried [pulse]) as compiled functions,
# shared by StepperActuator and the linkage's compiled step; each returns the new position and
# fraction and whether a travel limit stopped the move. Positions are whole numbers in float64.

@njit(cache=True)
def advance(position: float, fraction: float, pulses: float, direction: float,
            min_position: float, max_position: float) -> tuple[float, float, bool]:
    """Move by ``pulses`` (≥ 0, may be fractional) in ``direction``."""
    fraction += pulses
    # A pulse due within rounding of the step time counts now: hosts that compute the step
    # as t_k - t_(k-1) or as a fixed dt differ in the last bit, and must get the same pulses.
    whole = float(math.floor(fraction + _PULSE_TOLERANCE))
    fraction = max(fraction - whole, 0.0)
    target = position + direction * whole
    clamped = min(max(target, min_position), max_position)
    if clamped != target:
        fraction = 0.0
    return clamped, fraction, clamped != target


@njit(cache=True)
def drive(position: float, fraction: float, rate: float, direction: float, dt: float,
          min_position: float, max_position: float) -> tuple[float, float, bool]:
    """Manual mode: pulses at ``rate`` [pulse/s] in ``direction`` (+1, −1, 0) for ``dt`` [s]."""
    if direction == 0 or rate == 0.0:
        return position, 0.0, False
    return advance(position, fraction, rate * dt, direction, min_position, max_position)


@njit(cache=True)
def seek(position: float, fraction: float, target: float, max_rate: float, dt: float,
         min_position: float, max_position: float) -> tuple[float, float, bool]:
    """Auto mode: on-off move towards ``target`` [pulse] at ``max_rate`` for ``dt`` [s]."""
    target = min(max(target, min_position), max_position)
    remaining = target - position
    if remaining == 0:
        return position, 0.0, False
    direction = 1.0 if remaining > 0 else -1.0
    pulses = min(max_rate * dt + fraction, abs(remaining))
    return advance(position, 0.0, pulses, direction, min_position, max_position)


@dataclass
class StepperActuator:
    """One actuator. Position [pulse] from the neutral position; limits [pulse]; rates [pulse/s]."""

    position: int
    min_position: int
    max_position: int
    max_rate: float
    _fraction: float = 0.0

    @property
    def displacement_in(self) -> float:
        return self.position * INCH_PER_PULSE

    def _store(self, moved: tuple[float, float, bool]) -> bool:
        position, self._fraction, stopped = moved
        self.position = int(position)
        return stopped

    def hold_at(self, position: int) -> None:
        """Put the screw back at ``position`` [pulse] (a move the linkage refused); no fraction left."""
        self.position = position
        self._fraction = 0.0

    def drive(self, rate: float, direction: int, dt: float) -> bool:
        """Manual mode: pulses at ``rate`` [pulse/s] (already ≤ max_rate) in ``direction``
        (+1 extend, −1 retract, 0 hold) for ``dt`` [s]. Returns True if a travel limit stopped it."""
        return self._store(drive(float(self.position), self._fraction, float(rate),
                                 float(direction), float(dt), float(self.min_position),
                                 float(self.max_position)))

    def seek(self, target: int, dt: float) -> bool:
        """Auto mode: on-off move towards ``target`` [pulse] at max_rate for ``dt`` [s], stopping on
        it. Returns True if a travel limit stopped it."""
        return self._store(seek(float(self.position), self._fraction, float(target),
                                float(self.max_rate), float(dt), float(self.min_position),
                                float(self.max_position)))
