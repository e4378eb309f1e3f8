"""Pins of the BLDC kernels that kill mutants which survived ``scripts/mutation_run.py bldc``
(docs/mutation.md), each against a closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.bldc import DEFAULTS, BldcMotor


def stepped(motor: BldcMotor, duration: float, dt: float = 1e-3) -> BldcMotor:
    t = 0.0
    for _ in range(int(round(duration / dt))):
        motor.step(t, dt)
        t += dt
    return motor


@pytest.mark.parametrize("duration", [0.05, 0.3])
def test_first_order_shaft_angle_is_the_integral_of_the_lag(duration: float) -> None:
    """Thesis eq. 4.1, dω/dt = k_g (ω_des − ω) from rest: ω = ω_des (1 − e^(−k_g t)), so the
    shaft angle is θ = ω_des (t − (1 − e^(−k_g t)) / k_g), wrapped to [0, 2π)."""
    v_ref = 5.0
    motor = BldcMotor(mode=2, v_ref=v_ref)
    motor.initialize(0.0)
    stepped(motor, duration)
    omega_des = (v_ref / 10.0) * DEFAULTS.V_bus / DEFAULTS.ke
    k_g = DEFAULTS.k_g
    theta = omega_des * (duration - (1.0 - math.exp(-k_g * duration)) / k_g)
    assert motor.theta_m == pytest.approx(theta % (2.0 * math.pi), abs=1e-9)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_shaft_angle_advances_by_the_integral_of_the_speed(mode: int) -> None:
    """dθ/dt = ω in every mode: over 0.1 s under load the unwrapped shaft angle advances by the
    integral of the sampled speed (trapezoids at 0.2 ms), and the Hall estimate, which times the
    angle's edges, reads the shaft speed."""
    motor = BldcMotor(mode=mode, v_ref=6.0, T_load=0.5)
    motor.initialize(0.0)
    t, dt = 0.0, 2e-4
    for _ in range(1000):                                # 0.2 s: past the start
        motor.step(t, dt)
        t += dt
    angles, speeds = [motor.theta_m], [motor.omega_m]
    for _ in range(500):
        motor.step(t, dt)
        t += dt
        angles.append(motor.theta_m)
        speeds.append(motor.omega_m)
    advance = np.unwrap(np.array(angles))[-1] - angles[0]
    integral = np.trapezoid(np.array(speeds), dx=dt)
    assert advance == pytest.approx(integral, rel=1e-3)
    assert motor.hall_speed_rpm == pytest.approx(motor.speed_rpm, rel=2e-2)


@pytest.mark.parametrize("amp_mode, v_ref, t_load, omega_0", [(0, 5.0, 0.5, 40.0), (1, 2.0, 3.0, 47.0)])
def test_reverse_rotation_mean_torque_of_default_step_within_3e_4_of_a_1_us_run(
        amp_mode: int, v_ref: float, t_load: float, omega_0: float) -> None:
    """tests/test_bldc.py's bound on the default step, turning the other way (direction −1):
    the substeps must end on the Hall edges in reverse too."""
    def mean_torque(dt_internal: float) -> float:
        motor = BldcMotor(amp_mode=amp_mode, v_ref=v_ref, T_load=-t_load, omega_0=-omega_0,
                          direction=-1, dt_internal=dt_internal)
        motor.initialize(0.0)
        t, dt, torques = 0.0, 1e-3, []
        for k in range(120):
            motor.step(t, dt)
            t += dt
            if k >= 20:
                torques.append(motor.T_e)
        return float(np.mean(torques))

    reference = mean_torque(1e-6)
    assert reference < 0.0
    assert abs(mean_torque(DEFAULTS.dt_internal) - reference) / abs(reference) < 3e-4


def test_open_bridge_below_bus_speed_shows_the_back_emfs_at_the_terminals() -> None:
    """Disabled, coasting below V_bus/ke: no diode conducts, no current flows, so each phase
    voltage is its back-EMF (v = R i + L di/dt + e with i = 0) and there is no torque."""
    motor = BldcMotor(mode=0, enable=False, v_ref=0.0, omega_0=30.0)
    motor.initialize(0.0)
    t = 0.0
    for _ in range(30):
        motor.step(t, 1e-3)
        t += 1e-3
        assert (motor.i_a, motor.i_b, motor.i_c, motor.T_e) == (0.0, 0.0, 0.0, 0.0)
        assert (motor.v_a, motor.v_b, motor.v_c) == pytest.approx((motor.e_a, motor.e_b, motor.e_c),
                                                                  abs=1e-12)
    assert max(abs(motor.e_a), abs(motor.e_b), abs(motor.e_c)) == pytest.approx(
        0.5 * DEFAULTS.ke * motor.omega_m, rel=1e-9)           # flat top E = ke ω / 2


def test_average_mode_current_loop_is_first_order_at_the_design_crossover() -> None:
    """The PI's zero cancels the winding's pole (Kp = 2π f_c · 2L / V_bus, Ki = Kp R / L), so on
    a locked rotor in torque mode, below the duty limits, the closed loop is first order:
    i(t) = i_ref (1 − exp(−2π f_c t))."""
    v_ref = 0.2                                          # i_ref = 0.5 A: duty stays below 1
    motor = BldcMotor(mode=1, amp_mode=1, v_ref=v_ref, lock_rotor=True, dt_average=1e-6,
                      theta_m_0=math.radians(60.0) / 6)     # θe = 60°: phases a+ b− conduct
    motor.initialize(0.0)
    i_ref = DEFAULTS.k_ref * v_ref
    omega_c = 2.0 * math.pi * DEFAULTS.f_current
    t, dt = 0.0, 1e-4
    for _ in range(8):
        motor.step(t, dt)
        t += dt
        assert abs(motor.i_a) == pytest.approx(i_ref * (1.0 - math.exp(-omega_c * t)), abs=1e-8 * i_ref)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_back_emf_outputs_are_the_120_degree_trapezoids(mode: int) -> None:
    """At every angle one phase is on its positive flat top +ke ω/2, one on the negative, and the
    third between them (120° flat tops, 120° apart)."""
    motor = BldcMotor(mode=mode, v_ref=4.0)
    motor.initialize(0.0)
    t = 0.0
    for _ in range(60):
        motor.step(t, 7e-4)
        t += 7e-4
        if t < 0.02:
            continue
        top = 0.5 * DEFAULTS.ke * motor.omega_m
        e = sorted((motor.e_a, motor.e_b, motor.e_c))
        assert (e[0], e[2]) == pytest.approx((-top, top), rel=1e-9)
        assert -top <= e[1] <= top


def test_one_long_switching_step_equals_many_short_ones() -> None:
    """A 0.5 s communication step (12 500 substeps) is a step like any other: the same state as
    500 steps of 1 ms, to the integration error, and no runaway alarm."""
    def speed_after(steps: int) -> float:
        motor = BldcMotor(mode=0, v_ref=5.0, T_load=0.5)
        motor.initialize(0.0)
        dt = 0.5 / steps
        for k in range(steps):
            motor.step(k * dt, dt)
        return motor.omega_m

    assert speed_after(1) == pytest.approx(speed_after(500), rel=1e-4)
