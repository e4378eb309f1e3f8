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
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH
from ccpp_cosim.linkage.feedback import INCH_PER_VOLT, NEUTRAL_IN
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


# Parameters, state and outputs of the loop in float64 arrays (compiled loops use them in place).
P_DEADBAND = 0         # δ [in]
P_HYSTERESIS = 1       # h [in]
P_RATE_MAX = 2         # [pulse/s]
P_RATE_MIN = 3         # [pulse/s]
P_PROPORTIONAL = 4     # 1: proportional rate law
P_GAIN = 5             # k_p [1/s]
P_PULSES_PER_INCH = 6  # the drives' pulses per inch [pulse/in]
P_INCH_PER_VOLT = 7    # pot gain [in/V] (eq. 15–17)
P_NEUTRAL_IN = 8       # pot reading at neutral [in]
N_PARAMETERS = 9

O_RATES = 0            # rates [pulse/s], directions, positions [in], errors [in]: 3 each
O_DIRECTIONS = 3
O_POSITIONS = 6
O_ERRORS = 9
O_IN_POSITION = 12     # 1: all three stopped in the band
N_OUTPUTS = 13


@njit(cache=True)
def _rate(parameters: np.ndarray, error_in: float) -> float:
    p = parameters
    if p[P_PROPORTIONAL] == 0.0:
        return p[P_RATE_MAX]
    return min(max(p[P_GAIN] * abs(error_in) * p[P_PULSES_PER_INCH], p[P_RATE_MIN]),
               p[P_RATE_MAX])


@njit(cache=True)
def pitch_sample(parameters: np.ndarray, targets: np.ndarray, moving: np.ndarray,
                 pots: np.ndarray, manual: bool, manual_rates: np.ndarray,
                 manual_directions: np.ndarray, out: np.ndarray) -> None:
    """One sample (inputs checked by the caller): ``moving`` (−1, 0, +1 per actuator) in place,
    the command into ``out`` (layout ``O_*``)."""
    p = parameters
    deadband = p[P_DEADBAND]
    settled = True
    for j in range(N_ACTUATORS):
        position = p[P_INCH_PER_VOLT] * pots[j] - p[P_NEUTRAL_IN]
        error = targets[j] - position
        out[O_POSITIONS + j] = position
        out[O_ERRORS + j] = error
        if manual:
            moving[j] = 0.0
            direction = manual_directions[j]
            out[O_DIRECTIONS + j] = direction
            out[O_RATES + j] = manual_rates[j] if direction != 0.0 else 0.0
            continue
        if moving[j] != 0.0 and moving[j] * error <= deadband:
            moving[j] = 0.0
        elif moving[j] == 0.0 and abs(error) > deadband + p[P_HYSTERESIS]:
            moving[j] = 1.0 if error > 0 else -1.0
        out[O_DIRECTIONS + j] = moving[j]
        out[O_RATES + j] = _rate(p, error) if moving[j] != 0.0 else 0.0
        settled = settled and moving[j] == 0.0 and abs(error) <= deadband
    out[O_IN_POSITION] = 1.0 if (settled and not manual) else 0.0


def check_manual(manual_rates: Sequence[float], manual_directions: Sequence[int]) -> None:
    """ModelError naming the first manual pulse rate or direction that is not one."""
    for j, (rate, direction) in enumerate(zip(manual_rates, manual_directions), start=1):
        if not (math.isfinite(rate) and rate >= 0):
            raise ModelError(f"manual_pulse_rate_{j} = {rate!r} pulse/s must be "
                             "non-negative and finite")
        if direction not in (-1, 0, 1):
            raise ModelError(f"manual_direction_{j} = {direction!r} is not −1, 0 or +1")


class PitchLoop:
    """Three on-off (or proportional) actuator controllers; call :meth:`sample` once per sample.

    Parameters in :attr:`parameters` (layout ``P_*``), the band state in :attr:`moving_state`,
    the target displacements [in] in :attr:`targets` and the last command in :attr:`out`
    (``O_*``)."""

    def __init__(self, settings: PitchSettings) -> None:
        settings.validate()
        self.settings = settings
        self.parameters = np.array([
            settings.deadband_in, settings.hysteresis_in, settings.rate_max, settings.rate_min,
            1.0 if settings.proportional else 0.0, settings.gain, float(PULSES_PER_INCH),
            INCH_PER_VOLT, NEUTRAL_IN])
        self.moving_state = np.zeros(N_ACTUATORS)
        self.targets = np.zeros(N_ACTUATORS)
        self.out = np.zeros(N_OUTPUTS)
        self.command: PitchCommand | None = None
        self._targets_key: tuple[float, ...] | None = None

    @property
    def moving(self) -> list[int]:
        """Per actuator: +1, −1 moving, 0 stopped."""
        return [int(m) for m in self.moving_state]

    def reset(self) -> None:
        """Stop every actuator (the band logic restarts from rest)."""
        self.moving_state[:] = 0.0

    def set_targets(self, settings_deg: Sequence[float]) -> None:
        """The target displacements for commanded (collective, cyclic1, cyclic2) [deg]; the
        inverse kinematics only runs on a new command. Settings outside the ranges raise."""
        settings_key = tuple(settings_deg)
        if settings_key != self._targets_key:
            self.targets[:] = target_displacements(*settings_key)
            self._targets_key = settings_key

    def sample(self, settings_deg: Sequence[float], pot_voltages: Sequence[float],
               manual: bool = False, manual_rates: Sequence[float] = (0.0, 0.0, 0.0),
               manual_directions: Sequence[int] = (0, 0, 0)) -> PitchCommand:
        """One sample: commanded (collective, cyclic1, cyclic2) [deg] and V_pot_1..3 [V] in."""
        for j, volts in enumerate(pot_voltages, start=1):
            if not math.isfinite(volts):
                raise ModelError(f"V_pot_{j} = {volts!r} V is not finite")
        self.set_targets(settings_deg)
        if manual:
            check_manual(manual_rates, manual_directions)
        pitch_sample(self.parameters, self.targets, self.moving_state,
                     np.array(pot_voltages, dtype=float), bool(manual),
                     np.array(manual_rates, dtype=float),
                     np.array(manual_directions, dtype=float), self.out)
        values = self.out.tolist()
        self.command = PitchCommand(
            tuple(values[O_RATES:O_RATES + 3]),  # type: ignore[arg-type]
            tuple(int(d) for d in values[O_DIRECTIONS:O_DIRECTIONS + 3]),  # type: ignore[arg-type]
            tuple(self.targets.tolist()),  # type: ignore[arg-type]
            tuple(values[O_POSITIONS:O_POSITIONS + 3]),  # type: ignore[arg-type]
            tuple(values[O_ERRORS:O_ERRORS + 3]),  # type: ignore[arg-type]
            bool(values[O_IN_POSITION]))
        return self.command
