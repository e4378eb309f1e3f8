"""SIGINT to a real ``ccpp-cosim run`` (FMU mode, in process, HIL against the rig emulator) and
``ccpp-cosim sweep`` process, sent by pid once results are on disk.

Wherever the signal lands, the outcome is the same: exit 130, "interrupted at t = …" on stderr
and in run.json (status "interrupted"), every row up to that time on disk with no step missing
and no row cut, and, in HIL, the rig left safe. The assertions hold for any landing point: the
rows are checked against the closed form of the system (or the step grid) up to whatever time
the run reached, and that time is the one reported.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import read_results

from test_hw_proxy import start_cli_emulator, stop_cli_emulator

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
LAG_WRAPPER = TESTS / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
REPORTED = re.compile(r"run interrupted at t = ([0-9.e+-]+) s")


def _start(args: list[str]) -> subprocess.Popen:
    """The command in a process group of its own (as a terminal starts it)."""
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-m", "ccpp_cosim.cli", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _rows_in(path: Path) -> int:
    try:
        return max(0, len(path.read_bytes().splitlines()) - 1)
    except OSError:
        return 0


def _interrupt_when(process: subprocess.Popen, csv: Path, rows: int, wait: float = 240,
                    signum: int = signal.SIGINT, group: bool = False) -> str:
    """``signum`` (SIGINT) once ``csv`` has ``rows`` rows, to the process or (``group``) to
    its whole process group, as a terminal's Ctrl-C; the process's stderr."""
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and process.poll() is None and _rows_in(csv) < rows:
        time.sleep(0.05)
    assert process.poll() is None, process.communicate()[1]
    assert _rows_in(csv) >= rows, f"no rows in {csv} after {wait} s"
    if group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    return stderr


def _check_interrupted(process: subprocess.Popen, stderr: str, out: Path,
                       csv_name: str) -> dict[str, np.ndarray]:
    """Exit 130, one line, the time reported equal to the last row's, every step's row there."""
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "Fatal" not in stderr and "SystemError" not in stderr
    found = REPORTED.search(stderr)
    assert found, stderr
    reported = float(found.group(1))
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted" and "interrupted at t = " in record["message"]
    rows = read_results(out / csv_name)[0]
    t = rows["time"]
    every = record["step_s"] * record["decimation"]
    grid = t[0] + every * np.arange(len(t) - 1)
    np.testing.assert_allclose(t[:-1], grid, atol=1e-9)  # no recorded step missing ...
    assert 0 < t[-1] - t[-2] <= every + 1e-9  # ... and the last completed step is the last row
    assert t[-1] == pytest.approx(reported, abs=1e-9)
    assert t[-1] == pytest.approx(record["end_time_s"], abs=1e-12)
    assert record["steps"] == round((t[-1] - t[0]) / record["step_s"])
    for name, column in rows.items():
        assert np.isfinite(column).all(), name  # no row cut short
    return rows


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_fmu_mode_interrupted_between_steps(tmp_path: Path, signum: int) -> None:
    system = tmp_path / "lag.toml"
    system.write_text(f"[system]\nname = 'lag'\nstep = 0.001\nstop_time = 100000\n"
                      f"[components.lag]\nfmu = '{LAG_WRAPPER}'\n"
                      f"parameters = {{ T = 0.5 }}\nstart = {{ u = 1.0 }}\n")
    out = tmp_path / "out"
    process = _start(["run", str(system), "--out", str(out), "--no-plots"])
    stderr = _interrupt_when(process, out / "lag.csv", 3000, signum=signum)
    rows = _check_interrupted(process, stderr, out, "lag.csv")
    assert f"({signal.Signals(signum).name})" in json.loads((out / "run.json").read_text())["message"]
    # the pythonfmu lag is exact for a held input: every row, the last included, on the curve
    np.testing.assert_allclose(rows["lag.y"], 1 - np.exp(-rows["time"] / 0.5), atol=1e-12)


def test_in_process_mode_interrupted_outside_the_compiled_kernels(tmp_path: Path) -> None:
    out = tmp_path / "out"
    process = _start(["run", "--mode", "in-process", "--stop-time", "1000", "--out", str(out),
                      "--no-plots"])
    stderr = _interrupt_when(process, out / "ccpp.csv", 300)
    rows = _check_interrupted(process, stderr, out, "ccpp.csv")
    assert rows["bldc.speed_rpm"].max() > 0  # the motor ran


def test_hil_mode_interrupted_leaves_the_rig_safe(tmp_path: Path) -> None:
    emulator, device = start_cli_emulator()
    out = tmp_path / "out"
    try:
        process = _start(["run", "--hil", device, "--no-pacing", "--stop-time", "1000",
                          "--out", str(out), "--no-plots"])
        stderr = _interrupt_when(process, out / "ccpp-hil.csv", 50)
    finally:
        emulator_err = stop_cli_emulator(emulator)
    _check_interrupted(process, stderr, out, "ccpp-hil.csv")
    assert "outputs safe" in emulator_err, emulator_err


def test_sweep_interrupted_keeps_every_finished_run_and_its_workers_stay_quiet(
        tmp_path: Path) -> None:
    (tmp_path / "slow.toml").write_text(
        f"[system]\nname = 'slow'\nstep = 0.01\nstop_time = 0.5\n"
        f"[components.lag]\nfmu = '{LAG_WRAPPER}'\nstart = {{ u = 1.0 }}\n"
        f"[components.clock]\nmodel = 'support_models:SlowModel'\n"
        f"parameters = {{ delay = 0.01 }}\n")
    spec = tmp_path / "sweep.toml"
    spec.write_text('[sweep]\nname = "slow"\nsystem = "slow.toml"\nmode = "in-process"\n'
                    '[parameters]\n"lag.T" = { start = 0.1, stop = 0.4, num = 20 }\n'
                    '[figures]\ny = { signal = "lag.y", kind = "final" }\n')
    out = tmp_path / "out"
    process = _start(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-plots",
                      "--no-progress"])
    # to the whole group, as a terminal's Ctrl-C: the Dask workers ignore it, the master stops
    stderr = _interrupt_when(process, out / "results.csv", 1, group=True)
    assert process.returncode == 130, stderr
    assert re.search(r"sweep interrupted at t = [0-9.]+ s of wall time, after \d+ of 20 runs",
                     stderr), stderr
    assert "Traceback" not in stderr
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    from ccpp_cosim.sweep.table import read_table

    table = read_table(out / "results.csv")
    assert 1 <= len(table["run_id"]) < 20 and np.all(table["status"] == "ok")
    np.testing.assert_allclose(table["y"], 1 - np.exp(-0.5 / table["lag.T"]), rtol=1e-12)
