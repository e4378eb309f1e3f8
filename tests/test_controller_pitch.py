"""Pitch loop against the linkage's stepper actuators and 16-bit potentiometer DAQ."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.pitch_loop import PitchLoop, PitchSettings, band_is_wide_enough
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH, StepperActuator
from ccpp_cosim.linkage.feedback import PotentiometerDaq, daq_step, INCH_PER_VOLT
from ccpp_cosim.model import ModelError

TS = 1e-3
STROKE = int(1.1 * PULSES_PER_INCH)  # ± travel in pulses, beyond the −0.69 … +0.60 in needed


def rig():
    actuators = [StepperActuator(0, -STROKE, STROKE, max_rate=1e5) for _ in range(3)]
    return actuators, PotentiometerDaq()


def run(loop: PitchLoop, settings_deg, n: int, actuators=None, daq=None):
    """Co-simulation order: the command from the pots at t drives the actuators from t + Ts."""
    if actuators is None:
        actuators, daq = rig()
    pending = [(0.0, 0)] * 3
    history = []
    for _ in range(n):
        voltages = daq.read([a.displacement_in for a in actuators])
        command = loop.sample(settings_deg, voltages)
        for actuator, (rate, direction) in zip(actuators, pending):
            actuator.drive(rate, direction, TS)
        pending = list(zip(command.rates, command.directions))
        history.append(command.directions)
    return actuators, np.array(history), command


def starts(directions: np.ndarray) -> np.ndarray:
    """Number of times each actuator starts moving (hold → ±1, or a reversal)."""
    d = np.vstack([np.zeros((1, 3), int), directions])
    return np.sum((d[1:] != 0) & (d[1:] != d[:-1]), axis=0)


@pytest.mark.parametrize("proportional", [False, True])
@pytest.mark.parametrize("settings_deg", [(29.0, -20.0, 0.0), (-29.0, 0.0, 20.0),
                                          (10.0, 14.1, -14.1), (0.0, 0.0, 0.0),
                                          (-5.0, -20.0, -20.0)])
def test_every_actuator_stops_inside_its_deadband_without_chattering(settings_deg, proportional):
    settings = PitchSettings(proportional=proportional)
    assert band_is_wide_enough(settings, TS, TS)
    loop = PitchLoop(settings)
    actuators, history, command = run(loop, settings_deg, 1500)
    targets = kinematics.inverse(*settings_deg)
    quantisation_in = daq_step() * INCH_PER_VOLT
    for actuator, target in zip(actuators, targets):
        assert abs(actuator.displacement_in - target) <= settings.deadband_in + quantisation_in
    assert command.in_position
    assert np.all(history[-200:] == 0)
    # One start per actuator that had to move (none for a target inside the band): no chatter.
    needed = np.abs(targets) > settings.deadband_in + settings.hysteresis_in
    assert np.all(starts(history) == needed.astype(int))


def test_a_band_narrower_than_the_travel_per_delay_chatters():
    # The contrast: 20 000 pulse/s moves 0.0125 in over a sample and the delay, 6× the band's 2δ.
    settings = PitchSettings(rate_max=20000.0)
    assert not band_is_wide_enough(settings, TS, TS)
    _, history, _ = run(PitchLoop(settings), (29.0, -20.0, 0.0), 1500)
    assert np.any(starts(history) > 3)


def test_disturbed_actuator_restarts_only_beyond_the_hysteresis():
    settings = PitchSettings()
    loop = PitchLoop(settings)
    actuators, daq = rig()
    run(loop, (0.0, 0.0, 0.0), 50, actuators, daq)
    # Push actuator 1 off target by less than δ + h: it stays put; by more: it returns.
    actuators[0].position = int(0.0013 * PULSES_PER_INCH)
    _, history, _ = run(loop, (0.0, 0.0, 0.0), 50, actuators, daq)
    assert np.all(history[:, 0] == 0)
    actuators[0].position = int(0.0025 * PULSES_PER_INCH)
    _, history, _ = run(loop, (0.0, 0.0, 0.0), 50, actuators, daq)
    assert starts(history)[0] == 1 and history[0, 0] == -1
    assert abs(actuators[0].displacement_in - kinematics.inverse(0, 0, 0)[0]) <= 0.001 + 1e-4


def test_manual_mode_passes_pulse_commands_through():
    loop = PitchLoop(PitchSettings())
    command = loop.sample((29.0, 0.0, 0.0), [5.0] * 3, manual=True,
                          manual_rates=(100.0, 250.0, 400.0), manual_directions=(1, 0, -1))
    assert command.rates == (100.0, 0.0, 400.0)
    assert command.directions == (1, 0, -1)
    assert not command.in_position


@pytest.mark.parametrize("manual", [False, True])
def test_each_actuator_reports_its_own_position_and_error(manual):
    # Eq. 15-17 by hand: x = 0.2359 in/V * V - 0.2359 in/V * 5 V, each actuator on its own pot,
    # the error its own target less its own position (three different values each, so a
    # command that mixes up the actuators' slots cannot pass).
    settings = (10.0, 4.0, -3.0)
    volts = (4.1, 5.3, 6.2)
    loop = PitchLoop(PitchSettings())
    command = loop.sample(settings, list(volts), manual=manual, manual_rates=(50.0, 60.0, 70.0),
                          manual_directions=(1, -1, 1))
    positions = [0.2359 * v - 0.2359 * 5.0 for v in volts]
    targets = kinematics.inverse(*settings)
    np.testing.assert_allclose(command.positions, positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(command.targets, targets, rtol=0, atol=1e-12)
    np.testing.assert_allclose(command.errors, [t - x for t, x in zip(targets, positions)],
                               rtol=0, atol=1e-12)
    if manual:
        assert command.rates == (50.0, 60.0, 70.0) and command.directions == (1, -1, 1)
    else:
        assert command.directions == tuple(1 if t > x else -1 for t, x in zip(targets, positions))


@pytest.mark.parametrize("kwargs, name", [
    (dict(settings_deg=(30.0, 0.0, 0.0), pot_voltages=[5.0] * 3), "collective_cmd"),
    (dict(settings_deg=(0.0, 0.0, -21.0), pot_voltages=[5.0] * 3), "cyclic2_cmd"),
    (dict(settings_deg=(0.0, 0.0, 0.0), pot_voltages=[5.0, math.nan, 5.0]), "V_pot_2"),
    (dict(settings_deg=(0.0, 0.0, 0.0), pot_voltages=[5.0] * 3, manual=True,
          manual_rates=(-1.0, 0.0, 0.0), manual_directions=(1, 0, 0)), "manual_pulse_rate_1"),
    (dict(settings_deg=(0.0, 0.0, 0.0), pot_voltages=[5.0] * 3, manual=True,
          manual_rates=(0.0, 0.0, 0.0), manual_directions=(0, 0, 2)), "manual_direction_3"),
])
def test_bad_inputs_raise_model_error(kwargs, name):
    with pytest.raises(ModelError, match=name):
        PitchLoop(PitchSettings()).sample(**kwargs)


def test_bad_settings_raise_model_error():
    with pytest.raises(ModelError, match="pitch_deadband_in"):
        PitchLoop(PitchSettings(deadband_in=0.0))
    with pytest.raises(ModelError, match="inverted"):
        PitchLoop(PitchSettings(rate_min=3000.0, rate_max=2000.0))
