"""Sweep throughput on Dask: the same sweep serially in one process, on 1 and on 2 workers.

The sweep is a grid over the lag-chain system (three lags after a step), each run long enough
(``--steps`` communication steps) that it is CPU-bound. Four ways, side by side in one run:

1. serial: ``execute_run`` called for one run after the other in one plain process (no Dask;
   a process of its own, because the local clusters' scheduler and nannies run in threads of
   this one and would take the interpreter lock from a loop here);
2. a local cluster of 1 worker process (one thread);
3. a local cluster of 2 worker processes;
4. two plain processes (concurrent.futures, no Dask): the parallelism the machine gives now.

The clusters are started and warmed up (modules imported on every worker) before the clock
starts; their start-up time is printed apart. The four ways alternate round by round and the
best round of each counts. Besides wall time, the CPU seconds of the whole process tree
(client, scheduler, workers) are summed for each way: they show Dask's overhead even when other
jobs share the cores and make wall-time ratios meaningless. Prints runs/s and runs per minute,
the 2-vs-1-worker speed-up (target ≥ 1.8× on two cores), the per-run overhead of Dask against
the serial run, and the time of one run measured inside a (warm) worker against the same run in
a plain loop (median of the rows' ``wall_time_s``; target ≤ 5 %).
``--dask-defaults`` adds a fifth way, a 1-worker cluster whose workers keep Dask's default
settings but the profiler's (the local cluster before commit 898f9a1): the effect of
``QUIET_WORKERS`` measured side by side.
Usage: python bench/sweep_scaling.py [--runs 16] [--steps 10000] [--mode in-process|fmu]
       [--repeat 3] [--system lag-chain|ccpp] [--dask-defaults]
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import shutil
import statistics
import tempfile
import time
from unittest import mock
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import psutil

from ccpp_cosim import systems
from ccpp_cosim.master import load_system
from ccpp_cosim.sweep import SweepSpec, parse_sweep, run_sweep
from ccpp_cosim.sweep import engine
from ccpp_cosim.sweep.engine import check_sweep, dask_client, execute_run


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and all its live children: client, scheduler,
    worker processes. Unlike wall time, it does not grow when other jobs share the cores."""
    me = psutil.Process()
    total = 0.0
    for process in [me, *me.children(recursive=True)]:
        try:
            times = process.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def timed(function: Callable[[], float]) -> tuple[float, float]:
    """(wall time the function reports, CPU seconds of the process tree while it ran)."""
    before = cpu_seconds()
    wall = function()
    return wall, cpu_seconds() - before


def make_spec(runs: int, steps: int, mode: str, system_name: str = "lag-chain") -> SweepSpec:
    """The lag chain at 1/steps s over 1 s, the gain of its last lag swept; or the default
    system (``ccpp``) over ``steps`` of its own 2 ms steps, its speed loop's kp swept over ±20 %."""
    system = load_system(systems.resolve(system_name))
    if system_name == "ccpp":
        system = system.with_changes(stop_time=steps * system.step)
        from ccpp_cosim.controller.model import DEFAULT_SPEED_GAINS

        gains = [DEFAULT_SPEED_GAINS.kp * (0.8 + 0.4 * k / max(runs - 1, 1)) for k in range(runs)]
        return parse_sweep({"sweep": {"name": "scaling", "mode": mode},
                            "parameters": {"controller.speed_kp": gains},
                            "figures": {"rpm_end": {"signal": "bldc.speed_rpm", "kind": "final"},
                                        "thrust": {"signal": "propeller.thrust",
                                                   "kind": "mean"}}},
                           system=system)
    system = system.with_changes(step=1.0 / steps, stop_time=1.0)
    gains = [0.5 + k * 0.25 for k in range(runs)]
    return parse_sweep({"sweep": {"name": "scaling", "mode": mode},
                        "parameters": {"lag3.K": gains},
                        "figures": {"y_end": {"signal": "lag3.y", "kind": "final"},
                                    "settle": {"signal": "lag3.y", "kind": "settling_time"}}},
                       system=system)


#: Way → the wall time of each run measured where it ran (``wall_time_s`` of its row) [s].
INSIDE: dict[str, list[float]] = {}


def on_cluster(spec: SweepSpec, out: Path, client: object, key: str) -> float:
    from ccpp_cosim.sweep import read_table

    result = run_sweep(spec, out, client=client, progress=False, keep="none", check=False)
    if result.failed or result.ran != result.total:
        from ccpp_cosim.sweep import read_table

        messages = sorted(set(read_table(result.table)["message"]) - {""})
        raise SystemExit(f"{result.failed} of {result.total} runs failed (ran {result.ran}): "
                         f"{'; '.join(messages)[:400]}")
    INSIDE.setdefault(key, []).extend(read_table(result.table)["wall_time_s"].tolist())
    return result.wall_time


def _warm(_: int) -> None:
    import ccpp_cosim.sweep.engine  # noqa: F401


def _run_case(spec: SweepSpec, case: object, out: str) -> tuple[str, float]:
    row = execute_run(spec.system, case.values, case.run_id, spec.mode, spec.figures, out, None,
                      "none")
    return row["status"], row["wall_time_s"]


def plain_processes(spec: SweepSpec, out: Path, pool: ProcessPoolExecutor, key: str) -> float:
    """The same runs on a pool of plain processes (no Dask); with one process, the runs one
    after the other in one process, the serial reference."""
    start = time.perf_counter()
    cases = spec.runs()
    rows = list(pool.map(_run_case, [spec] * len(cases), cases,
                         [str(out / "runs" / c.run_id) for c in cases]))
    assert [status for status, _ in rows] == ["ok"] * len(cases)
    INSIDE.setdefault(key, []).extend(wall for _, wall in rows)
    return time.perf_counter() - start


#: The local cluster's worker settings before QUIET_WORKERS had more than the profiler and the
#: GIL monitor off (commit 0b8f450): Dask's defaults otherwise.
BEFORE = {"distributed.worker.profile.enabled": False,
          "distributed.admin.system-monitor.gil.enabled": False}


def started(workers: int, settings: dict[str, object] | None = None
            ) -> tuple[contextlib.AbstractContextManager, object, float]:
    """A local cluster of the sweep (its workers with ``settings`` in place of QUIET_WORKERS),
    warm; (its context manager, client, start-up time [s])."""
    start = time.perf_counter()
    chosen = (mock.patch.dict(engine.QUIET_WORKERS, settings, clear=True)
              if settings is not None else contextlib.nullcontext())
    with chosen:  # read when the cluster starts its workers
        manager = dask_client(n_workers=workers)
        client = manager.__enter__()
    client.run(_warm, 0)
    return manager, client, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=10000, help="steps per run")
    parser.add_argument("--system", choices=("lag-chain", "ccpp"), default="lag-chain",
                        help="the lag chain, or the default system (its own 2 ms step; e.g. "
                             "--system ccpp --steps 500 for 1 s a run)")
    parser.add_argument("--mode", choices=("in-process", "fmu"), default="in-process")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many sweeps")
    parser.add_argument("--dask-defaults", action="store_true",
                        help="also a 1-worker cluster with Dask's default worker settings but "
                             "the profiler (the settings before commit 898f9a1), side by side")
    args = parser.parse_args()

    spec = make_spec(args.runs, args.steps, args.mode, args.system)
    load_before = os.getloadavg()[0]
    check_sweep(spec)  # builds the FMUs once (fmu mode), outside every clock
    work = Path(tempfile.mkdtemp(prefix="sweep_scaling_"))
    try:
        # The clusters stay up (idle workers cost little) and the ways alternate round by
        # round, so that a change in the machine's load hits all of them alike.
        manager_one, one_worker, start_one = started(1)
        try:
            manager_two, two_workers, start_two = started(2)
            try:
                with contextlib.ExitStack() as optional:
                    defaults = None
                    if args.dask_defaults:
                        manager, defaults, _ = started(1, BEFORE)
                        optional.push(manager.__exit__)
                    walls: dict[str, list[float]] = {"serial": [], "one": [], "two": [],
                                                     "pool": []}
                    if defaults is not None:
                        walls["dflt"] = []
                    cpus: dict[str, list[float]] = {key: [] for key in walls}
                    spawn = multiprocessing.get_context("spawn")
                    with ProcessPoolExecutor(2, mp_context=spawn) as pool, \
                            ProcessPoolExecutor(1, mp_context=spawn) as single:
                        list(pool.map(_warm, range(2)))
                        list(single.map(_warm, range(1)))
                        for k in range(args.repeat):
                            ways = {
                                "serial": lambda: plain_processes(spec, work / f"serial-{k}",
                                                                  single, "serial"),
                                "one": lambda: on_cluster(spec, work / f"one-{k}", one_worker,
                                                          "one"),
                                "two": lambda: on_cluster(spec, work / f"two-{k}", two_workers,
                                                          "two"),
                                "pool": lambda: plain_processes(spec, work / f"pool-{k}", pool,
                                                                "pool"),
                            }
                            if defaults is not None:
                                ways["dflt"] = lambda: on_cluster(spec, work / f"dflt-{k}",
                                                                  defaults, "dflt")
                            for key, way in ways.items():
                                wall, cpu = timed(way)
                                walls[key].append(wall)
                                cpus[key].append(cpu)
            finally:
                manager_two.__exit__(None, None, None)
        finally:
            manager_one.__exit__(None, None, None)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    serial_time, one, two, pool_time = (min(walls[key])
                                        for key in ("serial", "one", "two", "pool"))
    cpu = {key: min(values) for key, values in cpus.items()}

    n = args.runs
    load_after = os.getloadavg()[0]
    print(f"sweep: {n} runs of {args.system}, {args.steps} steps each, {args.mode}; "
          f"best of {args.repeat}")
    print(f"{'':22s}{'wall [s]':>10s}{'runs/s':>10s}{'CPU [s]':>10s}{'CPU/run [ms]':>14s}")
    for label, key, wall in (("serial, one process", "serial", serial_time),
                             ("dask, 1 worker", "one", one), ("dask, 2 workers", "two", two),
                             ("2 plain processes", "pool", pool_time)):
        print(f"{label:22s}{wall:10.2f}{n / wall:10.2f}{cpu[key]:10.2f}"
              f"{cpu[key] / n * 1e3:14.1f}")
    print(f"cluster start-up (not in the walls): 1 worker {start_one:.2f} s, "
          f"2 workers {start_two:.2f} s")
    print(f"speed-up 2 workers / 1 worker:   {one / two:.2f}x (target >= 1.8x)")
    print(f"speed-up 2 workers / serial:     {serial_time / two:.2f}x")
    print(f"speed-up 2 plain processes / serial: {serial_time / pool_time:.2f}x (what the "
          f"machine's free cores allow now; 1-min load {load_before:.1f} before, "
          f"{load_after:.1f} after)")
    print(f"dask 2 workers / 2 plain processes: {two / pool_time:.3f}x")
    print(f"dask 1 worker / serial:          {one / serial_time:.3f}x; per-run overhead "
          f"{(one - serial_time) / n * 1e3:+.1f} ms of {serial_time / n * 1e3:.1f} ms per run")
    inside_plain = statistics.median(INSIDE["serial"])
    inside_worker = statistics.median(INSIDE["one"])
    print(f"one run inside a worker (median of its own wall time): {inside_worker * 1e3:.1f} ms "
          f"against {inside_plain * 1e3:.1f} ms in a plain loop: "
          f"{(inside_worker / inside_plain - 1) * 100:+.1f} % (target <= 5 %)")
    firsts = INSIDE["one"][::n]  # one worker runs a sweep's runs in its order
    print(f"first run of each sweep on the worker (after the warm-up plugin): "
          f"{statistics.median(firsts) * 1e3:.1f} ms (median of {len(firsts)}) against "
          f"{inside_worker * 1e3:.1f} ms for all its runs")
    print(f"runs per minute: serial {60 * n / serial_time:.0f}, dask 1 worker {60 * n / one:.0f}, "
          f"dask 2 workers {60 * n / two:.0f}")
    print(f"CPU per run, dask 1 worker / serial: {cpu['one'] / cpu['serial']:.3f}x (per-run "
          f"overhead {(cpu['one'] / cpu['serial'] - 1) * 100:+.1f} %, target <= 5 %; the "
          f"steadier figure when other jobs share the cores)")
    if "dflt" in walls:
        before = statistics.median(INSIDE["dflt"])
        print(f"with Dask's default worker settings (profiler off), 1 worker: one run inside "
              f"{before * 1e3:.1f} ms ({(before / inside_plain - 1) * 100:+.1f} %), CPU per run "
              f"{cpu['dflt'] / cpu['serial']:.3f}x serial "
              f"({(cpu['dflt'] / cpu['serial'] - 1) * 100:+.1f} %), "
              f"wall {min(walls['dflt']):.2f} s")
    print(f"CPU per run, dask 2 workers / serial: {cpu['two'] / cpu['serial']:.3f}x "
          f"(overhead {(cpu['two'] - cpu['serial']) / n * 1e3:+.1f} ms CPU per run, client, "
          f"scheduler and workers together)")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
