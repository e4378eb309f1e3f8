"""Speed loop in closed loop with the project's BLDC model (average-value mode) under a
propeller-like load: settling, steady reference from the motor equations, ramp, modes, tuning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.bldc import DEFAULTS, AmplifierMode, BldcMotor, SimulationMode
from ccpp_cosim.controller.model import DEFAULT_SPEED_B, DEFAULT_SPEED_GAINS, DEFAULT_SPEED_RAMP
from ccpp_cosim.controller.pid import PidSettings
from ccpp_cosim.controller.speed_loop import SpeedCommand, SpeedLoop
from ccpp_cosim.controller.tuning import relay_tune
from ccpp_cosim.model import ModelError

TS = 1e-3
K_Q = 7.6e-4  # N·m·s²/rad²: 3.0 N·m at 600 rpm, the order of the underwater CCPP's torque
RAD_S_PER_RPM = 2 * math.pi / 60


class Drive:
    """BldcMotor (average-value mode) with the load k_q ω|ω|; one call = one communication step."""

    def __init__(self, amp_mode: AmplifierMode = AmplifierMode.CURRENT, rpm0: float = 0.0) -> None:
        self.motor = BldcMotor(mode=int(SimulationMode.AVERAGE), amp_mode=int(amp_mode),
                               omega_0=rpm0 * RAD_S_PER_RPM)
        self.motor.initialize(0.0)
        self.t = 0.0

    def __call__(self, command: SpeedCommand) -> float:
        m = self.motor
        m.v_ref, m.enable, m.direction = command.v_ref, command.enable, command.direction
        m.T_load = K_Q * m.omega_m * abs(m.omega_m)
        m.step(self.t, TS)
        self.t += TS
        return m.hall_speed_rpm


def speed_loop(ramp: float = DEFAULT_SPEED_RAMP) -> SpeedLoop:
    settings = PidSettings(DEFAULT_SPEED_GAINS, TS, 0.0, 10.0, b=DEFAULT_SPEED_B, t_track=0.02,
                           name="speed_")
    return SpeedLoop(settings, ramp)


def closed_loop(loop: SpeedLoop, drive: Drive, setpoints, manual=None, knob=None):
    """Co-simulation order: the command from the Hall speed at t reaches the drive at t + Ts."""
    n = len(setpoints)
    manual = np.zeros(n, bool) if manual is None else manual
    knob = np.zeros(n) if knob is None else knob
    applied = SpeedCommand(0.0, False, 1)
    measured = drive.motor.hall_speed_rpm
    speeds, refs = [], []
    for k in range(n):
        command = loop.sample(float(setpoints[k]), measured, bool(manual[k]), float(knob[k]))
        measured = drive(applied)
        applied = command
        speeds.append(drive.motor.speed_rpm), refs.append(command.v_ref)
    return np.array(speeds), np.array(refs)


def step_400_to_600(amp_mode: AmplifierMode):
    setpoints = np.concatenate([np.full(400, 400.0), np.full(600, 600.0)])
    return closed_loop(speed_loop(), Drive(amp_mode, rpm0=400.0), setpoints)


def test_torque_mode_step_settles_and_the_reference_balances_the_load():
    speeds, refs = step_400_to_600(AmplifierMode.CURRENT)
    after = speeds[400:]
    assert after.max() < 600.0 + 0.05 * 200.0
    assert np.all(np.abs(after[150:] - 600.0) < 0.02 * 600.0)
    # Torque mode: i = k_ref v_ref and k_t i = k_q ω² in steady state.
    omega = 600.0 * RAD_S_PER_RPM
    assert refs[-1] == pytest.approx(K_Q * omega**2 / (DEFAULTS.kt * DEFAULTS.k_ref), rel=0.01)


def test_voltage_mode_step_settles_and_the_reference_covers_the_load():
    speeds, refs = step_400_to_600(AmplifierMode.VOLTAGE)
    assert np.all(np.abs(speeds[400 + 400:] - 600.0) < 0.02 * 600.0)
    # Voltage mode: duty = v_ref/10 V. An ideal DC machine (two phases in series) needs
    # V_bus·duty = k_e ω + 2R·i with k_t i = k_q ω²; six-step commutation only costs torque per
    # volt, so that is a lower bound on the reference the integral has to find.
    omega = 600.0 * RAD_S_PER_RPM
    current = K_Q * omega**2 / DEFAULTS.kt
    terminal = DEFAULTS.ke * omega + 2 * DEFAULTS.R * current
    ideal = DEFAULTS.v_ref_full * terminal / DEFAULTS.V_bus
    assert ideal * 0.99 <= np.mean(refs[-100:]) < 10.0


def test_ramp_limits_the_start_up_overshoot():
    # From rest the Hall estimate reads nothing until edges arrive: without the ramp a 20 N·m
    # drive on the motor's small inertia overshoots far; with it, a few per cent.
    with_ramp, _ = closed_loop(speed_loop(), Drive(), np.full(400, 300.0))
    without, _ = closed_loop(speed_loop(ramp=0.0), Drive(), np.full(400, 300.0))
    assert with_ramp.max() < 300.0 * 1.10
    assert without.max() > 300.0 * 1.30
    assert with_ramp[-1] == pytest.approx(300.0, rel=0.02)


def test_default_gains_are_ziegler_nichols_pi_of_the_relay_experiment():
    # The documented derivation: relay ±30 % of the holding reference at 300 rpm on the motor
    # model, with the one-step co-simulation delay, then the classic PI rule.
    rpm = 300.0
    drive = Drive(rpm0=rpm)
    bias = K_Q * (rpm * RAD_S_PER_RPM) ** 2 / (DEFAULTS.kt * DEFAULTS.k_ref)
    held = [SpeedCommand(bias, True, 1)]

    def delayed_plant(u: float, dt: float) -> float:
        y = drive(held[0])
        held[0] = SpeedCommand(u, True, 1)
        return y

    gains, result = relay_tune(delayed_plant, "PI", y0=rpm, setpoint=rpm, bias=bias,
                               relay_amplitude=0.3 * bias, dt=TS, duration=0.6)
    assert DEFAULT_SPEED_GAINS.kp == pytest.approx(gains.kp, rel=0.05)
    assert DEFAULT_SPEED_GAINS.ki == pytest.approx(gains.ki, rel=0.05)


def test_negative_setpoint_reverses_direction_and_holds_the_speed():
    speeds, refs = closed_loop(speed_loop(), Drive(), np.full(500, -400.0))
    assert speeds[-1] == pytest.approx(-400.0, rel=0.02)
    assert refs[-1] > 0.0


def test_manual_knob_passes_through_and_the_return_to_auto_is_bumpless():
    n = 700
    manual = np.arange(n) < 400
    speeds, refs = closed_loop(speed_loop(), Drive(), np.full(n, 500.0), manual, np.full(n, 0.8))
    assert np.all(refs[:400] == 0.8)
    # The reference tracked the measured speed and the integral the knob: no jump at the switch.
    assert abs(refs[400] - refs[399]) < 0.02
    assert speeds[-1] == pytest.approx(500.0, rel=0.02)


def test_zero_setpoint_disables_the_drive_and_a_restart_starts_from_zero():
    loop = speed_loop(ramp=0.0)
    command = loop.sample(0.0, 300.0)
    assert (command.v_ref, command.enable) == (0.0, False)
    command = loop.sample(500.0, 300.0)
    assert command.enable
    # The integral tracked v_ref = 0, so the restart is 0 plus the setpoint step's kick Kp·b·Δr.
    assert command.v_ref == pytest.approx(DEFAULT_SPEED_GAINS.kp * DEFAULT_SPEED_B * 500.0)


def test_ramp_moves_the_reference_at_the_set_rate():
    loop = speed_loop(ramp=2000.0)
    loop.sample(500.0, 100.0)  # starts from the measured speed
    for _ in range(50):
        loop.sample(500.0, 100.0)
    assert loop.reference_rpm == pytest.approx(100.0 + 2000.0 * 50 * TS)


@pytest.mark.parametrize("args, name", [((500.0, math.nan), "hall_speed_rpm"),
                                        ((math.inf, 0.0), "speed_setpoint_rpm"),
                                        ((500.0, 0.0, True, 11.0), "speed_knob_V")])
def test_bad_inputs_raise_model_error(args, name):
    with pytest.raises(ModelError, match=name):
        speed_loop().sample(*args)


def test_bad_limits_and_ramp_are_refused():
    with pytest.raises(ModelError, match="v_ref limits"):
        SpeedLoop(PidSettings(DEFAULT_SPEED_GAINS, TS, 0.0, 12.0, name="speed_"))
    with pytest.raises(ModelError, match="ramp_rate"):
        SpeedLoop(PidSettings(DEFAULT_SPEED_GAINS, TS, 0.0, 10.0, name="speed_"), -1.0)
