"""The linkage FMU: builds, passes fmpy's validation, runs under simulate_fmu, refuses bad input."""

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH

from conftest import simulate

WRAPPER = Path(__file__).resolve().parents[1] / "fmus" / "linkage" / "ccpp_linkage_fmu.py"


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return str(build_fmu(fmu_source(WRAPPER), tmp_path_factory.mktemp("linkage")))


def test_fmu_validates_and_declares_units(fmu):
    assert validate_fmu(fmu) == []
    units = {v.name: v.unit for v in read_model_description(fmu).modelVariables}
    assert units["L_1"] == "in" and units["blade_pitch_4"] == "rad"
    assert units["pulse_rate_3"] == "pulse/s" and units["collective_meas"] == "deg"


def test_fmu_reaches_the_fig_13_setting(fmu):
    result = simulate(fmu, stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                          start_values={"collective_cmd": 29.0, "cyclic1_cmd": -20.0,
                                        "max_pulse_rate": 3200.0})
    assert result["time"][-1] == pytest.approx(1.0)
    target = np.round(kinematics.inverse(29.0, -20.0, 0.0) * PULSES_PER_INCH)
    assert [result[f"pulses_{j}"][-1] for j in (1, 2, 3)] == list(target)
    first = np.argmax(result["in_position"] & (result["time"] > 0))
    assert result["time"][first] == pytest.approx(np.max(np.abs(target)) / 3200.0, abs=2e-3)
    assert result["collective_meas"][-1] == pytest.approx(29.0, abs=0.05)


def test_fmu_discards_a_negative_pulse_rate(fmu):
    messages = []
    result = simulate(fmu, stop_time=0.1, step_size=1e-3, debug_logging=True,
                          logger=lambda *args: messages.append(args[-1].decode()),
                          start_values={"manual": True, "pulse_rate_1": -5.0, "direction_1": 1})
    assert result["time"][-1] < 0.1          # the first step was refused (fmi2Discard)
    assert any("pulse_rate_1 = -5.0" in m for m in messages)


def test_fmu_logs_a_clamped_command_as_a_warning(fmu):
    messages = []
    result = simulate(fmu, stop_time=0.01, step_size=1e-3, debug_logging=True,
                          logger=lambda *args: messages.append(args[-1].decode()),
                          start_values={"collective_cmd": 35.0})
    assert result["time"][-1] == pytest.approx(0.01) and result["cmd_clamped"][-1]
    assert any("clamped to (29.0" in m for m in messages)
