"""The controller model and its FMU: sampling, open-loop closed forms, validation, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.controller.model import DEFAULT_SPEED_B, DEFAULT_SPEED_GAINS, CcppController
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.model import ModelError

from conftest import simulate

WRAPPER = Path(__file__).resolve().parents[1] / "fmus" / "controller" / "ccpp_controller_fmu.py"


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> str:
    return str(build_fmu(fmu_source(WRAPPER), tmp_path_factory.mktemp("controller_fmu")))


def test_open_loop_speed_output_is_the_pi_ramp_one_step_late():
    # Measured speed held at 0, setpoint 100 rpm: v(t_k) = Kp·b·100 + Ki·100·t_k (below 10 V),
    # and the value computed at t_k is the output after the step ending at t_k + Ts.
    m = CcppController(speed_setpoint_rpm=100.0, speed_ramp=0.0)
    m.initialize(0.0)
    assert (m.v_ref, m.enable) == (0.0, False)
    outputs = []
    for k in range(40):
        m.step(k * 1e-3, 1e-3)
        outputs.append(m.v_ref)
    t_k = np.arange(40) * 1e-3
    expected = DEFAULT_SPEED_GAINS.kp * DEFAULT_SPEED_B * 100 + DEFAULT_SPEED_GAINS.ki * 100 * t_k
    assert expected[-1] < 10.0
    assert np.allclose(outputs, expected, rtol=1e-12)
    assert m.enable and m.direction == 1


def test_communication_step_longer_than_the_sample_time_runs_every_sample():
    a = CcppController(speed_setpoint_rpm=500.0, hall_speed_rpm=450.0, speed_ramp=0.0)
    b = CcppController(speed_setpoint_rpm=500.0, hall_speed_rpm=450.0, speed_ramp=0.0)
    a.initialize(0.0), b.initialize(0.0)
    for k in range(10):
        a.step(k * 1e-3, 1e-3)
    b.step(0.0, 5e-3), b.step(5e-3, 5e-3)
    assert b.v_ref == pytest.approx(a.v_ref, rel=1e-12)


def test_pitch_outputs_drive_towards_the_inverse_kinematics_targets():
    m = CcppController(collective_cmd=29.0, cyclic1_cmd=-20.0, cyclic2_cmd=0.0)
    m.initialize(0.0)
    m.step(0.0, 1e-3)
    targets = kinematics.inverse(29.0, -20.0, 0.0)
    for j, target in enumerate(targets, start=1):
        assert getattr(m, f"L_target_{j}") == pytest.approx(target)
        assert getattr(m, f"L_measured_{j}") == pytest.approx(0.0, abs=1e-12)  # 5 V = neutral
        assert getattr(m, f"direction_{j}") == (1 if target > 0 else -1)
        assert getattr(m, f"pulse_rate_{j}") == 2000.0


def test_manual_modes_pass_through():
    m = CcppController(speed_manual=True, speed_knob_V=3.3, pitch_manual=True,
                       manual_pulse_rate_2=150.0, manual_direction_2=-1, speed_setpoint_rpm=400.0)
    m.initialize(0.0)
    m.step(0.0, 1e-3)
    assert (m.v_ref, m.enable) == (3.3, True)
    assert (m.pulse_rate_1, m.pulse_rate_2, m.direction_2) == (0.0, 150.0, -1)


def test_speed_reset_holds_the_drive_off_and_releases_without_a_jump():
    m = CcppController(speed_setpoint_rpm=400.0, hall_speed_rpm=380.0, speed_ramp=0.0)
    m.initialize(0.0)
    for k in range(20):
        m.step(k * 1e-3, 1e-3)
    m.speed_reset = True
    m.step(0.02, 1e-3)
    assert (m.v_ref, m.enable) == (0.0, False)
    m.speed_reset = False
    m.step(0.021, 1e-3)
    # Released: the integral tracked v_ref_min (I = 0 − P), so the output restarts from 0 V and
    # grows by the integral alone, Ki·Ts·e per sample.
    assert m.enable
    assert m.v_ref == pytest.approx(0.0, abs=1e-12)
    m.step(0.022, 1e-3)
    assert m.v_ref == pytest.approx(DEFAULT_SPEED_GAINS.ki * 1e-3 * 20.0, rel=1e-9)


def test_retuned_gain_takes_effect_at_the_next_sample():
    m = CcppController(speed_setpoint_rpm=400.0, hall_speed_rpm=380.0, speed_ramp=0.0,
                       speed_ki=0.0)
    m.initialize(0.0)
    m.step(0.0, 1e-3)
    assert m.v_ref == pytest.approx(DEFAULT_SPEED_GAINS.kp * 20.0)
    m.speed_kp = 2 * DEFAULT_SPEED_GAINS.kp
    m.step(1e-3, 1e-3)
    assert m.v_ref == pytest.approx(2 * DEFAULT_SPEED_GAINS.kp * 20.0)


@pytest.mark.parametrize("values, name", [
    (dict(sample_time=0.0), "sample_time"), (dict(sample_time=-1e-3), "sample_time"),
    (dict(v_ref_min=8.0, v_ref_max=2.0), "inverted"), (dict(hall_speed_rpm=math.nan), "hall_speed"),
    (dict(collective_cmd=35.0), "collective_cmd"), (dict(pitch_rate_min=5e3), "inverted"),
    (dict(speed_anti_windup=7), "speed_anti_windup"),
])
def test_bad_parameters_and_inputs_raise_model_error(values, name):
    m = CcppController(**values)
    with pytest.raises(ModelError, match=name):
        m.initialize(0.0)
        m.step(0.0, 1e-3)


def test_nan_measurement_during_a_step_raises_model_error():
    m = CcppController(speed_setpoint_rpm=300.0)
    m.initialize(0.0)
    m.step(0.0, 1e-3)
    m.V_pot_3 = math.nan
    with pytest.raises(ModelError, match="V_pot_3"):
        m.step(1e-3, 1e-3)


def test_fmu_validates_and_simulates(fmu):
    assert validate_fmu(fmu) == []
    signal = np.array([(0.0, 100.0, 0.0), (0.02, 100.0, 10.0)],
                      dtype=[("time", float), ("speed_setpoint_rpm", float),
                             ("collective_cmd", float)])
    result = simulate(fmu, stop_time=0.02, output_interval=1e-3, input=signal,
                          start_values={"speed_ramp": 0.0},
                          output=["v_ref", "enable", "direction_1", "L_target_1"])
    assert result["v_ref"][-1] == pytest.approx(
        DEFAULT_SPEED_GAINS.kp * DEFAULT_SPEED_B * 100 + DEFAULT_SPEED_GAINS.ki * 100 * 0.019,
        rel=1e-9)
    assert result["enable"][-1]


def test_fmu_refuses_bad_parameters_and_nan_inputs(fmu, tmp_path):
    with pytest.raises(Exception):
        simulate(fmu, stop_time=0.01, start_values={"sample_time": 0.0})
    with pytest.raises(Exception):
        simulate(fmu, stop_time=0.01, start_values={"v_ref_min": 9.0, "v_ref_max": 1.0})
    unzipped = extract(fmu, tmp_path / "unzipped")
    description = read_model_description(unzipped)
    refs = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName="controller")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 1e-3)
        slave.setReal([refs["hall_speed_rpm"]], [math.nan])
        with pytest.raises(FMICallException, match="discard"):
            slave.doStep(1e-3, 1e-3)
    finally:
        slave.freeInstance()


def test_fmu_in_allocation_mode_reports_the_achieved_vector(fmu):
    result = simulate(fmu, stop_time=0.01, output_interval=1e-3,
                          start_values={"allocation_on": True, "thrust_cmd": 30.0,
                                        "force_y_cmd": 3.0, "force_z_cmd": -4.0},
                          output=["thrust_achieved", "force_y_achieved", "force_z_achieved",
                                  "allocation_saturated", "collective_alloc", "speed_alloc_rpm"])
    achieved = np.array([result[name][-1] for name in
                         ("thrust_achieved", "force_y_achieved", "force_z_achieved")])
    assert np.linalg.norm(achieved - [30.0, 3.0, -4.0]) <= 0.02 * math.hypot(30.0, 3.0, 4.0)
    assert not result["allocation_saturated"][-1]
    assert 0.0 < result["collective_alloc"][-1] <= 29.0
