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

PULSES_PER_INCH = 3200
#: eq. 14: displacement of one pulse, 3.125·10⁻⁴ in.
INCH_PER_PULSE = 1.0 / PULSES_PER_INCH


def pulses_from_inches(displacement_in: float) -> int:
    """Eq. 14: displacement [in] → the nearest whole number of pulses [pulse]."""
    return int(round(displacement_in * PULSES_PER_INCH))


_PULSE_TOLERANCE = 1e-9  # [pulse]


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

    def _advance(self, pulses: float, direction: int) -> bool:
        """Move by ``pulses`` (≥ 0, may be fractional) in ``direction``; True if a limit stopped it."""
        self._fraction += pulses
        # A pulse due within rounding of the step time counts now: hosts that compute the step
        # as t_k - t_(k-1) or as a fixed dt differ in the last bit, and must get the same pulses.
        whole = math.floor(self._fraction + _PULSE_TOLERANCE)
        self._fraction = max(self._fraction - whole, 0.0)
        target = self.position + direction * whole
        clamped = min(max(target, self.min_position), self.max_position)
        if clamped != target:
            self._fraction = 0.0
        self.position = clamped
        return clamped != target

    def hold_at(self, position: int) -> None:
        """Put the screw back at ``position`` [pulse] (a move the linkage refused); no fraction left."""
        self.position = position
        self._fraction = 0.0

    def drive(self, rate: float, direction: int, dt: float) -> bool:
        """Manual mode: pulses at ``rate`` [pulse/s] (already ≤ max_rate) in ``direction``
        (+1 extend, −1 retract, 0 hold) for ``dt`` [s]. Returns True if a travel limit stopped it."""
        if direction == 0 or rate == 0.0:
            self._fraction = 0.0
            return False
        return self._advance(rate * dt, direction)

    def seek(self, target: int, dt: float) -> bool:
        """Auto mode: on-off move towards ``target`` [pulse] at max_rate for ``dt`` [s], stopping on
        it. Returns True if a travel limit stopped it."""
        target = min(max(target, self.min_position), self.max_position)
        remaining = target - self.position
        if remaining == 0:
            self._fraction = 0.0
            return False
        direction = 1 if remaining > 0 else -1
        pulses = min(self.max_rate * dt + self._fraction, abs(remaining))
        self._fraction = 0.0
        return self._advance(pulses, direction)
