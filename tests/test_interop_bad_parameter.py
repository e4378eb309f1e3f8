"""A bad parameter in other masters: the default system's SSP with ``bldc.mode = 7`` (the motor
knows modes 0, 1 and 2) in libcosimpy, ecospy and the ecos CLI, each in a process of its own.
The FMU refuses initialisation with fmi2Error and its message, refuses every later call but
terminate and free, and never crashes. What each tool then does is its own:

- libcosimpy 0.0.6 logs the message and aborts (an uncaught cosim::error in its worker thread);
- ecos 0.7.2 (ecospy and the CLI) ignores the status of fmi2ExitInitializationMode and
  fmi2DoStep and logs FMU messages at debug level only: it runs to the end with the motor
  refusing every step, and shows the message and the refusals with ``--logLevel debug``.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest

from ccpp_cosim import systems
from ccpp_cosim.build import build_fmu, discover
from ccpp_cosim.export import interop
from ccpp_cosim.export.ssp import PARAMETER_SET_NAME, export_ssp
from ccpp_cosim.master import load_system
from ccpp_cosim.master.spec import apply_values

STEPS = 10
MESSAGE = "mode = 7"  # what the BLDC model says about it (ccpp_cosim/bldc)


@pytest.fixture(scope="module")
def bad_ssp(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bad_ssp")
    spec = load_system(systems.resolve(None))
    names = {c.fmu for c in spec.components}
    for name, source in discover().items():
        if name in names:
            build_fmu(source, root / "fmus")
    spec = apply_values(spec, {"bldc.mode": 7})
    spec = spec.with_changes(stop_time=spec.start_time + STEPS * spec.step)
    return export_ssp(spec, root / "bad.ssp", fmu_dir=root / "fmus")


def _tidy_run(command: list[str], tmp: Path) -> subprocess.CompletedProcess:
    """Run in the session's temp dir (the FMUs' compiled-kernel cache is there, warm), and
    remove the copies the tools unpack into it and leave there (ecos always, libcosim when it
    aborts)."""
    temp = Path(tempfile.gettempdir())
    patterns = ("ecos_ssp_*", "libcosim_*")
    before = {path for pattern in patterns for path in temp.glob(pattern)}
    try:
        return subprocess.run(command, cwd=tmp, capture_output=True, text=True, timeout=300,
                              env=interop.clean_environment(TMPDIR=str(temp)))
    finally:
        for folder in {path for pattern in patterns for path in temp.glob(pattern)} - before:
            shutil.rmtree(folder, ignore_errors=True)


def _child(code: str, *args: str, tmp: Path) -> subprocess.CompletedProcess:
    return _tidy_run([sys.executable, "-c", textwrap.dedent(code), *args], tmp)


def _assert_clean_refusal(done: subprocess.CompletedProcess, tool: str) -> None:
    output = done.stdout + done.stderr
    assert done.returncode >= 0, f"{tool}: killed by {signal.Signals(-done.returncode).name}"
    assert done.returncode not in (128 + signal.SIGSEGV, 128 + signal.SIGABRT, 139, 134), output
    assert MESSAGE in output, f"{tool} did not show the FMU's message:\n{output[-3000:]}"


def test_libcosimpy_shows_the_fmus_message_before_its_own_abort(bad_ssp, tmp_path):
    """libcosimpy 0.0.6 initialises the FMUs in a worker thread and does not catch the
    cosim::error it throws there for an FMU's fmi2Error: std::terminate (SIGABRT), whatever the
    FMU. What the FMU controls: it returns fmi2Error, never crashes, and its message is logged
    (and is the text of libcosim's exception) before libcosim aborts."""
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed")
    done = _child("""
        import sys
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.WARNING)
        execution = CosimExecution.from_ssp_file(sys.argv[1], step_size=round(float(sys.argv[2]) * 1e9))
        ok = execution.step()
        print("first step:", ok, flush=True)
        sys.exit(0 if not ok else 1)
    """, str(bad_ssp), repr(load_system(systems.resolve(None)).step), tmp=tmp_path)
    output = done.stdout + done.stderr
    assert "FMI status=error" in output and MESSAGE in output, output[-3000:]
    if done.returncode < 0:  # libcosim's own abort, not a crash in the FMU
        assert done.returncode == -signal.SIGABRT, output[-3000:]
        assert "terminate called after throwing an instance of 'cosim::error'" in output
        assert f"what():  Model error: bldc: {MESSAGE}" in output
    else:
        assert "first step: False" in done.stdout


def _assert_refused_throughout(output: str) -> None:
    assert MESSAGE in output, f"the FMU's message is not in the log:\n{output[-3000:]}"
    assert "fmi2DoStep is not allowed after an error" in output  # the motor never ran


def test_ecospy_runs_on_a_refusing_fmu_and_logs_its_message(bad_ssp, tmp_path):
    pytest.importorskip("ecospy", reason="ecospy not installed")
    done = _child(f"""
        import sys
        from ecospy import EcosSimulation
        from ecospy.lib import EcosLib
        EcosLib.set_log_level("debug")
        with EcosSimulation(ssp_path=sys.argv[1], step_size=float(sys.argv[2])) as simulation:
            ok = simulation.init(parameter_set={PARAMETER_SET_NAME!r})
            print("init:", ok, flush=True)
            for _ in range(3):
                simulation.step()
            simulation.terminate()
    """, str(bad_ssp), repr(load_system(systems.resolve(None)).step), tmp=tmp_path)
    _assert_clean_refusal(done, "ecospy")
    _assert_refused_throughout(done.stdout + done.stderr)
    assert done.returncode == 0


def test_ecos_cli_runs_on_a_refusing_fmu_and_logs_its_message(bad_ssp, tmp_path):
    pytest.importorskip("ecospy", reason="ecospy not installed")
    ecos = interop.ecos_binaries(tmp_path / "ecos")
    step = load_system(systems.resolve(None)).step
    done = _tidy_run([str(ecos), "simulate", "--path", str(bad_ssp), "--stepSize", repr(step),
                      "--stopTime", repr(STEPS * step), "--noParallel", "--parameterSet",
                      PARAMETER_SET_NAME, "--logLevel", "debug"], tmp_path)
    _assert_clean_refusal(done, "ecos CLI")
    _assert_refused_throughout(done.stdout + done.stderr)
