"""The built FMUs in other tools: validators, libcosimpy, ecospy, a native C host, the ecos CLI.

Every FMU under ``fmus/`` plus two test FMUs generated here: a unit step into the first-order lag
(closed-form response ``y = K·(1 − exp(−t/T))``) and a probe that reports whether the Python it
runs in has the building interpreter's ``sys.prefix`` (so a native host gets the venv). Other
masters must give our fmpy results at the same communication step to 1e-9; the ecos CLI writes
six decimals, so it is held to 5e-7.
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import shutil
import subprocess
import sys
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from ccpp_cosim.build import build_fmu, discover, fmu_source
from ccpp_cosim.export import description_problems, interop
from ccpp_cosim.export.native_loader import (REAL_BINARY_SUFFIX, RUNTIME_SUFFIX, find_compiler,
                                             with_native_loader)

REPO = Path(__file__).resolve().parents[1]
C_HOST_SOURCE = REPO / "tests" / "c_host" / "fmi2_host.c"
PYTHONFMU_BINARIES = (Path(importlib.util.find_spec("pythonfmu").origin).parent
                      / "resources" / "binaries")
TOLERANCE = 1e-9
MAX_STEPS = 100
MIN_STEPS = 10  # the ecos CLI divides by stop/step/10 for its progress report
CLI_TOLERANCE = 5.0e-7 + 1e-9

# Inputs that make each project FMU's outputs non-trivial (the defaults leave some at rest);
# names missing from an FMU are left out.
EXCITATION: dict[str, dict[str, float]] = {
    "bldc": {"v_ref": 5.0},
    "propeller": {"omega": 60.0, "collective": 10.0, "v_axial": 0.5},
    "linkage": {"collective_cmd": 5.0},
    "controller": {"speed_setpoint_rpm": 1000.0},
}

STEP_WRAPPER = '''\
"""Interop test FMU: the first-order lag with a unit step on its input from t = 0."""
from dataclasses import replace

from ccpp_cosim.blocks import FirstOrderLag
from ccpp_cosim.fmi_slave import ModelSlave


class StepIntoLag(FirstOrderLag):
    """First-order lag whose input starts at 1 (a unit step at t = 0)."""

    variables = tuple(replace(v, start=1.0) if v.name == "u" else v
                      for v in FirstOrderLag.variables)


class CcppInteropStep(ModelSlave):
    model_class = StepIntoLag
'''

PROBE_WRAPPER = '''\
"""Interop test FMU: reports whether its Python has the build's sys.prefix."""
import sys

from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.model import Model, real

EXPECTED_PREFIX = {prefix!r}


class PrefixProbe(Model):
    """Output ``same_prefix`` [1]: 1 when sys.prefix is the building interpreter's, else 0."""

    variables = (real("same_prefix", "output", 0.0, "1", "1 if sys.prefix is the build's"),)

    def initialize(self, start_time: float) -> None:
        self.same_prefix = float(sys.prefix == EXPECTED_PREFIX)

    def step(self, t: float, dt: float) -> None:
        pass


class CcppInteropProbe(ModelSlave):
    model_class = PrefixProbe
'''


def _generated(folder: Path, name: str, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / f"{name}.py"
    script.write_text(text, encoding="utf-8")
    return script


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path | Exception]:
    """Every FMU, built once: by name, the FMU's path or the error its build raised."""
    root = tmp_path_factory.mktemp("interop")
    scripts = {
        "interop_step": _generated(root / "src" / "step", "ccpp_interop_step_fmu", STEP_WRAPPER),
        "interop_probe": _generated(root / "src" / "probe", "ccpp_interop_probe_fmu",
                                    PROBE_WRAPPER.format(prefix=sys.prefix)),
    }
    results: dict[str, Path | Exception] = {}
    for name, script in scripts.items():
        results[name] = build_fmu(fmu_source(script), root / "fmus")
    for name, source in PROJECT_FMUS.items():
        try:
            results[name] = build_fmu(source, root / "fmus")
        except Exception as error:  # reported by the tests of that FMU only
            results[name] = error
    return results


PROJECT_FMUS = discover()  # a broken discovery is a collection error, not fewer cases
ALL_FMUS = ["interop_step", *sorted(PROJECT_FMUS)]
# The hardware proxy stops at initialisation without its rig: it cannot run alone in a host, so
# its host runs are skipped by name (tests/test_hil_system.py runs it against the rig emulator).
NEEDS_RIG = {PROJECT_FMUS["hwproxy"].model_identifier}


def fmu_of(built: dict[str, Path | Exception], name: str) -> Path:
    result = built[name]
    if isinstance(result, Exception):
        pytest.fail(f"{name} did not build: {result}")
    return result


def grid(fmu: Path) -> tuple[float, int]:
    """The FMU's default step and a number of steps: its default experiment, within bounds."""
    experiment = read_model_description(str(fmu)).defaultExperiment
    dt = float(experiment.stepSize)
    return dt, max(MIN_STEPS, min(MAX_STEPS, round(float(experiment.stopTime) / dt)))


def excitation(fmu: Path, name: str) -> dict[str, float]:
    names = {v.name for v in read_model_description(str(fmu)).modelVariables}
    return {k: v for k, v in EXCITATION.get(name, {}).items() if k in names}


def reference(fmu: Path, dt: float, steps: int,
              start: dict[str, float] | None = None) -> interop.Trajectory:
    """Our result (fmpy); an FMU that does not run is a failure, except the one that needs the
    rig (``NEEDS_RIG``), skipped by name: there is nothing to compare without it."""
    if fmu.stem in NEEDS_RIG:
        pytest.skip(f"{fmu.name} needs the rig (or the rig emulator) to run")
    return interop.run_fmpy(fmu, dt, steps, start)


def assert_not_at_rest(result: interop.Trajectory) -> None:
    """A comparison of all-zero outputs would prove little."""
    assert any(np.any(values != 0.0) for values in result.values.values())


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    if find_compiler() is None:
        pytest.skip("no C compiler for the native host")
    return interop.compile_c_host(C_HOST_SOURCE, tmp_path_factory.mktemp("host") / "fmi2_host")


@pytest.fixture(scope="module")
def ecos(tmp_path_factory) -> Path:
    pytest.importorskip("ecospy", reason="ecospy not installed (pip install ecospy==0.7.2; "
                                          "needs Debian's libtbb12)")
    return interop.ecos_binaries(tmp_path_factory.mktemp("ecos"))


# --- the model description and the archive ---------------------------------------------------

@pytest.mark.parametrize("name", ALL_FMUS)
def test_description_is_complete(built, name):
    fmu = fmu_of(built, name)
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
        problems = description_problems(archive.read("modelDescription.xml"), names)
    assert problems == []
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("name", ALL_FMUS)
def test_fmutool_check_passes(built, name):
    fmutool = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    if not Path(fmutool).is_file():
        pytest.skip("fmutool not installed (pip install fmu-manipulation-toolbox==2.0)")
    result = subprocess.run([fmutool, "-input", str(fmu_of(built, name)), "-check"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "ERROR" not in result.stdout + result.stderr


@pytest.mark.parametrize("name", ALL_FMUS)
def test_capability_flags_are_honest(built, name):
    cosim = read_model_description(str(fmu_of(built, name))).coSimulation
    # variable steps only where the model declares its results independent of the step
    # sequence (tests/test_fmi_runtime.py shows the vehicle's are not)
    model = PROJECT_FMUS[name].model_class if name in PROJECT_FMUS else None
    assert cosim.canHandleVariableCommunicationStepSize == bool(
        model is not None and model.step_sequence_invariant)
    assert not cosim.canGetAndSetFMUstate
    assert not cosim.canSerializeFMUstate
    assert cosim.needsExecutionTool  # a Python installation


@pytest.mark.parametrize("name", ALL_FMUS)
def test_loader_replaces_only_the_linux_binary(built, name):
    """linux64: the loader and the project's runtime behind it, no pythonfmu binary; win64 is
    left as pythonfmu made it."""
    fmu = fmu_of(built, name)
    identifier = read_model_description(str(fmu)).coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
        runtime = archive.read(f"binaries/linux64/{identifier}{RUNTIME_SUFFIX}")
        loader = archive.read(f"binaries/linux64/{identifier}.so")
        windows = archive.read(f"binaries/win64/{identifier}.dll")
    pythonfmu = (PYTHONFMU_BINARIES / "linux64" / "libpythonfmu-export.so").read_bytes()
    assert f"binaries/linux64/{identifier}{REAL_BINARY_SUFFIX}" not in names
    assert windows == (PYTHONFMU_BINARIES / "win64" / "pythonfmu-export.dll").read_bytes()
    assert loader[:4] == b"\x7fELF" and loader != pythonfmu
    assert runtime[:4] == b"\x7fELF" and runtime not in (loader, pythonfmu)


FMI2_COSIMULATION_FUNCTIONS = (
    "GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance SetupExperiment "
    "EnterInitializationMode ExitInitializationMode Terminate Reset GetReal GetInteger GetBoolean "
    "GetString SetReal SetInteger SetBoolean SetString GetFMUstate SetFMUstate FreeFMUstate "
    "SerializedFMUstateSize SerializeFMUstate DeSerializeFMUstate GetDirectionalDerivative "
    "SetRealInputDerivatives GetRealOutputDerivatives DoStep CancelStep GetStatus GetRealStatus "
    "GetIntegerStatus GetBooleanStatus GetStringStatus").split()


def test_loader_exports_the_fmi2_cosimulation_api(built, tmp_path):
    """All functions of the FMI 2.0 standard's co-simulation API; loading starts no Python."""
    with zipfile.ZipFile(fmu_of(built, "interop_step")) as archive:
        archive.extractall(tmp_path)
    library = ctypes.CDLL(str(tmp_path / "binaries" / "linux64" / "CcppInteropStep.so"))
    missing = [name for name in FMI2_COSIMULATION_FUNCTIONS if not hasattr(library, "fmi2" + name)]
    assert missing == []
    library.fmi2GetVersion.restype = ctypes.c_char_p
    assert library.fmi2GetVersion() == b"2.0"


def test_without_compiler_the_fmu_keeps_pythonfmus_binary(built, monkeypatch):
    fmu = fmu_of(built, "interop_step")
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info)) for info in archive.infolist()
                   if not info.filename.endswith((REAL_BINARY_SUFFIX, RUNTIME_SUFFIX))]
    monkeypatch.setattr("ccpp_cosim.export.native_loader.find_compiler", lambda: None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = with_native_loader(entries, "CcppInteropStep")
    assert result == entries
    assert any("no C compiler" in str(w.message) for w in caught)


# --- fmpy (ours) against the closed form, and repeated loads in one process -----------------------

def test_step_response_matches_closed_form(built):
    fmu = fmu_of(built, "interop_step")
    dt, steps = grid(fmu)
    ours = interop.run_fmpy(fmu, dt, steps)
    gain, time_constant = 1.0, 0.1  # FirstOrderLag's K and T defaults
    exact = gain * (1.0 - np.exp(-ours.time / time_constant))
    assert ours.time[-1] == pytest.approx(steps * dt)
    np.testing.assert_allclose(ours.values["y"], exact, rtol=0, atol=1e-12)
    assert ours.values["y"][-1] > 0.5  # the response really moved


def test_one_process_instantiates_an_fmu_many_times(built):
    """pythonfmu 0.7.0 drops a reference to the wrapper module's globals per instantiation;
    unbalanced, the second instantiation in a process crashes it."""
    fmu = fmu_of(built, "interop_step")
    code = textwrap.dedent(f"""
        from pathlib import Path
        from ccpp_cosim.export import interop
        runs = [interop.run_fmpy(Path({str(fmu)!r}), 0.01, 10).values["y"] for _ in range(4)]
        assert all((r == runs[0]).all() for r in runs)
        print(runs[-1][-1])
    """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert float(result.stdout) == pytest.approx(1.0 - math.exp(-1.0), abs=1e-12)


# --- native hosts, clean environment ------------------------------------------------------------

@pytest.mark.parametrize("name", ALL_FMUS)
def test_c_host_with_clean_environment_matches_fmpy(built, c_host, name):
    fmu = fmu_of(built, name)
    dt, steps = grid(fmu)
    start = excitation(fmu, name)
    ours = reference(fmu, dt, steps, start)
    assert_not_at_rest(ours)
    theirs = interop.run_c_host(c_host, fmu, dt, steps, start)
    assert len(theirs.time) == steps + 1
    assert interop.max_difference(ours, theirs) <= TOLERANCE


def test_c_host_python_is_the_building_interpreter(built, c_host):
    theirs = interop.run_c_host(c_host, fmu_of(built, "interop_probe"), 0.1, MIN_STEPS)
    assert theirs.values["same_prefix"].tolist() == [1.0] * (MIN_STEPS + 1)


def test_python_override_selects_another_installation(built, c_host):
    """CCPP_COSIM_PYTHON points the loader at another python: the base install, not the venv."""
    base = Path(getattr(sys, "_base_executable", "")).resolve()
    if sys.prefix == sys.base_prefix or not base.is_file():
        pytest.skip("the tests do not run in a venv: no second installation to switch to")
    env = interop.clean_environment(CCPP_COSIM_PYTHON=str(base))
    theirs = interop.run_c_host(c_host, fmu_of(built, "interop_probe"), 0.1, 2, env=env)
    assert theirs.values["same_prefix"].tolist() == [0.0] * 3


def test_c_host_start_values_reach_the_model(built, c_host):
    fmu = fmu_of(built, "interop_step")
    start = {"T": 0.05, "K": 2.0}
    ours = interop.run_fmpy(fmu, 0.01, 20, start)
    theirs = interop.run_c_host(c_host, fmu, 0.01, 20, start)
    np.testing.assert_allclose(theirs.values["y"], 2.0 * (1.0 - np.exp(-theirs.time / 0.05)),
                               rtol=0, atol=1e-12)
    assert interop.max_difference(ours, theirs) <= TOLERANCE


def test_pythonfmu_binary_alone_fails_in_a_clean_native_host(built, c_host, tmp_path):
    """The problem the loader solves: pythonfmu's own binary, put back, does not load."""
    fmu = fmu_of(built, "interop_step")
    plain = tmp_path / fmu.name
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(plain, "w") as target:
        for info in source.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                target.writestr(info, source.read(info))
        target.write(PYTHONFMU_BINARIES / "linux64" / "libpythonfmu-export.so",
                     "binaries/linux64/CcppInteropStep.so")
    with pytest.raises(RuntimeError, match="_Py_NoneStruct"):
        interop.run_c_host(c_host, plain, 0.01, 1)


def test_bad_libpython_override_is_reported(built, c_host):
    env = interop.clean_environment(CCPP_COSIM_LIBPYTHON="/nonexistent/libpython3.so.1.0")
    with pytest.raises(RuntimeError, match="CCPP_COSIM_LIBPYTHON=/nonexistent"):
        interop.run_c_host(c_host, fmu_of(built, "interop_step"), 0.01, 1, env=env)


@pytest.mark.parametrize("name", ALL_FMUS)
def test_ecos_cli_with_clean_environment_matches_fmpy(built, ecos, tmp_path, name):
    fmu = fmu_of(built, name)
    dt, steps = grid(fmu)
    ours = reference(fmu, dt, steps)
    theirs = interop.run_ecos_cli(ecos, fmu, dt, steps, tmp_path)
    assert len(theirs.time) >= steps  # t = 0 on; the CLI may stop logging one step early
    assert interop.max_difference(ours, theirs) <= CLI_TOLERANCE


def test_ecos_cli_python_is_the_building_interpreter(built, ecos, tmp_path):
    theirs = interop.run_ecos_cli(ecos, fmu_of(built, "interop_probe"), 0.1, MIN_STEPS, tmp_path)
    assert theirs.values["same_prefix"].tolist() == [1.0] * (MIN_STEPS + 1)


# --- Python masters in this process ---------------------------------------------------------------

@pytest.mark.parametrize("name", ALL_FMUS)
def test_libcosimpy_matches_fmpy(built, name):
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed (pip install "
                                             "libcosimpy==0.0.6)")
    fmu = fmu_of(built, name)
    dt, steps = grid(fmu)
    start = excitation(fmu, name)
    ours = reference(fmu, dt, steps, start)
    assert_not_at_rest(ours)
    theirs = interop.run_libcosimpy(fmu, dt, steps, start)
    assert len(theirs.time) == steps
    assert interop.max_difference(ours, theirs) <= TOLERANCE


@pytest.mark.parametrize("name", ALL_FMUS)
def test_ecospy_matches_fmpy(built, name):
    pytest.importorskip("ecospy", reason="ecospy not installed (pip install ecospy==0.7.2; "
                                          "needs Debian's libtbb12)")
    fmu = fmu_of(built, name)
    dt, steps = grid(fmu)
    start = excitation(fmu, name)
    assert_not_at_rest(reference(fmu, dt, steps, start))
    ours = interop.run_fmpy_fixed_step(fmu, dt, steps, start)  # ecos's step sequence
    theirs = interop.run_ecospy(fmu, dt, steps, start)
    assert len(theirs.time) == steps + 1
    assert interop.max_difference(ours, theirs) <= TOLERANCE


def test_python_masters_pass_start_values(built):
    pytest.importorskip("libcosimpy")
    pytest.importorskip("ecospy")
    fmu = fmu_of(built, "interop_step")
    start = {"K": 3.0, "T": 0.2}
    ours = interop.run_fmpy(fmu, 0.01, 30, start)
    np.testing.assert_allclose(ours.values["y"], 3.0 * (1.0 - np.exp(-ours.time / 0.2)),
                               rtol=0, atol=1e-12)
    assert interop.max_difference(ours, interop.run_libcosimpy(fmu, 0.01, 30, start)) <= TOLERANCE
    assert interop.max_difference(ours, interop.run_ecospy(fmu, 0.01, 30, start)) <= TOLERANCE
