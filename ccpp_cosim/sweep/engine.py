"""Running a sweep on Dask distributed: one task per run, one table row per finished task.

By default a local cluster of worker processes with one thread each is started (Python FMUs
never step in parallel threads: every call takes the interpreter's lock) and shut down at the
end; ``scheduler`` connects to a running one instead. Runs stream through a bounded window:
each row is written as its run finishes and the run's result released on the cluster. What
workers need is shipped (FMUs) or checked on each (in-process modules), and kept run folders
come back to ``<out>/runs/<run_id>/`` (:mod:`ccpp_cosim.sweep.workers`). A run that fails
becomes a row with ``status = "error"`` and its message; the others go on. Rerunning a sweep
skips every run id already in ``<out>/results.csv``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import shutil
import sys
import tempfile
import time as _time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from tqdm import tqdm

from ccpp_cosim.master import interrupts
from ccpp_cosim.master.errors import MasterError, ResultsError, SimulationInterrupted
from ccpp_cosim.master.results import read_results
from ccpp_cosim.master.runner import Simulation
from ccpp_cosim.master.spec import Scalar, SystemSpec
from ccpp_cosim.sweep.figures import Figure, evaluate, figure_unit
from ccpp_cosim.sweep.spec import Case, SweepFileError, SweepSpec, apply_values
from ccpp_cosim.sweep.table import ResultTable, table_columns

Keep = Literal["none", "failed", "all"]
TABLE_NAME = "results.csv"


@dataclass
class SweepResult:
    """What a sweep did: its table, how many runs there are, ran now, were skipped, failed."""

    table: Path
    parquet: Path | None
    total: int
    ran: int
    skipped: int
    failed: int
    wall_time: float
    ran_ids: list[str]

    @property
    def throughput(self) -> float:
        """Runs finished per second of wall time (runs done now only)."""
        return self.ran / self.wall_time if self.wall_time > 0 else math.nan


def execute_run(system: SystemSpec, values: dict[str, Scalar], run_id: str, mode: str,
                figures: tuple[Figure, ...], run_dir: str, fmu_dir: str | None = None,
                keep: Keep = "failed", warm: bool = False) -> dict[str, Any]:
    """One run of a sweep (on a worker, or in this process): the table row, never an exception.
    ``warm``: run the system's ``.fmu`` components on this process's kept instances (reset
    after each run, :func:`ccpp_cosim.sweep.workers.warm_components`)."""
    row: dict[str, Any] = {"run_id": run_id, **values, "status": "ok", "message": ""}
    folder = Path(run_dir)
    start = _time.perf_counter()
    try:
        given = None
        if warm:
            from ccpp_cosim.sweep.workers import warm_components

            given = warm_components(system)
        simulation = Simulation(apply_values(system, values), mode=mode,  # type: ignore[arg-type]
                                fmu_dir=Path(fmu_dir) if fmu_dir else None, components=given)
        result = simulation.run(folder, progress=False)
        row["steps"] = result.steps
        columns, _ = read_results(result.csv)
        for figure in figures:
            row[figure.name] = evaluate(figure, columns)
    except MasterError as error:
        row["status"], row["message"] = "error", str(error)
    except Exception as error:  # a model's bug or a bad figure: this run's row, not the sweep's end
        row["status"], row["message"] = "error", f"{type(error).__name__}: {error}"
    row["message"] = " ".join(row["message"].split())  # one line in the table
    row["wall_time_s"] = _time.perf_counter() - start
    if keep == "none" or (keep == "failed" and row["status"] == "ok"):
        shutil.rmtree(folder, ignore_errors=True)
    return row


def check_sweep(spec: SweepSpec, fmu_dir: Path | None = None) -> dict[str, str]:
    """Before any run: the system can be made, every swept name is a settable variable and
    every figure's signal is recorded (FMUs are built here once, for all workers). Returns the
    figures' units by name."""
    where = spec.path
    simulation = Simulation(spec.system, mode=spec.mode, fmu_dir=fmu_dir)  # type: ignore[arg-type]
    try:
        driven = {c.target for c in spec.system.connections}
        for name in spec.parameters:
            owner, _, variable = name.partition(".")
            if owner not in simulation.components or "@" in name:
                continue  # system.step / system.stop_time, or an event the master checks
            var = simulation.components[owner].variables.get(variable)
            if var is None:
                raise SweepFileError(where, f"parameters.{name}",
                                     f"{owner} has no variable {variable!r}")
            if var.causality not in ("parameter", "input") or (owner, variable) in driven:
                why = "driven by a connection" if (owner, variable) in driven else var.causality
                raise SweepFileError(where, f"parameters.{name}", f"cannot be set ({why})")
        for figure in spec.figures:
            for signal in figure.signals:
                if signal not in simulation.recorded:
                    raise SweepFileError(where, f"figures.{figure.name}",
                                         f"{signal!r} is not recorded by the system "
                                         f"(recorded: {', '.join(simulation.recorded)})")
        units = dict(zip(simulation.recorded, simulation.recorded_units))
        return {f.name: figure_unit(f, units[f.signal]) for f in spec.figures}
    finally:
        simulation.close()


def _worker_housekeeping() -> Any:
    """A worker plugin that has the master unpack FMUs into the worker's own directory, which
    goes with the worker: a worker process is ended by its nanny, past the exit handlers that
    remove them in a plain process (:func:`ccpp_cosim.master.components.remove_extractions`)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class Housekeeping(WorkerPlugin):
        name = "ccpp-cosim-housekeeping"

        def setup(self, worker: Any) -> None:
            from ccpp_cosim.master.components import unpack_fmus_into

            unpack_fmus_into(worker.local_directory)

        def teardown(self, worker: Any) -> None:
            from ccpp_cosim.master.components import remove_extractions
            from ccpp_cosim.sweep.workers import release_warm_components

            release_warm_components()
            remove_extractions()

    return Housekeeping()


@contextlib.contextmanager
def dask_client(n_workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A client of a running scheduler, or of a local cluster of ``n_workers`` (default: one
    per CPU) single-threaded worker processes on the loopback address; closed on leaving."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        where = ({"scheduler_file": scheduler} if scheduler.endswith(".json")
                 else {"address": scheduler})
        if "scheduler_file" in where and not Path(scheduler).is_file():
            raise SweepFileError(None, "--scheduler", f"no scheduler file {scheduler}")
        with Client(**where, timeout="20s") as client:
            client.register_plugin(_worker_housekeeping())
            yield client
        return
    if n_workers is None:
        n_workers = os.cpu_count() or 2
    if n_workers < 1:
        raise SweepFileError(None, "--workers", f"{n_workers!r} must be at least 1")
    from ccpp_cosim.master.components import forget_fmu_resources

    forget_fmu_resources()  # the workers inherit sys.path: not an FMU's bundled packages
    # A run that takes its worker process down (a crash in native FMU code) is tried once more
    # on a fresh worker, then recorded as failed, rather than killing four workers in turn.
    # A worker holds only the run it is computing (worker-saturation 1: the others wait on the
    # scheduler), so a worker that dies takes no queued run's retry with it.
    # Dask's scratch space (the workers' folders, spill and lock files) goes with the cluster.
    with tempfile.TemporaryDirectory(prefix="ccpp_dask_") as scratch, \
            dask.config.set({"distributed.scheduler.allowed-failures": 1,
                             "distributed.scheduler.worker-saturation": 1.0,
                             "temporary-directory": scratch, **QUIET_WORKERS}), \
            LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                         host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.register_plugin(_worker_housekeeping())
        yield client


def _write_manifest(spec: SweepSpec, out_dir: Path, cases: list[Case],
                    units: dict[str, str]) -> None:
    manifest = {
        "sweep": spec.name, "system": spec.system.name,
        "system_file": str(spec.system.path) if spec.system.path else None,
        "mode": spec.mode, "method": spec.method, "samples": spec.samples, "seed": spec.seed,
        "parameters": spec.parameters, "figures": [f.name for f in spec.figures],
        "figure_units": units,
        "runs": len(cases), "system_fingerprint": spec.fingerprint(),
    }
    (out_dir / "sweep.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


def run_sweep(spec: SweepSpec, out_dir: Path | str, n_workers: int | None = None,
              scheduler: str | None = None, client: Any = None, keep: Keep = "failed",
              retry_failed: bool = False, restart: bool = False, progress: bool = True,
              fmu_dir: Path | None = None, check: bool = True) -> SweepResult:
    """Run every run of ``spec`` not yet in ``<out_dir>/results.csv``.

    ``client``: an open ``dask.distributed.Client`` to use (kept open); otherwise one is made
    from ``scheduler`` or a local cluster of ``n_workers`` processes (default: one per CPU),
    and closed at the end.
    ``keep``: which run folders stay. ``retry_failed``: rerun the failed rows too.
    ``restart``: start a new table (the old one is deleted).
    """
    start = _time.perf_counter()
    out_dir = Path(out_dir).resolve()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ResultsError.from_os_error(error, out_dir) from None
    with interrupts.catching_interrupts():
        return _run_sweep(spec, out_dir, start, n_workers, scheduler, client, keep, retry_failed,
                          restart, progress, fmu_dir, check)


def _run_sweep(spec: SweepSpec, out_dir: Path, start: float, n_workers: int | None,
               scheduler: str | None, client: Any, keep: Keep, retry_failed: bool, restart: bool,
               progress: bool, fmu_dir: Path | None, check: bool) -> SweepResult:
    table_path = out_dir / TABLE_NAME
    if restart:
        table_path.unlink(missing_ok=True)
        table_path.with_suffix(".parquet").unlink(missing_ok=True)
    units = check_sweep(spec, fmu_dir) if check else {}
    if interrupts.requested():
        raise SimulationInterrupted(_time.perf_counter() - start, "sweep", " before its first run")
    cases = spec.runs()
    table = ResultTable(table_path, table_columns(spec.parameters, [f.name for f in spec.figures]))
    _write_manifest(spec, out_dir, cases, units)
    done = table.done(retry_failed)
    todo = [case for case in cases if case.run_id not in done]
    ran_ids: list[str] = []
    failed = 0
    try:
        if todo:
            owned = contextlib.nullcontext(client) if client is not None else dask_client(
                n_workers, scheduler)
            with contextlib.ExitStack() as stack:
                with interrupts.ignored_by_children():  # a terminal's Ctrl-C is ours to handle
                    active = stack.enter_context(owned)
                failed = _submit_all(active, spec, todo, out_dir, table, ran_ids, keep, progress,
                                     fmu_dir, start)
    except SimulationInterrupted:
        _mark_interrupted(out_dir)
        raise
    finally:
        parquet = table.finish(case.run_id for case in cases)
        with contextlib.suppress(OSError):
            (out_dir / "runs").rmdir()  # only if no run folder was kept
    return SweepResult(table_path, parquet, len(cases), len(ran_ids), len(cases) - len(todo),
                       failed, _time.perf_counter() - start, ran_ids)


def _mark_interrupted(out_dir: Path) -> None:
    manifest = out_dir / "sweep.json"
    with contextlib.suppress(OSError, ValueError):
        data = json.loads(manifest.read_text(encoding="utf-8"))
        data["status"] = "interrupted"
        manifest.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


#: Settings of a local cluster that keep Dask's own housekeeping from taking the interpreter
#: lock from a run. A worker's event loop runs in a thread of the process that steps the run;
#: whenever it wakes it waits for the lock (up to the 5 ms switch interval), then forces the
#: run to hand it over, and it hands it back at each system call it makes. Off: the
#: statistical profiler (samples every thread's stack each 10 ms), the GIL-contention monitor
#: (each 1 ms, when gilknocker is installed), the worker's spill and pause checks of its own
#: memory (each 100 ms; a sweep keeps no data on workers: each result is taken and released
#: at once. The nanny, a process of its own, still ends a worker past 95 % of its memory).
#: Slower: the event-loop health tick (20 ms -> 1 s; a loop blocked 3 s is still reported) and
#: the system monitor (CPU, memory, disk and network counters, 0.5 s -> 5 s, a dozen reads
#: of /proc each time). Heartbeats (every 0.5 s) are untouched: a run of minutes never looks
#: like a dead worker.
QUIET_WORKERS = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.worker.memory.spill": False,
                 "distributed.worker.memory.target": False,
                 "distributed.worker.memory.pause": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s"}

#: Runs in flight per worker thread: one, so that every worker holds only the run it computes.
#: A worker killed by its run (a crash in native code) then takes no other run with it; with
#: two per thread its queued neighbour died with it, was queued behind the crashing run's retry
#: on the next worker, died again and was failed by Dask (allowed-failures 1) for a crash not
#: its own. The scheduler's graph and the client's futures stay the size of the cluster.
WINDOW_PER_THREAD = 1


class _Window:
    """The size of the submission window: the threads of the workers alive now, asked of the
    scheduler before every round of submissions (a worker restarting after a crash has none,
    so the runs in flight never outnumber the threads that can compute them)."""

    def __init__(self, client: Any) -> None:
        self.client = client

    def __call__(self) -> int:
        threads = sum(self.client.nthreads().values())
        return max(1, WINDOW_PER_THREAD * threads)


class _Progress:
    """A tqdm bar with runs per minute and the estimated end (UTC clock time)."""

    def __init__(self, total: int, name: str, enabled: bool) -> None:
        self.start = _time.perf_counter()
        self.total, self.done, self.failed = total, 0, 0
        self.bar = tqdm(total=total, unit="run", desc=name, disable=not enabled, file=sys.stderr,
                        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += not ok
        self.bar.update(1)
        if self.bar.disable:
            return
        rate = self.done / max(_time.perf_counter() - self.start, 1e-9)
        left = (self.total - self.done) / rate
        end = _time.strftime("%H:%M:%S", _time.gmtime(_time.time() + left))
        failed = f", {self.failed} failed" if self.failed else ""
        self.bar.set_postfix_str(f"{rate * 60:.1f} runs/min, ends ~{end} UTC{failed}",
                                 refresh=False)

    def close(self) -> None:
        self.bar.close()


def _lost_run(case: Case, future: Any) -> dict[str, Any]:
    """The row of a run whose task failed on the cluster (its worker died, twice)."""
    try:
        error: BaseException = future.exception()
    except (Exception, asyncio.CancelledError) as cancelled:  # cancelled ones raise
        error = cancelled
    return {"run_id": case.run_id, **case.values, "status": "error",
            "message": f"task failed on the cluster: {type(error).__name__}: {error}"}


def _prepare_workers(client: Any, spec: SweepSpec, fmu_dir: Path | None,
                     plugins: list[str]) -> str:
    """FMUs shipped, what the workers must see checked on each, the system sent and workers
    warmed; returns the name every run gives for the system; the plugins registered are
    appended to ``plugins``."""
    from ccpp_cosim.sweep import workers

    system, shipped = workers.ship_fmus(client, spec.system, spec.mode, fmu_dir)
    plugins += [shipped] if shipped else []
    problem = workers.check_workers(client, workers.needed_on_workers(system, spec.mode))
    if problem is not None:
        raise SweepFileError(spec.path, "system", problem)
    plugins.append(workers.send_system(client, system, spec.mode, spec.figures))
    return plugins[-1]


_INTERRUPT_CHECK_S = 0.1  # how long a wait for the next finished run goes without a Ctrl-C check


def _wait_for_one(futures: list[Any]) -> None:
    """Block until one of ``futures`` has finished (or failed), or a short time has passed, so a
    finished run is taken at once (no polling delay per run) and an interrupt is still seen."""
    from distributed import wait

    try:
        wait(futures, timeout=_INTERRUPT_CHECK_S, return_when="FIRST_COMPLETED")
    except TimeoutError:
        pass


def _submit_all(client: Any, spec: SweepSpec, todo: list[Case], out_dir: Path,
                table: ResultTable, ran_ids: list[str], keep: Keep, progress: bool,
                fmu_dir: Path | None, start: float) -> int:
    """Stream the runs through the cluster: at most a window of them submitted, each row
    written and its future released as it finishes, so that nothing finished lives only on
    a worker (a lost worker costs its run in flight, which Dask runs elsewhere)."""
    from ccpp_cosim.sweep.workers import withdraw

    plugins: list[str] = []
    try:
        return _stream(client, spec, _prepare_workers(client, spec, fmu_dir, plugins), todo,
                       out_dir, table, ran_ids, keep, progress, start)
    finally:
        withdraw(client, plugins)


def _stream(client: Any, spec: SweepSpec, system: str, todo: list[Case], out_dir: Path,
            table: ResultTable, ran_ids: list[str], keep: Keep, progress: bool,
            start: float) -> int:
    from distributed import as_completed

    from ccpp_cosim.sweep.workers import run_on_worker, write_run_folder

    # ``system`` names the worker plugin that holds the system: the scheduler keeps it for
    # every worker, present or joining (a scattered copy would die with the workers that hold
    # it: a run that crashes two workers would cancel every run after it), and a task carries
    # only its values.
    batch = uuid.uuid4().hex[:8]  # task keys unique to this call, on a shared scheduler too
    upcoming = iter(todo)
    in_flight: dict[Any, Case] = {}
    finished = as_completed()
    window = _Window(client)

    def top_up() -> None:
        for _ in range(window() - len(in_flight)):  # one question to the scheduler a top-up
            case = next(upcoming, None)
            if case is None:
                return
            future = client.submit(run_on_worker, system, case.values, case.run_id, keep,
                                   key=f"run-{case.run_id}-{batch}", pure=False)
            in_flight[future] = case
            finished.add(future)

    bar = _Progress(len(todo), spec.name, progress)
    try:
        top_up()
        while in_flight:
            if interrupts.requested():
                raise SimulationInterrupted(_time.perf_counter() - start, "sweep",
                                            f" of wall time, after {len(ran_ids)} of "
                                            f"{len(todo)} runs (the table has every finished run)")
            done = finished.next_batch(block=False)
            if not done:
                _wait_for_one(list(in_flight))
                continue
            for future in done:
                case = in_flight.pop(future)
                row = future.result() if future.status == "finished" else _lost_run(case, future)
                future.release()
                files = row.pop("_files", None)
                if files is not None:
                    write_run_folder(out_dir / "runs" / case.run_id, files)
                table.append(row)
                ran_ids.append(case.run_id)
                bar.update(row["status"] == "ok")
            top_up()
    except BaseException:
        client.cancel(list(in_flight))
        raise
    finally:
        bar.close()
    return bar.failed
