"""Shared fixtures: test FMUs built once per session."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest

TESTS = Path(__file__).resolve().parent
LAG_WRAPPER = TESTS / "fmus" / "lag" / "ccpp_test_lag_fmu.py"


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    session.config._ccpp_exitstatus = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """End the test process without pythonfmu's exit-time finaliser, which can corrupt the heap
    after all tests have run (ccpp_cosim.master.components.exit_process says why)."""
    from ccpp_cosim.master.components import exit_process

    status = getattr(config, "_ccpp_exitstatus", None)
    if status is not None:
        exit_process(status)


@pytest.fixture(autouse=True)
def _fmpy_default_logger():
    """After each test, fmpy's logger proxy points at its default printer again, not at a
    freed simulate_fmu logger (ccpp_cosim.export.fmpy_logger says why)."""
    yield
    from ccpp_cosim.export.fmpy_logger import restore_default_logger

    restore_default_logger()


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The native C test FMU, compiled with gcc and packed as an .fmu."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    work = tmp_path_factory.mktemp("native")
    headers = Path(fmpy.__file__).parent / "c-code"
    library = work / "native_counter.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-I", str(headers), "-o", str(library),
                    str(TESTS / "native" / "native_counter.c"), "-lm"], check=True)
    fmu = work / "native_counter.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.write(TESTS / "native" / "modelDescription.xml", "modelDescription.xml")
        archive.write(library, "binaries/linux64/native_counter.so")
    return fmu


@pytest.fixture(scope="session")
def lag_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ccpp_cosim.build import build_fmu, fmu_source

    return build_fmu(fmu_source(LAG_WRAPPER), tmp_path_factory.mktemp("lag"))
