"""Pins of the controller (PID, speed loop, pitch loop) that kill mutants which survived
``scripts/mutation_run.py controller`` (docs/mutation.md): the PID's documented defaults and the
validation of its limits, the setting ranges of the paper at their edges, the on-off law's first
sample from rest and after a reset, the proportional rate law with the rig's 3200 pulse/in, and
the speed loop's direction from a standing start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.pid import DiscretePid, PidGains, PidSettings
from ccpp_cosim.controller.pitch_loop import (RANGE_TOLERANCE_DEG, PitchLoop, PitchSettings,
                                              target_displacements)
from ccpp_cosim.controller.speed_loop import SpeedLoop
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.feedback import pot_voltage
from ccpp_cosim.model import ModelError

PULSES_PER_INCH = 3200          # paper eq. 14 (reference §2): pulses = L · 3200 /in
COLLECTIVE_RANGE_DEG = 29.0     # paper §3.1: θColl ∈ [−29°, +29°]
CYCLIC_RANGE_DEG = 20.0         # θCyc1, θCyc2 ∈ [−20°, +20°]


def test_pid_default_derivative_acts_on_the_measurement_only() -> None:
    """The default c = 0 (module docstring): a setpoint step gives no derivative kick, a
    measurement step of the same size gives −Kd/(Tf + h) of it."""
    kd, h = 0.3, 0.01
    step_in_setpoint = DiscretePid(PidSettings(PidGains(0.0, 0.0, kd), h, -100.0, 100.0))
    step_in_setpoint.update(0.0, 0.0)
    assert step_in_setpoint.update(1.0, 0.0) == 0.0
    step_in_measurement = DiscretePid(PidSettings(PidGains(0.0, 0.0, kd), h, -100.0, 100.0))
    step_in_measurement.update(0.0, 0.0)
    assert step_in_measurement.update(0.0, 1.0) == pytest.approx(-kd / h, rel=1e-12)


@pytest.mark.parametrize("field, value", [
    ("u_min", -math.inf), ("u_max", math.inf), ("u_min", math.nan), ("t_track", -0.5),
    ("t_track", 0.0),
])
def test_pid_refuses_infinite_limits_and_a_non_positive_tracking_time(field: str, value: float) -> None:
    values = dict(gains=PidGains(1.0, 1.0), sample_time=0.001, u_min=0.0, u_max=10.0)
    values[field] = value
    with pytest.raises(ModelError, match=field):
        DiscretePid(PidSettings(**values))


@pytest.mark.parametrize("corner", [
    (COLLECTIVE_RANGE_DEG, CYCLIC_RANGE_DEG, -CYCLIC_RANGE_DEG),
    (-COLLECTIVE_RANGE_DEG, -CYCLIC_RANGE_DEG, CYCLIC_RANGE_DEG),
])
def test_settings_exactly_at_the_paper_ranges_are_accepted(corner: tuple[float, float, float]) -> None:
    assert np.allclose(target_displacements(*corner), kinematics.inverse(*corner), rtol=0, atol=1e-15)
    rounded = (corner[0] + math.copysign(RANGE_TOLERANCE_DEG, corner[0]), *corner[1:])
    assert np.array_equal(target_displacements(*rounded), target_displacements(*corner))  # clamped
    beyond = (corner[0] * (1 + 1e-4), *corner[1:])
    with pytest.raises(ModelError, match="collective"):
        target_displacements(*beyond)


def pots_at(displacements_in) -> list[float]:
    return [float(pot_voltage(x)) for x in displacements_in]


def test_on_off_law_drives_at_once_from_rest_and_after_a_reset() -> None:
    """Paper §5 on-off law: an actuator farther than δ + h from its target moves towards it at
    the full rate on the first sample, whichever way, fresh or after a reset."""
    settings = PitchSettings()
    targets = kinematics.inverse(10.0, 5.0, -5.0)
    offset = 0.05                                        # in, far outside δ + h = 0.0015 in
    for sign in (+1, -1):
        loop = PitchLoop(settings)
        command = loop.sample((10.0, 5.0, -5.0), pots_at(targets - sign * offset))
        assert command.directions == (sign, sign, sign)
        assert command.rates == (settings.rate_max,) * 3
        loop.reset()
        command = loop.sample((10.0, 5.0, -5.0), pots_at(targets + sign * offset))
        assert command.directions == (-sign, -sign, -sign)


def test_proportional_rate_is_gain_times_error_in_pulses() -> None:
    settings = PitchSettings(proportional=True, gain=20.0, rate_min=100.0, rate_max=5000.0)
    targets = kinematics.inverse(0.0, 0.0, 0.0)
    errors = np.array([0.02, -0.04, 0.06])                # in: 1280, 2560, 3840 pulse/s
    command = PitchLoop(settings).sample((0.0, 0.0, 0.0), pots_at(targets - errors))
    measured = np.array(command.errors)
    assert command.rates == pytest.approx(tuple(settings.gain * np.abs(measured) * PULSES_PER_INCH),
                                          rel=1e-12)
    assert command.rates == pytest.approx((1280.0, 2560.0, 3840.0), rel=1e-9)


def test_manual_mode_defaults_hold_every_actuator_and_never_report_in_position() -> None:
    """Manual mode with no pulse commands holds all three; ``in_position`` is the automatic loop's
    status (the linkage FMU's "auto mode: every actuator is on its target"), never set in manual."""
    targets = kinematics.inverse(5.0, 0.0, 0.0)
    command = PitchLoop(PitchSettings()).sample((5.0, 0.0, 0.0), pots_at(targets), manual=True)
    assert command.directions == (0, 0, 0) and command.rates == (0.0, 0.0, 0.0)
    assert max(abs(e) for e in command.errors) <= PitchSettings().deadband_in
    assert command.in_position is False


@pytest.mark.parametrize("field", ["hysteresis_in", "rate_min"])
def test_pitch_settings_take_zero_but_refuse_negative_hysteresis_and_minimum_rate(field: str) -> None:
    PitchSettings(**{field: 0.0}).validate()
    with pytest.raises(ModelError, match=field):
        PitchSettings(**{field: -1e-3}).validate()


def test_speed_loop_direction_follows_a_negative_setpoint_from_a_standing_start() -> None:
    """With a ramp the reference starts at the (zero) measured speed; the direction line must
    already be −1 on that first sample, not +1 for one sample and then −1."""
    loop = SpeedLoop(PidSettings(PidGains(0.01, 0.1), 0.001, 0.0, 10.0), ramp_rate=3000.0)
    directions = [loop.sample(-450.0, 0.0).direction for _ in range(5)]
    assert directions == [-1] * 5
