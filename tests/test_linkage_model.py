"""SwashPlateLinkage model: steppers at their pulse rate, manual pulse/direction mode, feedback,
blade pitch and bad-input handling."""

import math

import numpy as np
import pytest

from ccpp_cosim.linkage import SwashPlateLinkage, kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH
from ccpp_cosim.linkage.blades import blade_pitches
from ccpp_cosim.linkage.feedback import INCH_PER_VOLT, daq_step
from ccpp_cosim.model import ModelError

DT = 1e-3


def run(model, duration, dt=DT, until=None):
    """Step ``model`` for ``duration`` s; return the time at which ``until(model)`` first held."""
    t, hit = 0.0, None
    for _ in range(int(round(duration / dt))):
        model.step(t, dt)
        t += dt
        if hit is None and until is not None and until(model):
            hit = t
    return hit


def pulses(model):
    return np.array([model.pulses_1, model.pulses_2, model.pulses_3])


@pytest.mark.parametrize("rate", [1600.0, 3200.0])
def test_fig_13_setting_is_reached_at_the_rate_the_pulse_rate_allows(rate):
    model = SwashPlateLinkage(max_pulse_rate=rate)
    model.initialize(0.0)
    start = pulses(model)
    target = np.round(kinematics.inverse(29.0, -20.0, 0.0) * PULSES_PER_INCH)
    expected = np.max(np.abs(target - start)) / rate          # s: longest way at the pulse rate
    model.collective_cmd, model.cyclic1_cmd, model.cyclic2_cmd = 29.0, -20.0, 0.0
    reached = run(model, expected + 0.2, until=lambda m: m.in_position)
    assert reached == pytest.approx(expected, abs=DT + 1.0 / rate)
    assert np.array_equal(pulses(model), target)
    assert model.collective == pytest.approx(29.0, abs=0.05)   # one pulse ≈ 0.034° collective
    assert model.cyclic1 == pytest.approx(-20.0, abs=0.05)
    # cyclic 2 goes as the square root of the tilt near its axis: half a pulse (1.6e-4 in) of
    # actuator 2/3 gives up to sqrt(1.6e-4/0.30) · 20° ≈ 0.5°
    assert abs(model.cyclic2) < 0.5
    # halfway in time the longest-travel actuator is halfway
    model2 = SwashPlateLinkage(max_pulse_rate=rate, collective_cmd=29.0, cyclic1_cmd=-20.0)
    model2.initialize(0.0)
    run(model2, expected / 2)
    longest = np.argmax(np.abs(target - start))
    assert (pulses(model2) - start)[longest] == pytest.approx((target - start)[longest] / 2,
                                                              abs=rate * DT + 1)


def test_manual_mode_counts_pulses_at_the_commanded_rate_and_direction():
    model = SwashPlateLinkage(manual=True, pulse_rate_1=1000.0, direction_1=1,
                              pulse_rate_2=333.3, direction_2=-1, pulse_rate_3=500.0, direction_3=0)
    model.initialize(0.0)
    start = pulses(model)
    run(model, 0.3)
    moved = pulses(model) - start
    assert moved[0] == 300                                        # 1000 pulse/s · 0.3 s
    assert moved[1] == pytest.approx(-0.3 * 333.3, abs=1)        # fractions carried over
    assert moved[2] == 0                                          # hold
    assert model.L_1 == pytest.approx(model.pulses_1 / 3200)
    assert model.collective < 0 and model.cyclic1 > 0            # extending 1 tilts +cyclic 1


def test_travel_limit_stops_the_actuator():
    model = SwashPlateLinkage(manual=True, pulse_rate_2=3200.0, direction_2=-1, L_min=-0.1,
                              overtravel=90.0)
    model.initialize(0.0)
    run(model, 0.2)
    assert model.pulses_2 == math.ceil(-0.1 * 3200)
    assert model.at_limit


def test_linkage_reach_stalls_moves_outwards_but_lets_them_back():
    model = SwashPlateLinkage(manual=True, pulse_rate_1=3200.0, direction_1=-1, overtravel=2.0,
                              L_min=-1.0)
    model.initialize(0.0)
    run(model, 1.0)                       # retracting 1 alone: collective up, cyclic 1 down
    assert model.at_limit
    assert max(model.collective - 29.0, -20.0 - model.cyclic1) == pytest.approx(2.0, abs=0.1)
    held = model.pulses_1
    model.direction_1 = 1                 # back towards the range: moves again
    run(model, 0.05)
    assert model.pulses_1 > held and not model.at_limit


def test_feedback_voltages_and_measured_settings():
    model = SwashPlateLinkage(collective_0=10.0, cyclic1_0=-5.0, cyclic2_0=12.0)
    model.initialize(0.0)
    for j in (1, 2, 3):
        v = getattr(model, f"V_pot_{j}")
        assert v / daq_step() == pytest.approx(round(v / daq_step()), abs=1e-6)   # on a code
        extension = getattr(model, f"L_{j}") + model.L_pot_neutral
        assert INCH_PER_VOLT * v == pytest.approx(extension, abs=INCH_PER_VOLT * daq_step())
    assert (model.collective_meas, model.cyclic1_meas, model.cyclic2_meas) == pytest.approx(
        (model.collective, model.cyclic1, model.cyclic2), abs=0.02)
    assert (model.collective, model.cyclic1, model.cyclic2) == pytest.approx((10, -5, 12), abs=0.05)


def test_noise_is_seeded_and_has_the_set_spread():
    def voltages(seed):
        model = SwashPlateLinkage(noise_std=0.01, seed=seed)
        model.initialize(0.0)
        samples = []
        for k in range(400):
            model.step(k * DT, DT)
            samples.append(model.V_pot_1)
        return np.array(samples)

    first, again, other = voltages(1), voltages(1), voltages(2)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    assert np.std(first) == pytest.approx(0.01, rel=0.15)
    assert np.mean(first) == pytest.approx(5.0, abs=0.003)


def test_blade_pitch_outputs_follow_eq_1_at_the_shaft_angle():
    model = SwashPlateLinkage(collective_0=29.0, cyclic1_0=-20.0, shaft_angle=0.7)
    model.initialize(0.0)
    expected = blade_pitches(*np.radians([model.collective, model.cyclic1, model.cyclic2]), 0.7)
    got = [getattr(model, f"blade_pitch_{i}") for i in (1, 2, 3, 4)]
    assert got == pytest.approx(expected)
    assert got[0] == pytest.approx(math.radians(model.collective + model.cyclic1 * math.cos(0.7)
                                                + model.cyclic2 * math.sin(0.7)))


def test_out_of_range_commands_are_clamped_with_a_warning():
    model = SwashPlateLinkage(collective_cmd=40.0, cyclic1_cmd=-25.0)
    model.initialize(0.0)
    model.step(0.0, DT)
    assert model.cmd_clamped and any("clamped" in w for w in model.warnings)
    run(model, 1.0)
    assert model.in_position
    assert (model.collective, model.cyclic1) == pytest.approx((29.0, -20.0), abs=0.05)


def test_pulse_rate_above_the_maximum_saturates_with_a_warning():
    model = SwashPlateLinkage(manual=True, pulse_rate_1=1e6, direction_1=1, max_pulse_rate=2000.0)
    model.initialize(0.0)
    start = model.pulses_1
    model.step(0.0, 0.01)
    assert model.pulses_1 - start == 20 and "saturated" in model.warnings[0]


@pytest.mark.parametrize("name, value, match", [
    ("pulse_rate_2", -1.0, "pulse_rate_2 = -1.0"),
    ("direction_3", 2, "direction_3 = 2"),
    ("collective_cmd", float("nan"), "collective_cmd = nan"),
    ("shaft_angle", float("inf"), "shaft_angle = inf"),
])
def test_bad_inputs_raise_model_error_naming_them(name, value, match):
    model = SwashPlateLinkage(manual=True)
    model.initialize(0.0)
    setattr(model, name, value)
    with pytest.raises(ModelError, match=match):
        model.step(0.0, DT)


@pytest.mark.parametrize("values, match", [
    ({"max_pulse_rate": 0.0}, "max_pulse_rate"),
    ({"noise_std": -1.0}, "noise_std"),
    ({"L_min": 0.2}, "L_min"),
    ({"collective_0": 30.0}, "initial settings"),
    ({"daq_bits": 0}, "daq_bits"),
])
def test_bad_parameters_are_refused_at_initialisation(values, match):
    with pytest.raises(ModelError, match=match):
        SwashPlateLinkage(**values).initialize(0.0)
