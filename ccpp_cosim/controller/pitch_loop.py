"""Pitch loop: blade-setting command in, per-actuator pulse rate and direction out.

Automatic mode, as on the rig (paper §5): the commanded (collective, cyclic 1, cyclic 2) [deg] go
through the linkage's inverse kinematics to the target displacements L*_j [in]; the potentiometer
voltages give the measured displacements L_j [in]; each actuator j is driven on its error
e_j = L*_j − L_j by an on-off law with a deadband δ and a hysteresis h:

    stopped → moving in direction sgn(e_j)   once |e_j| > δ + h
    moving  → stopped                        once direction · e_j ≤ δ
                                             (inside the band, or overshot past it)

On-off drives at the full pulse rate; the proportional option slows down near the target,
rate = clip(k_p · |e_j| · PULSES_PER_INCH, rate_min, rate_max), still with the same band logic.
An actuator stops inside the band without chattering as long as it cannot cross the whole band
between the last sample outside it and the moment the stop takes effect. The stop is seen at the
first sample with direction · e ≤ δ, which finds e in (δ − s, δ], with
s = rate_max · Ts / PULSES_PER_INCH the travel per sample; the actuator then travels
d = rate_max · T_delay / PULSES_PER_INCH more (T_delay the time the command takes to reach it:
one communication step in co-simulation). It ends at e ≥ δ − s − d, inside the band if
s + d ≤ 2δ. :func:`band_is_wide_enough` checks it.

Manual mode passes the per-actuator pulse commands through (rates ≥ 0, directions −1, 0, +1); the
band state is cleared so returning to automatic starts from rest.

Directions: +1 extends the actuator (L increases), −1 retracts, 0 holds (rate 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH
from ccpp_cosim.linkage.feedback import displacement_from_voltage
from ccpp_cosim.linkage.settings import SETTING_LIMITS_DEG, SETTING_NAMES, clamp_settings
from ccpp_cosim.model import ModelError

N_ACTUATORS = 3


@dataclass(frozen=True)
class PitchSettings:
    """``deadband_in`` δ [in]; ``hysteresis_in`` h [in]; ``rate_max``, ``rate_min`` [pulse/s];
    ``proportional`` selects the proportional rate law; ``gain`` k_p [1/s] (rate in in/s per inch
    of error)."""

    deadband_in: float = 0.001
    hysteresis_in: float = 0.0005
    rate_max: float = 2000.0
    rate_min: float = 200.0
    proportional: bool = False
    gain: float = 50.0

    def validate(self) -> None:
        for name in ("deadband_in", "rate_max", "gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ModelError(f"pitch_{name} = {value!r} must be positive and finite")
        for name in ("hysteresis_in", "rate_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"pitch_{name} = {value!r} must be non-negative and finite")
        if self.rate_min > self.rate_max:
            raise ModelError(f"pitch_rate_min = {self.rate_min!r} exceeds pitch_rate_max = "
                             f"{self.rate_max!r} pulse/s (inverted limits)")


def band_is_wide_enough(settings: PitchSettings, sample_time: float, delay: float) -> bool:
    """True if an actuator at full rate stops inside the band: travel over one ``sample_time``
    plus the command ``delay`` [s] at most 2δ (see the module docstring)."""
    travel_in = settings.rate_max * (sample_time + delay) / PULSES_PER_INCH
    return travel_in <= 2.0 * settings.deadband_in


@dataclass(frozen=True)
class PitchCommand:
    """Per-actuator ``rates`` [pulse/s] and ``directions`` (+1, −1, 0); ``targets``,
    ``positions`` and ``errors`` [in]; ``in_position`` when all three are stopped in the band."""

    rates: tuple[float, float, float]
    directions: tuple[int, int, int]
    targets: tuple[float, float, float]
    positions: tuple[float, float, float]
    errors: tuple[float, float, float]
    in_position: bool


#: Settings this far [deg] beyond a range are rounding (an interpolated input) and are clamped.
RANGE_TOLERANCE_DEG = 1e-6


def target_displacements(collective_deg: float, cyclic1_deg: float,
                         cyclic2_deg: float) -> np.ndarray:
    """Commanded settings [deg] → target displacements [in]; settings outside the ranges raise."""
    for name, value, limit in zip(SETTING_NAMES, (collective_deg, cyclic1_deg, cyclic2_deg),
                                  SETTING_LIMITS_DEG):
        if not (math.isfinite(value) and abs(value) <= limit + RANGE_TOLERANCE_DEG):
            raise ModelError(f"{name}_cmd = {value!r} deg is outside [−{limit}, {limit}] deg")
    return kinematics.inverse(*clamp_settings(collective_deg, cyclic1_deg, cyclic2_deg))


class PitchLoop:
    """Three on-off (or proportional) actuator controllers; call :meth:`sample` once per sample."""

    def __init__(self, settings: PitchSettings) -> None:
        settings.validate()
        self.settings = settings
        self.moving = [0, 0, 0]
        self.command: PitchCommand | None = None
        self._targets_key: tuple[float, ...] | None = None
        self._targets: tuple[float, ...] = ()

    def reset(self) -> None:
        """Stop every actuator (the band logic restarts from rest)."""
        self.moving = [0, 0, 0]

    def _rate(self, error_in: float) -> float:
        s = self.settings
        if not s.proportional:
            return s.rate_max
        return min(max(s.gain * abs(error_in) * PULSES_PER_INCH, s.rate_min), s.rate_max)

    def sample(self, settings_deg: Sequence[float], pot_voltages: Sequence[float],
               manual: bool = False, manual_rates: Sequence[float] = (0.0, 0.0, 0.0),
               manual_directions: Sequence[int] = (0, 0, 0)) -> PitchCommand:
        """One sample: commanded (collective, cyclic1, cyclic2) [deg] and V_pot_1..3 [V] in."""
        for j, volts in enumerate(pot_voltages, start=1):
            if not math.isfinite(volts):
                raise ModelError(f"V_pot_{j} = {volts!r} V is not finite")
        settings_key = tuple(settings_deg)
        if settings_key != self._targets_key:      # the inverse kinematics only on a new command
            self._targets = tuple(float(t) for t in target_displacements(*settings_key))
            self._targets_key = settings_key
        targets = self._targets
        positions = [float(displacement_from_voltage(v)) for v in pot_voltages]
        errors = [float(t - p) for t, p in zip(targets, positions)]
        if manual:
            rates, directions = self._manual(manual_rates, manual_directions)
        else:
            rates, directions = self._automatic(errors)
        in_position = not manual and all(m == 0 for m in self.moving) and all(
            abs(e) <= self.settings.deadband_in for e in errors)
        self.command = PitchCommand(tuple(rates), tuple(directions),  # type: ignore[arg-type]
                                    targets, tuple(positions),  # type: ignore[arg-type]
                                    tuple(errors), in_position)  # type: ignore[arg-type]
        return self.command

    def _automatic(self, errors: list[float]) -> tuple[list[float], list[int]]:
        s = self.settings
        rates, directions = [], []
        for j, error in enumerate(errors):
            if self.moving[j] != 0 and self.moving[j] * error <= s.deadband_in:
                self.moving[j] = 0
            elif self.moving[j] == 0 and abs(error) > s.deadband_in + s.hysteresis_in:
                self.moving[j] = 1 if error > 0 else -1
            directions.append(self.moving[j])
            rates.append(self._rate(error) if self.moving[j] else 0.0)
        return rates, directions

    def _manual(self, manual_rates: Sequence[float],
                manual_directions: Sequence[int]) -> tuple[list[float], list[int]]:
        self.moving = [0, 0, 0]
        rates, directions = [], []
        for j, (rate, direction) in enumerate(zip(manual_rates, manual_directions), start=1):
            if not (math.isfinite(rate) and rate >= 0):
                raise ModelError(f"manual_pulse_rate_{j} = {rate!r} pulse/s must be "
                                 "non-negative and finite")
            if direction not in (-1, 0, 1):
                raise ModelError(f"manual_direction_{j} = {direction!r} is not −1, 0 or +1")
            directions.append(int(direction))
            rates.append(float(rate) if direction else 0.0)
        return rates, directions
