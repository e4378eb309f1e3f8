"""The exported SSP system in other masters: libcosimpy and ecospy read the archive themselves.

Neither reads our vendor annotation, so both run :func:`as_plain_ssp` of the system (events at
the start as start values, later events gone), and both step Jacobi-fashion (every FMU from the
outputs of the previous step): they are compared with our master on the same archive with
``algorithm="jacobi"``, at the same step, to 1e-9. Two systems: three first-order lags (closed
form for the first, and the one-step delay of Jacobi coupling for the second), and the CCPP
default system (average-value motor) for 50 steps.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy.ssp
import numpy as np
import pytest
from fmpy import read_model_description
from lxml import etree

from ccpp_cosim import systems
from ccpp_cosim.build import build_fmu, discover
from ccpp_cosim.export.interop import Trajectory, max_difference
from ccpp_cosim.export.ssp import as_plain_ssp, export_ssp
from ccpp_cosim.master import load_system, parse_system, read_results, run_system
from ccpp_cosim.master.spec import SystemSpec
from ccpp_cosim.master.ssp import load_ssp

TOLERANCE = 1e-9
SCHEMA_DIR = Path(fmpy.ssp.__file__).parent / "schema"
NS = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
LAG_STEP, LAG_STEPS, T1, T2, T_CHANGE = 0.01, 50, 0.1, 0.05, 0.25
CCPP_STEPS = 50

needs_libcosimpy = pytest.mark.skipif(
    not __import__("importlib").util.find_spec("libcosimpy"),
    reason="libcosimpy not installed (pip install libcosimpy==0.0.6)")


@pytest.fixture
def ecos_temp(monkeypatch, tmp_path):
    """ecos unpacks an SSP into $TMPDIR/ecos_ssp_<uuid> and never removes it: point it (its
    native code reads $TMPDIR at each call) at this test's folder while it runs."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))


def ecospy_or_skip():
    return pytest.importorskip("ecospy", reason="ecospy not installed (pip install "
                                                "ecospy==0.7.2; needs Debian's libtbb12)")


def lag_system(fmu: Path) -> dict:
    return {
        "system": {"name": "lag3", "step": LAG_STEP, "stop_time": LAG_STEP * LAG_STEPS},
        "components": {
            "lag1": {"fmu": str(fmu), "parameters": {"T": T1}},
            "lag2": {"fmu": str(fmu), "parameters": {"T": T2}},
            "lag3": {"fmu": str(fmu), "parameters": {"T": 0.2, "K": 2.0}},
        },
        "connections": [{"from": "lag1.y", "to": "lag2.u"}, {"from": "lag2.y", "to": "lag3.u"}],
        "events": [{"time": 0.0, "set": "lag1.u", "value": 1.0},
                   {"time": T_CHANGE, "set": "lag1.u", "value": 0.5}],
        "outputs": {"signals": ["lag1.y", "lag2.y", "lag3.y"]},
    }


@pytest.fixture(scope="module")
def lag_ssp(lag_fmu, tmp_path_factory) -> Path:
    return export_ssp(parse_system(lag_system(lag_fmu)),
                      tmp_path_factory.mktemp("lag_ssp") / "lag3.ssp")


@pytest.fixture(scope="module")
def ccpp_ssp(tmp_path_factory) -> Path:
    """The default system with its FMUs built here, cut to CCPP_STEPS steps."""
    root = tmp_path_factory.mktemp("ccpp_ssp")
    spec = load_system(systems.resolve(None))
    names = {c.fmu for c in spec.components}
    for name, source in discover().items():
        if name in names:
            build_fmu(source, root / "fmus")
    spec = spec.with_changes(stop_time=spec.start_time + CCPP_STEPS * spec.step)
    return export_ssp(spec, root / "ccpp.ssp", fmu_dir=root / "fmus")


def ours(spec: SystemSpec, out: Path, algorithm: str = "jacobi") -> Trajectory:
    columns = read_results(run_system(spec.with_changes(decimation=1), out,
                                      algorithm=algorithm).csv)[0]
    return Trajectory(columns.pop("time"), columns)


def signal_types(spec: SystemSpec) -> dict[str, str]:
    return {f"{c.name}.{v.name}": v.type for c in spec.components
            for v in read_model_description(c.fmu).modelVariables}


def assert_moving(result: Trajectory) -> None:
    assert any(np.ptp(values) > 0 for values in result.values.values())


# --- the lag chain ------------------------------------------------------------------------------

def check_lag_chain(theirs: Trajectory) -> None:
    """Independent of our master: lag1 holds u = 1 from the .ssv, so y1 = 1 − exp(−t/T1); Jacobi
    coupling gives lag2 its input y1(0) = 0 during the first step, so y2(dt) = 0."""
    k = np.searchsorted(theirs.time, LAG_STEP - 1e-12)
    np.testing.assert_allclose(theirs.values["lag1.y"], 1.0 - np.exp(-theirs.time / T1),
                               rtol=0, atol=1e-12)
    assert theirs.values["lag2.y"][k] == 0.0
    assert theirs.values["lag2.y"][k + 1] > 0.0  # T2 from the .ssv: checked through ours below


@needs_libcosimpy
def test_libcosim_runs_the_lag_ssp_as_our_jacobi_master(lag_ssp, tmp_path):
    from ccpp_cosim.export.ssp_interop import run_libcosimpy_ssp

    spec = load_ssp(lag_ssp)
    reference = ours(as_plain_ssp(spec), tmp_path / "ours")
    theirs = run_libcosimpy_ssp(lag_ssp, LAG_STEP, LAG_STEPS, list(reference.values))
    assert len(theirs.time) == LAG_STEPS
    check_lag_chain(theirs)
    assert max_difference(reference, theirs) <= TOLERANCE
    gauss_seidel = ours(as_plain_ssp(spec), tmp_path / "gs", "gauss-seidel")
    assert max_difference(gauss_seidel, theirs) > 1e-3  # libcosim does not step Gauss–Seidel


def test_ecos_runs_the_lag_ssp_as_our_jacobi_master(lag_ssp, tmp_path, ecos_temp):
    ecospy_or_skip()
    from ccpp_cosim.export.ssp_interop import run_ecospy_ssp

    reference = ours(as_plain_ssp(load_ssp(lag_ssp)), tmp_path / "ours")
    theirs = run_ecospy_ssp(lag_ssp, LAG_STEP, LAG_STEPS, list(reference.values))
    assert len(theirs.time) == LAG_STEPS + 1
    check_lag_chain(theirs)
    assert max_difference(reference, theirs) <= TOLERANCE


@needs_libcosimpy
def test_events_after_the_start_exist_only_for_our_master(lag_ssp, tmp_path):
    from ccpp_cosim.export.ssp_interop import run_libcosimpy_ssp

    full = ours(load_ssp(lag_ssp), tmp_path / "full")  # our annotation: both events
    theirs = run_libcosimpy_ssp(lag_ssp, LAG_STEP, LAG_STEPS, list(full.values))
    index = np.searchsorted(full.time, theirs.time - 1e-12)
    y_ours, y_theirs = full.values["lag1.y"][index], theirs.values["lag1.y"]
    before = theirs.time <= T_CHANGE + 1e-12
    np.testing.assert_allclose(y_ours[before], y_theirs[before], rtol=0, atol=TOLERANCE)
    # after the step down to 0.5, ours relaxes towards 0.5: y − 0.5 decays with T1
    after = ~before
    y_change = 1.0 - np.exp(-T_CHANGE / T1)
    expected = 0.5 + (y_change - 0.5) * np.exp(-(theirs.time[after] - T_CHANGE) / T1)
    np.testing.assert_allclose(y_ours[after], expected, rtol=0, atol=1e-12)
    assert np.all(y_theirs[after] > y_ours[after]) and y_theirs[-1] - y_ours[-1] > 0.4


# --- the CCPP default system --------------------------------------------------------------------

def test_default_system_archive_validates_and_types_follow_the_fmus(ccpp_ssp):
    description = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureDescription.xsd"))
    values = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureParameterValues.xsd"))
    spec = load_ssp(ccpp_ssp)
    types = signal_types(spec)
    with zipfile.ZipFile(ccpp_ssp) as archive:
        assert description.validate(etree.fromstring(archive.read("SystemStructure.ssd"))), \
            description.error_log
        ssvs = [n for n in archive.namelist() if n.endswith(".ssv")]
        assert ssvs
        for name in ssvs:
            root = etree.fromstring(archive.read(name))
            assert values.validate(root), values.error_log
            component = Path(name).stem
            for parameter in root.findall(".//ssv:Parameter", NS):
                kind = etree.QName(parameter[0]).localname
                assert kind == types[f"{component}.{parameter.get('name')}"]
    original = load_system(systems.resolve(None))
    assert spec.connections == original.connections
    assert [c.parameters for c in spec.components] == [c.parameters for c in original.components]


def test_default_system_round_trip_equals_the_original(ccpp_ssp, tmp_path):
    spec = load_ssp(ccpp_ssp)
    catalog = load_system(systems.resolve(None)).with_changes(stop_time=spec.stop_time)
    fmu_dir = Path(spec.component("bldc").fmu).parent
    original = read_results(run_system(catalog, tmp_path / "original", fmu_dir=fmu_dir).csv)[0]
    loaded = read_results(run_system(spec, tmp_path / "loaded").csv)[0]
    assert original.keys() == loaded.keys()
    for name in original:
        np.testing.assert_allclose(loaded[name], original[name], rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def ccpp_jacobi(ccpp_ssp, tmp_path_factory) -> Trajectory:
    result = ours(as_plain_ssp(load_ssp(ccpp_ssp)), tmp_path_factory.mktemp("ccpp_ours"))
    assert_moving(result)
    return result


@needs_libcosimpy
def test_libcosim_runs_the_default_system_as_our_jacobi_master(ccpp_ssp, ccpp_jacobi):
    from ccpp_cosim.export.ssp_interop import run_libcosimpy_ssp

    step = load_ssp(ccpp_ssp).step
    theirs = run_libcosimpy_ssp(ccpp_ssp, step, CCPP_STEPS, list(ccpp_jacobi.values))
    assert max_difference(ccpp_jacobi, theirs) <= TOLERANCE


def test_ecos_runs_the_default_system_as_our_jacobi_master(ccpp_ssp, ccpp_jacobi, ecos_temp):
    ecospy_or_skip()
    from ccpp_cosim.export.ssp_interop import run_ecospy_ssp

    spec = load_ssp(ccpp_ssp)
    theirs = run_ecospy_ssp(ccpp_ssp, spec.step, CCPP_STEPS, list(ccpp_jacobi.values),
                            signal_types(spec))
    assert max_difference(ccpp_jacobi, theirs) <= TOLERANCE
