"""Tests that killed survivors of the mutation runs of the motor's compiled step
(ccpp_cosim/bldc/step.py, issue #19; docs/mutation.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.bldc import DEFAULTS, BldcMotor

DT = 1e-4   # s


@pytest.mark.parametrize("mode", [0, 1])
def test_speed_outputs_in_rpm_are_revolutions_per_minute(mode: int) -> None:
    """``speed_rpm`` is ω·60/(2π) and ``hall_speed_rpm`` agrees with the Hall edges counted:
    six state changes per electrical revolution, ``poles``/2 electrical revolutions per turn
    (a factor off, as 61/(2π), 59/(2π) or 60/(3π), survived the tests comparing the two rpm
    outputs with each other)."""
    motor = BldcMotor(mode=mode, v_ref=5.0, omega_0=0.5 * DEFAULTS.V_bus / DEFAULTS.ke)
    motor.initialize(0.0)
    t, rows = 0.0, []
    for _ in range(500):                     # 0.05 s: 14 Hall edges at ~476 rpm
        motor.step(t, DT)
        t += DT
        rows.append((t, 4 * motor.hall_a + 2 * motor.hall_b + motor.hall_c, motor.omega_m,
                     motor.speed_rpm, motor.hall_speed_rpm))
    times, codes, omega, rpm, hall_rpm = map(np.array, zip(*rows))
    assert rpm == pytest.approx(omega * 60.0 / (2.0 * math.pi), rel=1e-12)
    edges = times[1:][codes[1:] != codes[:-1]]
    assert edges.size >= 10
    pole_pairs = DEFAULTS.poles // 2
    # at its no-load speed from the start (duty 0.5); the edges are seen to within a step, so
    # the 13 or so intervals' rate is good to 2·DT over ~45 ms, < 0.5 %
    turns_per_s = (edges.size - 1) / (edges[-1] - edges[0]) / (6 * pole_pairs)
    assert hall_rpm[-1] == pytest.approx(60.0 * turns_per_s, rel=1e-2)
