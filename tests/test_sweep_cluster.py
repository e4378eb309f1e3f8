"""Sweeps on a real deployment: a ``dask scheduler`` and two ``dask worker`` processes started
here on 127.0.0.1, each worker in a folder of its own with a private temp dir.

Deterministic wherever timing falls: the runs that matter wait for a gate file
(``$CCPP_TEST_GATE``) that the test creates only once the state it wants holds, and every run
leaves a marker (its index and its worker's pid) when it starts, from which recomputed runs are
counted exactly.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import parse_system
from ccpp_cosim.model import Model, real
from ccpp_cosim.sweep import parse_sweep, read_table, run_sweep
from ccpp_cosim.sweep.engine import execute_run
from ccpp_cosim.sweep.spec import SweepFileError

from conftest import LAG_WRAPPER, TESTS
from support_models import GATE_VARIABLE

MARKERS_VARIABLE = "CCPP_TEST_MARKERS"
BOOT_TIMEOUT_S = 40.0


class MarkedModel(Model):
    """Integrates ``rate``; leaves ``<index>-<pid>-<n>`` in ``$CCPP_TEST_MARKERS`` when a run
    with ``index`` > 0 starts, and with ``held`` > 0 waits at its first step for the gate file."""

    variables = (real("y", "output", 0.0, "1", "integral of rate"),
                 real("rate", "parameter", 1.0, "1/s", "slope"),
                 real("index", "parameter", 0.0, "1", "the run's number, for its marker"),
                 real("held", "parameter", 0.0, "1", "> 0: wait for the gate file"))

    def step(self, t: float, dt: float) -> None:
        if t == 0.0:
            markers = os.environ.get(MARKERS_VARIABLE)
            if markers and self.index > 0:  # not the workers' warm-up step (index 0)
                name = f"{int(self.index)}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
                Path(markers, name).touch()
            gate = os.environ.get(GATE_VARIABLE)
            while self.held > 0 and gate and not os.path.exists(gate):
                time.sleep(0.01)
        self.y += self.rate * dt


def _wait(condition, what: str, timeout: float = BOOT_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


class Deployment:
    """A scheduler and workers as separate processes; each worker's folder is its cwd, its
    local directory and (below it) its TMPDIR."""

    def __init__(self, root: Path, workers: int = 2) -> None:
        self.root = root
        self.markers = root / "markers"
        self.gate = root / "gate"
        self.markers.mkdir(parents=True)
        self.scheduler_file = root / "scheduler.json"
        self.processes: list[subprocess.Popen] = []
        self.worker_dirs: list[Path] = []
        self.client: object = None
        try:
            self._boot(workers)
        except BaseException:
            self.close()  # no scheduler or worker outlives a deployment that failed to start
            raise

    def _boot(self, workers: int) -> None:
        root = self.root
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(TESTS), os.environ.get("PYTHONPATH", "")]),
            GATE_VARIABLE: str(self.gate), MARKERS_VARIABLE: str(self.markers)}
        scheduler_temp = root / "scheduler-tmp"  # its dask-scratch-space, as a deployment's own
        scheduler_temp.mkdir(exist_ok=True)
        self._start([sys.executable, "-m", "dask", "scheduler", "--host",
                     "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                     str(self.scheduler_file)], root, {**env, "TMPDIR": str(scheduler_temp)})
        _wait(self._scheduler_written, "the scheduler")
        self.address = json.loads(self.scheduler_file.read_text())["address"]
        for k in range(workers):
            folder = root / f"worker{k}"
            (folder / "tmp").mkdir(parents=True)
            self.worker_dirs.append(folder)
            self._start([sys.executable, "-m", "dask", "worker", self.address,
                         "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                         "--local-directory", str(folder), "--name", f"w{k}"],
                        folder, {**env, "TMPDIR": str(folder / "tmp")})
        from dask.distributed import Client

        self.client = Client(self.address, timeout="30s")
        self.client.wait_for_workers(workers, timeout=BOOT_TIMEOUT_S)

    def _scheduler_written(self) -> bool:
        try:
            return "address" in json.loads(self.scheduler_file.read_text())
        except (OSError, ValueError):
            return False

    def _start(self, command: list[str], cwd: Path, env: dict[str, str]) -> None:
        log = (cwd / f"log-{len(self.processes)}.txt").open("w")
        self.processes.append(subprocess.Popen(command, cwd=cwd, env=env, stdout=log,
                                               stderr=subprocess.STDOUT))
        log.close()

    def marks(self) -> dict[int, list[int]]:
        """Run index → pids of the worker processes that started it."""
        found: dict[int, list[int]] = {}
        for path in self.markers.iterdir():
            index, pid, _ = path.name.split("-")
            found.setdefault(int(index), []).append(int(pid))
        return found

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        for process in reversed(self.processes):
            process.send_signal(signal.SIGINT)
        for process in self.processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Deployment]:
    """One deployment for the module (starting one takes seconds); the test that kills a
    worker leaves it whole again, its nanny having started a new worker process."""
    cluster = Deployment(tmp_path_factory.mktemp("cluster"))
    try:
        yield cluster
    finally:
        cluster.close()


def marked_sweep(runs: int, held: set[int]) -> object:
    system = {"system": {"name": "marked", "step": 0.01, "stop_time": 0.2},
              "components": {"m": {"model": "test_sweep_cluster:MarkedModel"}}}
    cases = [{"m.index": k, "m.rate": 0.5 + 0.25 * k, "m.held": 1.0 if k in held else 0.0}
             for k in range(1, runs + 1)]
    return parse_sweep({"sweep": {"name": "marked"}, "cases": cases,
                        "figures": {"y": {"signal": "m.y", "kind": "final"}}},
                       system=parse_system(system))


def serial_rows(spec: object, folder: Path) -> dict[float, float]:
    """The same runs one after the other in this process: run index → the figure."""
    os.environ.pop(GATE_VARIABLE, None)
    rows = {}
    for case in spec.runs():
        values = {**case.values, "m.held": 0.0}
        row = execute_run(spec.system, values, case.run_id, spec.mode, spec.figures,
                          str(folder / case.run_id), keep="none")
        assert row["status"] == "ok", row["message"]
        rows[case.values["m.index"]] = row["y"]
    return rows


def test_a_worker_killed_mid_sweep_costs_only_its_run_in_flight(
        deployment: Deployment, tmp_path: Path) -> None:
    # Runs 1-6 are free, 7 and 8 wait at the gate: once the six free rows are in the table and
    # both held runs have started (one on each single-thread worker), the worker of run 7 is
    # killed. Only run 7 may be started twice; every finished run stays finished.
    spec = marked_sweep(8, held={7, 8})
    out = tmp_path / "out"
    deployment.gate.unlink(missing_ok=True)
    for marker in deployment.markers.iterdir():
        marker.unlink()
    import threading

    outcome: dict[str, object] = {}

    def sweep() -> None:
        try:
            outcome["result"] = run_sweep(spec, out, client=deployment.client, progress=False,
                                          keep="all")
        except BaseException as error:  # noqa: BLE001 - reported by the assertion below
            outcome["error"] = error

    thread = threading.Thread(target=sweep)
    thread.start()
    try:
        table = out / "results.csv"
        _wait(lambda: table.is_file() and len(table.read_text().splitlines()) == 7
              and {7, 8} <= set(deployment.marks()), "the free runs and both held runs")
        victim = deployment.marks()[7][0]
        assert deployment.marks()[8] != [victim]  # one held run on each worker
        os.kill(victim, signal.SIGKILL)
    finally:
        deployment.gate.touch()  # run 7 starts again on either worker, and runs through
        thread.join(60)
    assert "error" not in outcome, outcome.get("error")
    result = outcome["result"]
    assert (result.ran, result.failed) == (8, 0)

    marks = deployment.marks()
    assert {k: len(pids) for k, pids in marks.items()} == {**{k: 1 for k in range(1, 9)}, 7: 2}
    assert victim in marks[7] and len(set(marks[7])) == 2  # run again by another process
    deployment.client.wait_for_workers(2, timeout=BOOT_TIMEOUT_S)  # the nanny's new worker

    final = read_table(result.table)
    alone = serial_rows(spec, tmp_path / "serial")
    assert [alone[index] for index in final["m.index"]] == final["y"].tolist()
    np.testing.assert_allclose(final["y"], [0.2 * (0.5 + 0.25 * k) for k in range(1, 9)],
                               rtol=1e-12)
    # keep = "all": every run's folder is on the client's side, none on a worker's disk
    for run_id in final["run_id"]:
        assert (out / "runs" / run_id / "m.csv").is_file() or any(
            (out / "runs" / run_id).glob("*.csv")), run_id
    for folder in deployment.worker_dirs:
        # (an FMU unpacked there carries its own data tables, which are not run files)
        left = [p for p in folder.rglob("*.csv") if not _inside_unpacked_fmu(p, folder)]
        assert left == [], left


def _inside_unpacked_fmu(path: Path, root: Path) -> bool:
    """Whether ``path`` lies in an unpacked FMU (a folder holding a modelDescription.xml) under
    ``root``."""
    return any((parent / "modelDescription.xml").is_file()
               for parent in path.parents if parent.is_relative_to(root))


def test_fmus_are_shipped_to_workers_that_cannot_see_the_clients_build(
        deployment: Deployment, tmp_path: Path) -> None:
    system = {"system": {"name": "lag", "step": 0.01, "stop_time": 0.5},
              "components": {"lag": {"fmu": str(LAG_WRAPPER), "start": {"u": 1.0},
                                     "parameters": {"T": 0.1}}}}
    spec = parse_sweep({"sweep": {"name": "lag", "mode": "fmu"},
                        "parameters": {"lag.K": [0.5, 2.0, 3.0]},
                        "figures": {"y": {"signal": "lag.y", "kind": "final"}}},
                       system=parse_system(system))
    deployment.client.wait_for_workers(2, timeout=BOOT_TIMEOUT_S)  # after a killed worker
    # through the deployment's scheduler file, as a batch script hands it over
    result = run_sweep(spec, tmp_path / "out", scheduler=str(deployment.scheduler_file),
                       progress=False)
    table = read_table(result.table)
    assert list(table["status"]) == ["ok"] * 3, list(table["message"])
    np.testing.assert_allclose(table["y"], np.array([0.5, 2.0, 3.0]) * (1 - np.exp(-5.0)),
                               rtol=1e-9)
    for folder in deployment.worker_dirs:
        # the workers ran the client's FMU, written into their own folders; none built its own
        assert list(folder.rglob("ccpp-shipped-fmus/*/*.fmu")), folder
        assert not (folder / "tmp" / "ccpp_cosim-fmus").exists()


def test_a_module_the_workers_cannot_import_is_refused_naming_it(
        deployment: Deployment, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A model importable here (on the client's path) but on no worker's path.
    private = tmp_path / "client_only"
    private.mkdir()
    (private / "client_only_model.py").write_text(
        "from test_sweep_cluster import MarkedModel as Private\n", encoding="utf-8")
    monkeypatch.syspath_prepend(str(private))
    system = {"system": {"name": "private", "step": 0.01, "stop_time": 0.1},
              "components": {"m": {"model": "client_only_model:Private"}}}
    spec = parse_sweep({"parameters": {"m.rate": [1.0, 2.0]},
                        "figures": {"y": {"signal": "m.y", "kind": "final"}}},
                       system=parse_system(system))
    with pytest.raises(SweepFileError) as refused:
        run_sweep(spec, tmp_path / "out", client=deployment.client, progress=False)
    message = str(refused.value)
    assert "\n" not in message
    assert "cannot see module client_only_model" in message and "worker tcp://" in message
    assert read_table(tmp_path / "out" / "results.csv")["run_id"].tolist() == []
