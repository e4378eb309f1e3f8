"""SSP 1.0 export (``ccpp-cosim export-ssp``) and import (``run`` of an .ssp/.ssd).

The exported archive is checked against the SSP 1.0 XML schemas that fmpy ships and against the
FMU's own model description (connectors, types, units); the round trip system → .ssp → load_ssp
must run exactly as the original, and the first lag must follow its closed form, which proves that
the .ssv parameters reach the FMU.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import fmpy.ssp
import numpy as np
import pytest
from fmpy import read_model_description
from lxml import etree

from ccpp_cosim.cli import main
from ccpp_cosim.export.ssp import SspExportError, as_plain_ssp, export_ssp, lost_in_plain_ssp
from ccpp_cosim.master import SystemFileError, load_system, parse_system, read_results, run_system
from ccpp_cosim.master.ssp import load_ssp

SCHEMA_DIR = Path(fmpy.ssp.__file__).parent / "schema"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
T1, T2, T3, K3 = 0.1, 0.05, 0.2, 2.0
T_CHANGE = 0.25


def lag_system(fmu: str, stop: float = 0.5, step: float = 0.01) -> dict:
    """Three lags in series; lag1's input steps to 1 at t = 0 and to 0.5 at T_CHANGE."""
    return {
        "system": {"name": "lag3", "description": "three lags", "step": step,
                   "stop_time": stop, "algorithm": "gauss-seidel"},
        "components": {
            "lag1": {"fmu": fmu, "parameters": {"T": T1}},
            "lag2": {"fmu": fmu, "parameters": {"T": T2}, "rate": 2},
            "lag3": {"fmu": fmu, "parameters": {"T": T3, "K": K3}, "start": {"y0": 0.25}},
        },
        "connections": [{"from": "lag1.y", "to": "lag2.u"}, {"from": "lag2.y", "to": "lag3.u"}],
        "events": [{"time": 0.0, "set": "lag1.u", "value": 1.0},
                   {"time": T_CHANGE, "set": "lag1.u", "value": 0.5}],
        "outputs": {"signals": ["lag1.y", "lag2.y", "lag3.y"], "decimation": 1},
        "plots": [{"title": "lags", "panels": [["lag1.y", "lag2.y"], ["lag3.y"]]}],
    }


@pytest.fixture(scope="module")
def system(lag_fmu):
    return parse_system(lag_system(str(lag_fmu)))


@pytest.fixture(scope="module")
def archive(system, tmp_path_factory) -> Path:
    return export_ssp(system, tmp_path_factory.mktemp("ssp") / "lag3.ssp")


def schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(file=str(SCHEMA_DIR / name))


def read_member(archive: Path, name: str) -> etree._Element:
    with zipfile.ZipFile(archive) as zipped:
        return etree.fromstring(zipped.read(name))


def results(run) -> dict[str, np.ndarray]:
    return read_results(run.csv)[0]


# --- the archive ---------------------------------------------------------------------------------

def test_ssd_and_ssv_validate_against_the_ssp_1_0_schemas(archive):
    ssd = read_member(archive, "SystemStructure.ssd")
    description = schema("SystemStructureDescription.xsd")
    assert description.validate(ssd), description.error_log
    values = schema("SystemStructureParameterValues.xsd")
    with zipfile.ZipFile(archive) as zipped:
        ssvs = [n for n in zipped.namelist() if n.endswith(".ssv")]
    assert sorted(ssvs) == ["resources/lag1.ssv", "resources/lag2.ssv", "resources/lag3.ssv"]
    for name in ssvs:
        assert values.validate(read_member(archive, name)), values.error_log


def test_archive_holds_each_fmu_once_and_components_point_to_it(archive, lag_fmu):
    with zipfile.ZipFile(archive) as zipped:
        fmus = [n for n in zipped.namelist() if n.endswith(".fmu")]
        assert fmus == ["resources/CcppTestLag.fmu"]
        assert zipped.read(fmus[0]) == lag_fmu.read_bytes()
    ssd = read_member(archive, "SystemStructure.ssd")
    components = ssd.findall(".//ssd:Component", NS)
    assert [c.get("name") for c in components] == ["lag1", "lag2", "lag3"]
    assert {c.get("source") for c in components} == {"resources/CcppTestLag.fmu"}


def test_connectors_carry_the_fmus_kind_type_and_unit(archive, lag_fmu):
    ssd = read_member(archive, "SystemStructure.ssd")
    expected = {v.name: (v.causality, v.type, v.unit)
                for v in read_model_description(str(lag_fmu)).modelVariables
                if v.causality in ("input", "output", "parameter")}
    assert expected  # the lag has inputs, outputs and parameters
    for component in ssd.findall(".//ssd:Component", NS):
        found = {}
        for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
            (typed,) = list(connector)
            found[connector.get("name")] = (connector.get("kind"),
                                            etree.QName(typed).localname, typed.get("unit"))
        assert found == expected
    units = {u.get("name"): u.find("ssc:BaseUnit", NS).attrib
             for u in ssd.findall("ssd:Units/ssc:Unit", NS)}
    assert dict(units["s"]) == {"s": "1"}  # the time constant's unit, in SI base units
    used = {unit for _, _, unit in expected.values() if unit}
    assert used <= set(units)


def test_connections_experiment_and_step(archive, system):
    ssd = read_member(archive, "SystemStructure.ssd")
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                    c.get("endConnector")) for c in ssd.findall(".//ssd:Connection", NS)]
    assert connections == [(*c.source, *c.target) for c in system.connections]
    experiment = ssd.find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("startTime")) == 0.0
    assert float(experiment.get("stopTime")) == 0.5
    step = experiment.find(".//osp:FixedStepAlgorithm", NS).get("baseStepSize")
    assert float(step) == 0.01


def test_parameter_sets_hold_parameters_start_values_and_initial_events(archive):
    ssd = read_member(archive, "SystemStructure.ssd")
    for component in ssd.findall(".//ssd:Component", NS):
        (binding,) = component.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        assert binding.get("source") == f"resources/{component.get('name')}.ssv"

    def values(name):
        ssv = read_member(archive, f"resources/{name}.ssv")
        assert ssv.get("name") == "parameters"
        return {p.get("name"): (etree.QName(p[0]).localname, float(p[0].get("value")))
                for p in ssv.findall(".//ssv:Parameter", NS)}

    # lag1.u = 1 is the event at t = 0, applied as a start value for tools without our annotation
    assert values("lag1") == {"T": ("Real", T1), "u": ("Real", 1.0)}
    assert values("lag2") == {"T": ("Real", T2)}
    assert values("lag3") == {"T": ("Real", T3), "K": ("Real", K3), "y0": ("Real", 0.25)}


def test_export_is_reproducible(system, archive, tmp_path):
    again = export_ssp(system, tmp_path / "again.ssp")
    assert again.read_bytes() == archive.read_bytes()


def test_what_plain_ssp_tools_lose_is_listed(system):
    lost = lost_in_plain_ssp(system)
    assert any("event at t = 0.25 s: lag1.u = 0.5" in line for line in lost)
    assert any("gauss-seidel" in line for line in lost)
    assert any("rate 2 of lag2" in line for line in lost)
    plain = as_plain_ssp(system)
    assert plain.events == () and plain.component("lag1").start == {"u": 1.0}
    assert plain.algorithm == "jacobi" and {c.rate for c in plain.components} == {1}


# --- the round trip ------------------------------------------------------------------------------

def test_load_ssp_restores_the_system(archive, system):
    loaded = load_ssp(archive)
    assert loaded.name == system.name and loaded.description == system.description
    assert loaded.connections == system.connections
    assert loaded.events == system.events
    assert (loaded.step, loaded.start_time, loaded.stop_time) == (0.01, 0.0, 0.5)
    assert loaded.algorithm == system.algorithm
    assert loaded.outputs == system.outputs and loaded.plots == system.plots
    for original in system.components:
        component = loaded.component(original.name)
        assert component.parameters == original.parameters
        assert component.start == original.start
        assert component.rate == original.rate
        assert Path(component.fmu).read_bytes() == Path(original.fmu).read_bytes()
    assert load_system(archive) == loaded  # the hook in load_system


def test_round_trip_runs_exactly_as_the_original(archive, system, tmp_path):
    original = results(run_system(system, tmp_path / "original"))
    loaded = results(run_system(load_ssp(archive), tmp_path / "loaded"))
    assert original.keys() == loaded.keys()
    for name in original:
        np.testing.assert_allclose(loaded[name], original[name], rtol=0, atol=1e-12)
    time = loaded["time"]
    before = time <= T_CHANGE + 1e-12
    # lag1 is exact for a held input: the .ssv's T and the t = 0 event both reached the FMU
    np.testing.assert_allclose(loaded["lag1.y"][before], 1.0 - np.exp(-time[before] / T1),
                               rtol=0, atol=1e-12)
    assert loaded["lag1.y"][-1] < loaded["lag1.y"][before][-1]  # the later event too


def test_ssd_in_an_unpacked_folder_loads_in_place(archive, system, tmp_path):
    with zipfile.ZipFile(archive) as zipped:
        zipped.extractall(tmp_path / "unpacked")
    ssd = tmp_path / "unpacked" / "SystemStructure.ssd"
    loaded = load_system(ssd)
    assert loaded.component("lag1").fmu == str(tmp_path / "unpacked" / "resources"
                                               / "CcppTestLag.fmu")
    assert loaded.events == system.events


def test_wrapper_components_are_built_into_the_archive(lag_fmu, tmp_path):
    wrapper = Path(__file__).parent / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
    spec = parse_system(lag_system(str(wrapper)))
    out = export_ssp(spec, tmp_path / "wrapped.ssp", fmu_dir=lag_fmu.parent)
    loaded = load_ssp(out)
    assert Path(loaded.component("lag2").fmu).read_bytes() == lag_fmu.read_bytes()


# --- errors and the command line -----------------------------------------------------------------

def test_in_process_only_components_cannot_be_exported(lag_fmu, tmp_path):
    data = lag_system(str(lag_fmu))
    data["components"]["source"] = {"model": "ccpp_cosim.blocks:StepSource"}
    with pytest.raises(SspExportError, match=r"source: in-process model"):
        export_ssp(parse_system(data), tmp_path / "x.ssp")
    assert not (tmp_path / "x.ssp").exists()


def test_cli_reports_a_model_only_system_as_one_line(tmp_path, capsys):
    code = main(["export-ssp", "lag-chain", "--out", str(tmp_path / "lag-chain.ssp")])
    error = capsys.readouterr().err
    assert code == 1
    assert error.count("\n") == 1 and "components: source" in error


def test_cli_export_then_run_the_archive(lag_fmu, tmp_path, capsys):
    import json

    system_file = tmp_path / "lags.json"
    data = lag_system(str(lag_fmu), stop=0.1)
    data.pop("plots")
    system_file.write_text(json.dumps(data), encoding="utf-8")
    archive = tmp_path / "lags.ssp"
    assert main(["export-ssp", str(system_file), "--out", str(archive)]) == 0
    assert "event at t = 0.25 s" in capsys.readouterr().out
    out = tmp_path / "run"
    assert main(["run", str(archive), "--out", str(out), "--no-plots", "--no-progress"]) == 0
    columns = read_results(out / "lag3.csv")[0]
    np.testing.assert_allclose(columns["lag1.y"], 1.0 - np.exp(-columns["time"] / T1),
                               rtol=0, atol=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lags.json", "lags.ssp", "run"]


@pytest.mark.parametrize("content, message", [
    (b"not a zip", "not an SSP archive"),
    (None, "no SystemStructure.ssd"),
])
def test_broken_archives_are_reported(tmp_path, content, message):
    path = tmp_path / "broken.ssp"
    if content is None:
        with zipfile.ZipFile(path, "w") as zipped:
            zipped.writestr("resources/readme.txt", "nothing")
    else:
        path.write_bytes(content)
    with pytest.raises(SystemFileError, match=message):
        load_system(path)


def test_missing_fmu_in_ssd_is_reported(archive, tmp_path):
    with zipfile.ZipFile(archive) as zipped:
        zipped.extractall(tmp_path)
    os.remove(tmp_path / "resources" / "CcppTestLag.fmu")
    with pytest.raises(SystemFileError, match="lag1.*no such file resources/CcppTestLag.fmu"):
        load_system(tmp_path / "SystemStructure.ssd")


def test_connections_to_system_connectors_are_refused(archive, tmp_path):
    with zipfile.ZipFile(archive) as zipped:
        zipped.extractall(tmp_path)
    ssd = tmp_path / "SystemStructure.ssd"
    text = ssd.read_text(encoding="utf-8")
    ssd.write_text(text.replace('startElement="lag1" ', "", 1), encoding="utf-8")
    with pytest.raises(SystemFileError, match="system's own connectors are not supported"):
        load_system(ssd)
