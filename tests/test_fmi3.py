"""FMI 3.0 builds (pythonfmu3, with the project's FMI 3.0 runtime) of every FMU: validated by fmpy
and run by fmpy's FMI 3.0 host.

Each FMU's outputs must equal its model class stepped directly in Python on the same
communication points (the wrapper adds nothing), and the lag FMU its closed form
``y = K·(1 − exp(−t/T))``. Native hosts and abuse: tests/test_fmi3_runtime.py.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("pythonfmu3", reason="pythonfmu3 not installed (pip install pythonfmu3==0.3.4)")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ccpp_cosim.build import discover, fmu_source  # noqa: E402
from robustness.fmi3 import built_fmi3  # noqa: E402

LAG_WRAPPER = Path(__file__).resolve().parent / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
STEPS = 40
# Inputs that make each FMU's outputs move (names missing from an FMU are left out).
EXCITATION = {
    "lag": {"u": 1.0},
    "bldc": {"v_ref": 5.0},
    "propeller": {"omega": 60.0, "collective": 10.0, "v_axial": 0.5},
    "linkage": {"collective_cmd": 5.0},
    "controller": {"speed_setpoint_rpm": 1000.0},
    "vehicle": {"thrust": 5.0},
}
NEEDS_RIG = {"hwproxy"}  # stops at initialisation without its rig


SOURCES = {"lag": fmu_source(LAG_WRAPPER), **discover()}  # a broken discovery is a collection error


@pytest.fixture(scope="module")
def built():
    return {name: built_fmi3(source) for name, source in SOURCES.items()}


def run_fmu3(fmu: Path, dt: float, steps: int, start: dict[str, float]) -> dict[str, np.ndarray]:
    """fmpy's FMI 3.0 slave, stepped at t = k·dt with step dt; Float64 outputs after init and
    after every step."""
    description = read_model_description(str(fmu))
    variables = {v.name: v for v in description.modelVariables}
    outputs = [v for v in description.modelVariables
               if v.causality == "output" and v.type == "Float64"]
    unzipped = extract(str(fmu))
    slave = FMU3Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName="fmi3")
    try:
        slave.instantiate()
        for name, value in start.items():
            slave.setFloat64([variables[name].valueReference], [float(value)])
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        rows = [slave.getFloat64([v.valueReference for v in outputs])]
        for k in range(steps):
            slave.doStep(k * dt, dt)
            rows.append(slave.getFloat64([v.valueReference for v in outputs]))
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    data = np.asarray(rows, dtype=float)
    return {v.name: data[:, i] for i, v in enumerate(outputs)}


def run_model(model_class, dt: float, steps: int, start: dict[str, float]):
    """The model class itself, no FMI, on the same communication points."""
    model = model_class()
    model.set_values(start)
    model.initialize(0.0)
    names = [v.name for v in model_class.variables if v.causality == "output" and v.type == "Real"]
    rows = [[float(getattr(model, n)) for n in names]]
    for k in range(steps):
        model.step(k * dt, dt)
        rows.append([float(getattr(model, n)) for n in names])
    data = np.asarray(rows, dtype=float)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.mark.parametrize("name", list(SOURCES))
def test_fmi3_fmu_validates_and_declares_the_models_variables(built, name):
    fmu = built[name]
    assert validate_fmu(str(fmu)) == []
    description = read_model_description(str(fmu))
    assert description.fmiVersion == "3.0"
    cosim = description.coSimulation
    assert cosim.modelIdentifier == SOURCES[name].model_identifier
    variable_step = SOURCES[name].model_class.step_sequence_invariant
    assert cosim.canHandleVariableCommunicationStepSize == variable_step
    assert not cosim.canGetAndSetFMUstate
    declared = {v.name: (v.type, v.causality, v.unit) for v in description.modelVariables}
    assert declared.pop("time") == ("Float64", "independent", "s")
    expected = {v.name: (FMI3_TYPES[v.type], v.causality, v.unit if v.type == "Real" else None)
                for v in SOURCES[name].model_class.variables}
    assert declared == expected
    units = {u.name for u in description.unitDefinitions}
    assert {unit for _, _, unit in declared.values() if unit} <= units


@pytest.mark.parametrize("name", [n for n in SOURCES if n not in NEEDS_RIG])
def test_fmi3_fmu_runs_as_its_model(built, name):
    fmu = built[name]
    model_class = SOURCES[name].model_class
    dt = float(model_class.default_step)
    names = {v.name for v in model_class.variables}
    start = {k: v for k, v in EXCITATION.get(name, {}).items() if k in names}
    theirs = run_fmu3(fmu, dt, STEPS, start)
    ours = run_model(model_class, dt, STEPS, start)
    assert theirs.keys() == ours.keys()
    for signal in ours:
        np.testing.assert_allclose(theirs[signal], ours[signal], rtol=0, atol=1e-12,
                                   err_msg=signal)
    if start:  # a comparison of outputs at rest would prove little
        assert any(np.any(values != 0.0) for values in theirs.values())


@pytest.mark.parametrize("name", list(SOURCES))
def test_fmi3_fmu_carries_the_projects_runtime_and_computed_outputs(built, name):
    """The loader and the project's runtime in binaries/x86_64-linux (pythonfmu3's binary gone),
    outputs computed at initialisation declared so, each an InitialUnknown."""
    identifier = SOURCES[name].model_identifier
    with zipfile.ZipFile(built[name]) as archive:
        linux = sorted(n for n in archive.namelist() if n.startswith("binaries/x86_64-linux/"))
        description = ET.fromstring(archive.read("modelDescription.xml"))
    assert linux == [f"binaries/x86_64-linux/{identifier}.runtime.so",
                     f"binaries/x86_64-linux/{identifier}.so"]
    outputs = [v for v in description.find("ModelVariables") if v.get("causality") == "output"]
    assert outputs and all(v.get("initial") == "calculated" and v.get("start") is None
                           for v in outputs)
    structure = description.find("ModelStructure")
    declared = [e.get("valueReference") for e in structure.iter("Output")]
    unknowns = [e.get("valueReference") for e in structure.iter("InitialUnknown")]
    assert declared == unknowns == [v.get("valueReference") for v in outputs]


def test_fmi3_lag_simulated_by_fmpy_matches_closed_form(built):
    result = simulate_fmu(str(built["lag"]), stop_time=0.3, step_size=0.01, output_interval=0.01,
                          start_values={"u": 1.0, "K": 2.0, "T": 0.05})
    np.testing.assert_allclose(result["y"], 2.0 * (1.0 - np.exp(-result["time"] / 0.05)),
                               rtol=0, atol=1e-12)


def test_fmi3_lag_matches_closed_form(built):
    dt, gain, time_constant = 0.01, 2.0, 0.05
    result = run_fmu3(built["lag"], dt, 30, {"u": 1.0, "K": gain, "T": time_constant})
    time = dt * np.arange(31)
    np.testing.assert_allclose(result["y"], gain * (1.0 - np.exp(-time / time_constant)),
                               rtol=0, atol=1e-12)


def test_fmi3_bad_parameter_is_refused_at_initialisation(built):
    with pytest.raises(Exception, match="fmi3ExitInitializationMode"):
        run_fmu3(built["lag"], 0.01, 1, {"T": -1.0})
