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

from ccpp_cosim.controller.pid import DiscretePid, PidSettings
from ccpp_cosim.model import ModelError

#: The amplifier reference's physical range [V]; the knob cannot leave it.
KNOB_RANGE_V = (0.0, 10.0)


@dataclass(frozen=True)
class SpeedCommand:
    """What the loop sends to the drive: ``v_ref`` [V], ``enable``, ``direction`` (+1 / −1)."""

    v_ref: float
    enable: bool
    direction: int


class SpeedLoop:
    """The speed PID with its modes; call :meth:`sample` once per sample period.

    ``ramp_rate`` [rpm/s] limits how fast the reference follows the setpoint (0: steps pass
    unchanged). The Hall speed is an edge-interval estimate that lags by about one edge interval
    (36 edges per revolution: 5.6 ms at 300 rpm) and reads nothing until the rotor has turned;
    against a 20 N·m drive on the paper's small inertia, a setpoint step would be over before the
    measurement sees it. The ramp keeps the demanded acceleration within what the loop can follow.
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
        self.ramp_step = ramp_rate * settings.sample_time
        self.command = SpeedCommand(settings.u_min, False, 1)
        self.reference_rpm: float | None = None  # signed, ramped; None until the first sample
        self.error_rpm = 0.0

    def reset(self) -> None:
        """Clear the PID's history (integral to zero)."""
        self.pid.reset()

    def _ramp(self, setpoint_rpm: float, hall_speed_rpm: float, manual: bool) -> float:
        """The signed reference [rpm]: tracks the measured speed in manual mode and at start-up
        (so automatic takes over from where the shaft is), then moves towards the setpoint."""
        if self.ramp_step == 0.0:
            self.reference_rpm = setpoint_rpm
        elif manual or self.reference_rpm is None:
            self.reference_rpm = hall_speed_rpm
        else:
            change = setpoint_rpm - self.reference_rpm
            self.reference_rpm += max(-self.ramp_step, min(self.ramp_step, change))
        return self.reference_rpm

    def sample(self, setpoint_rpm: float, hall_speed_rpm: float, manual: bool = False,
               knob_v: float = 0.0) -> SpeedCommand:
        """One sample: the drive command for the inputs held at this instant."""
        if not math.isfinite(setpoint_rpm):
            raise ModelError(f"speed_setpoint_rpm = {setpoint_rpm!r} is not finite")
        if not math.isfinite(hall_speed_rpm):
            raise ModelError(f"hall_speed_rpm = {hall_speed_rpm!r} is not finite")
        if not (math.isfinite(knob_v) and KNOB_RANGE_V[0] <= knob_v <= KNOB_RANGE_V[1]):
            raise ModelError(f"speed_knob_V = {knob_v!r} is outside {list(KNOB_RANGE_V)} V")
        signed = self._ramp(setpoint_rpm, hall_speed_rpm, manual)
        direction = -1 if (signed < 0 or (signed == 0 and setpoint_rpm < 0)) else 1
        reference = abs(signed)
        measured = direction * hall_speed_rpm
        self.error_rpm = reference - measured
        low = self.pid.settings.u_min
        if manual:
            v_ref = self.pid.update(reference, measured, manual=True, manual_output=knob_v)
            enable = knob_v > 0.0
        elif reference == 0.0 and setpoint_rpm == 0.0:
            v_ref = self.pid.update(reference, measured, manual=True, manual_output=low)
            enable = False
        else:
            v_ref = self.pid.update(reference, measured)
            enable = True
        self.command = SpeedCommand(v_ref, enable, direction)
        return self.command
