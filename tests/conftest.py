"""Shared fixtures: test FMUs built once per session."""

from __future__ import annotations

import getpass
import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Iterator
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


# What a run may leave in the temp dir on purpose: the caches that make the next run start at
# once (compiled kernels, built FMUs and SSPs, tabulated allocation maps) and pytest's own tmp_path
# root (it prunes that itself). Anything else left there after the session is a leak.
KEPT_IN_TEMP = ("ccpp-cosim-numba-cache", "ccpp-cosim-hypothesis", "ccpp_cosim-fmus",
                "ccpp_cosim-stepper",
                "ccpp_cosim-ssp", "ccpp_cosim-allocation", f"pytest-of-{getpass.getuser()}")


@pytest.fixture(scope="session", autouse=True)
def temp_dir_left_clean() -> Iterator[None]:
    """Fails the session if the tests left anything in the temp dir but ``KEPT_IN_TEMP``
    (set CCPP_TEST_ALLOW_TEMP_LEFTOVERS=1 where other programs share the temp dir)."""
    from ccpp_cosim.master.components import remove_extractions

    temp = Path(tempfile.gettempdir())
    before = set(os.listdir(temp))
    yield
    if os.environ.get("CCPP_TEST_ALLOW_TEMP_LEFTOVERS"):
        return
    remove_extractions()  # the master's FMU folders of this process, as its exit would
    left = sorted(set(os.listdir(temp)) - before - set(KEPT_IN_TEMP))
    assert not left, f"the tests left {len(left)} entries in {temp}: {', '.join(left[:20])}"


def simulate(fmu: Path | str, **options):
    """``fmpy.simulate_fmu`` on a copy of the FMU unpacked here and removed afterwards, whatever
    happens: fmpy 0.3.32 leaves its own unpacked copy in the temp dir when the simulation raises
    (it removes it only after a successful run), and several tests make it raise on purpose."""
    with tempfile.TemporaryDirectory(prefix="ccpp_simulate_") as unzipped:
        fmpy.extract(str(fmu), unzipped)
        return fmpy.simulate_fmu(unzipped, **options)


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
