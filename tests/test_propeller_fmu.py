"""The propeller FMU: builds, validates, simulates, reports bad input as an FMI error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.propeller.model import Propeller

from conftest import simulate

WRAPPER = Path(__file__).resolve().parents[1] / "fmus" / "propeller" / "ccpp_propeller_fmu.py"


@pytest.fixture(scope="module")
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fmu(fmu_source(WRAPPER), tmp_path_factory.mktemp("propeller_fmu"))


def test_fmu_validates(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    units = {v.name: v.unit for v in read_model_description(str(fmu)).modelVariables}
    assert units["thrust"] == "N" and units["torque_mean"] == "N.m"
    assert units["blade_pitch_1"] == "rad" and units["collective"] == "deg"


def test_fmu_simulates_and_matches_the_model(fmu: Path) -> None:
    shaft_angle = 0.4
    azimuth = shaft_angle + 0.5 * math.pi * np.arange(4)
    pitch = np.radians(16.0) + np.radians(5.0) * np.cos(azimuth)
    start = {"omega": 45.0, "shaft_angle": shaft_angle, "pitch_input": 0, "inflow_model": 1,
             **{f"blade_pitch_{i + 1}": float(p) for i, p in enumerate(pitch)}}
    result = simulate(str(fmu), stop_time=0.05, output_interval=0.01, start_values=start)
    model = Propeller(**start)
    model.initialize(0.0)
    assert result["thrust_mean"][-1] == pytest.approx(model.thrust_mean, rel=1e-9)
    assert result["force_z"][-1] == pytest.approx(model.force_z, rel=1e-9)
    assert result["cyclic1_used"][-1] == pytest.approx(5.0, rel=1e-9)


def test_fmu_reports_non_finite_input_as_error(fmu: Path, tmp_path: Path) -> None:
    from fmpy import extract
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmu), tmp_path / "x"),
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName="propeller")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setReal([refs["omega"]], [40.0])
    slave.doStep(0.0, 1e-3)
    slave.setReal([refs["omega"]], [float("nan")])
    with pytest.raises(FMICallException, match="discard"):
        slave.doStep(1e-3, 1e-3)
    slave.freeInstance()


def test_fmu_refuses_bad_geometry_at_initialisation(fmu: Path) -> None:
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        simulate(str(fmu), stop_time=0.01, output_interval=0.01,
                     start_values={"rotor": 2, "hub_radius": 0.2, "radius": 0.1})


def test_fmu_refuses_too_many_stations_in_one_line(fmu: Path) -> None:
    """A discretisation beyond the bounded range (a step's cost grows with it) is refused at
    initialisation with one logged line naming the parameter, its value and the range."""
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode())

    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        simulate(str(fmu), stop_time=0.01, output_interval=0.01, start_values={"stations": 5000},
                 logger=logger, debug_logging=True)
    refusals = [m for m in messages if "stations = 5000" in m]
    assert refusals and all("\n" not in m.strip() and "[20, 200]" in m for m in refusals)
