"""Shaft speed loop: rpm setpoint and Hall speed in, the servo amplifier's 0–10 V reference out.

The rig's amplifier takes a unipolar 0–10 V reference plus a direction line (paper §5); the loop
therefore regulates the speed magnitude along the commanded direction:

    direction = −1 if setpoint < 0 else +1
    r = |setpoint|,  y = direction · hall_speed        (hall_speed signed, + in direction +1)
    v_ref = PID(r, y) in [v_ref_min, v_ref_max]

so a shaft still turning the wrong way reads as a negative speed and gets the full reference in the
new direction (which brakes it, in torque mode). The reference follows the setpoint through an
optional rate limit (ramp); its sign gives the direction. Modes:

- automatic: the PID above; the drive is enabled while the setpoint is non-zero. A zero setpoint
  disables the drive and holds the PID at v_ref_min (tracking, so a restart is bumpless);
- manual: the knob voltage is passed through (clipped to the output limits) and the PID tracks it,
  so switching back to automatic starts from the knob value: bumpless transfer;
- reset: the PID's history is cleared (integral zero).

Inputs [units]: setpoint [rpm], hall speed [rpm], knob [V]. Outputs: v_ref [V], enable, direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.controller.pid import C_U_MIN, DiscretePid, PidSettings, pid_update
from ccpp_cosim.model import ModelError

#: The amplifier reference's physical range [V]; the knob cannot leave it.
KNOB_RANGE_V = (0.0, 10.0)


@dataclass(frozen=True)
class SpeedCommand:
    """What the loop sends to the drive: ``v_ref`` [V], ``enable``, ``direction`` (+1 / −1)."""

    v_ref: float
    enable: bool
    direction: int


# The loop's state in a float64 array beside its PID's (compiled loops advance it in place).
L_RAMP_STEP = 0      # ramp rate × sample time [rpm]
L_REFERENCE = 1      # the signed, ramped reference [rpm]
L_HAS_REFERENCE = 2  # 1 once the first sample has set the reference
L_ERROR = 3          # reference minus measured speed [rpm]
L_V_REF = 4          # the command: v_ref [V], enable (0/1), direction (+1/−1)
L_ENABLE = 5
L_DIRECTION = 6
N_LOOP = 7


@njit(cache=True)
def _ramp(loop: np.ndarray, setpoint_rpm: float, hall_speed_rpm: float, manual: bool) -> float:
    """The signed reference [rpm]: tracks the measured speed in manual mode and at start-up
    (so automatic takes over from where the shaft is), then moves towards the setpoint."""
    ramp_step = loop[L_RAMP_STEP]
    if ramp_step == 0.0:
        loop[L_REFERENCE] = setpoint_rpm
    elif manual or loop[L_HAS_REFERENCE] == 0.0:
        loop[L_REFERENCE] = hall_speed_rpm
    else:
        change = setpoint_rpm - loop[L_REFERENCE]
        loop[L_REFERENCE] += max(-ramp_step, min(ramp_step, change))
    loop[L_HAS_REFERENCE] = 1.0
    return loop[L_REFERENCE]


@njit(cache=True)
def speed_sample(loop: np.ndarray, pid_state: np.ndarray, pid_coefficients: np.ndarray,
                 setpoint_rpm: float, hall_speed_rpm: float, manual: bool, knob_v: float) -> None:
    """One sample in place (inputs checked by the caller): the command into ``loop[L_V_REF:]``."""
    signed = _ramp(loop, setpoint_rpm, hall_speed_rpm, manual)
    direction = -1.0 if (signed < 0 or (signed == 0 and setpoint_rpm < 0)) else 1.0
    reference = abs(signed)
    measured = direction * hall_speed_rpm
    loop[L_ERROR] = reference - measured
    low = pid_coefficients[C_U_MIN]
    if manual:
        v_ref = pid_update(pid_state, pid_coefficients, reference, measured, True, knob_v)
        enable = knob_v > 0.0
    elif reference == 0.0 and setpoint_rpm == 0.0:
        v_ref = pid_update(pid_state, pid_coefficients, reference, measured, True, low)
        enable = False
    else:
        v_ref = pid_update(pid_state, pid_coefficients, reference, measured, False, 0.0)
        enable = True
    loop[L_V_REF] = v_ref
    loop[L_ENABLE] = 1.0 if enable else 0.0
    loop[L_DIRECTION] = direction


def check_knob(knob_v: float) -> None:
    """ModelError unless the knob voltage [V] is inside the amplifier's range."""
    if not (math.isfinite(knob_v) and KNOB_RANGE_V[0] <= knob_v <= KNOB_RANGE_V[1]):
        raise ModelError(f"speed_knob_V = {knob_v!r} is outside {list(KNOB_RANGE_V)} V")


class SpeedLoop:
    """The speed PID with its modes; call :meth:`sample` once per sample period.

    ``ramp_rate`` [rpm/s] limits how fast the reference follows the setpoint (0: steps pass
    unchanged). The Hall speed is an edge-interval estimate that lags by about one edge interval
    (36 edges per revolution: 5.6 ms at 300 rpm) and reads nothing until the rotor has turned;
    against a 20 N·m drive on the paper's small inertia, a setpoint step would be over before the
    measurement sees it. The ramp keeps the demanded acceleration within what the loop can follow.
    State in :attr:`state` (layout ``L_*``), the PID's in :attr:`pid`.
    """

    def __init__(self, settings: PidSettings, ramp_rate: float = 0.0) -> None:
        if not (KNOB_RANGE_V[0] <= settings.u_min and settings.u_max <= KNOB_RANGE_V[1]):
            raise ModelError(f"{settings.name}v_ref limits [{settings.u_min!r}, "
                             f"{settings.u_max!r}] V leave the amplifier's range "
                             f"{list(KNOB_RANGE_V)} V")
        if not (math.isfinite(ramp_rate) and ramp_rate >= 0):
            raise ModelError(f"{settings.name}ramp_rate = {ramp_rate!r} rpm/s must be "
                             "non-negative and finite")
        self.pid = DiscretePid(settings)
        self.state = np.zeros(N_LOOP)
        self.state[L_RAMP_STEP] = ramp_rate * settings.sample_time
        self.state[L_V_REF] = settings.u_min
        self.state[L_DIRECTION] = 1.0

    @property
    def ramp_step(self) -> float:
        """The reference's largest change per sample [rpm]."""
        return float(self.state[L_RAMP_STEP])

    @property
    def reference_rpm(self) -> float | None:
        """The signed, ramped reference [rpm]; None until the first sample."""
        return float(self.state[L_REFERENCE]) if self.state[L_HAS_REFERENCE] else None

    @property
    def error_rpm(self) -> float:
        return float(self.state[L_ERROR])

    @property
    def command(self) -> SpeedCommand:
        """The last sample's command to the drive."""
        s = self.state
        return SpeedCommand(float(s[L_V_REF]), bool(s[L_ENABLE]), int(s[L_DIRECTION]))

    def reset(self) -> None:
        """Clear the PID's history (integral to zero)."""
        self.pid.reset()

    def sample(self, setpoint_rpm: float, hall_speed_rpm: float, manual: bool = False,
               knob_v: float = 0.0) -> SpeedCommand:
        """One sample: the drive command for the inputs held at this instant."""
        if not math.isfinite(setpoint_rpm):
            raise ModelError(f"speed_setpoint_rpm = {setpoint_rpm!r} is not finite")
        if not math.isfinite(hall_speed_rpm):
            raise ModelError(f"hall_speed_rpm = {hall_speed_rpm!r} is not finite")
        check_knob(knob_v)
        speed_sample(self.state, self.pid.state, self.pid.coefficients, float(setpoint_rpm),
                     float(hall_speed_rpm), bool(manual), float(knob_v))
        return self.command
