"""A long sweep's client does not grow with the runs done: 10 000 short runs on a local cluster.

The sweep is a line of gains of a first-order lag (``--steps`` steps a run, so that the runs are
short and the sweep measures what Dask and the client keep per run). While it runs, a watcher
thread samples, about once a second: the runs in the table, this process's resident memory and
its number of Python objects (the client, and the local cluster's scheduler, which lives in this
process), the client's futures and the scheduler's tasks. Printed at each tenth of the sweep,
then the growth from the first tenth to the end per 1000 runs: flat means that neither the
client's memory nor the scheduler's task graph grows with the runs done.
Usage: python bench/sweep_many.py [--runs 10000] [--workers 2] [--steps 10]
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

import psutil

from ccpp_cosim.master import parse_system
from ccpp_cosim.sweep import parse_sweep, read_table, run_sweep
from ccpp_cosim.sweep.engine import TABLE_NAME, dask_client


def lag_sweep(runs: int, steps: int) -> object:
    system = parse_system({
        "system": {"name": "lag", "step": 1e-3, "stop_time": steps * 1e-3},
        "components": {
            "source": {"model": "ccpp_cosim.blocks:StepSource", "parameters": {"final": 1.0}},
            "lag": {"model": "ccpp_cosim.blocks:FirstOrderLag", "parameters": {"T": 0.01}}},
        "connections": [{"from": "source.y", "to": "lag.u"}]})
    return parse_sweep({"sweep": {"name": "many"},
                        "parameters": {"lag.K": {"start": 1.0, "stop": 2.0, "num": runs}},
                        "figures": {"y_end": {"signal": "lag.y", "kind": "final"}}},
                       system=system)


def _tasks(dask_scheduler: object) -> int:
    return len(dask_scheduler.tasks)


def rows_in(table: Path) -> int:
    try:
        with table.open("rb") as handle:
            return max(sum(1 for _ in handle) - 1, 0)
    except OSError:
        return 0


class Watcher(threading.Thread):
    """Samples (runs done, RSS [B], Python objects, client futures, scheduler tasks)."""

    def __init__(self, client: object, table: Path, period: float = 1.0) -> None:
        super().__init__(daemon=True)
        self.client, self.table, self.period = client, table, period
        self.samples: list[tuple[int, int, int, int, int]] = []
        self.running = threading.Event()
        self.running.set()

    def run(self) -> None:
        me = psutil.Process()
        while self.running.is_set():
            try:
                tasks = self.client.run_on_scheduler(_tasks)
            except Exception:  # noqa: BLE001 - the cluster closing at the end
                break
            self.samples.append((rows_in(self.table), me.memory_info().rss,
                                 len(gc.get_objects()), len(self.client.futures), tasks))
            time.sleep(self.period)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--steps", type=int, default=10, help="steps per run")
    args = parser.parse_args()

    spec = lag_sweep(args.runs, args.steps)
    out = Path(tempfile.mkdtemp(prefix="sweep_many_"))
    try:
        with dask_client(n_workers=args.workers) as client:
            watcher = Watcher(client, out / TABLE_NAME)
            watcher.start()
            start = time.perf_counter()
            result = run_sweep(spec, out, client=client, progress=False)
            wall = time.perf_counter() - start
            watcher.running.clear()
            watcher.join()
            table = read_table(result.table)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    assert (result.ran, result.failed, len(table["run_id"])) == (args.runs, 0, args.runs)

    samples = watcher.samples
    print(f"sweep: {args.runs} runs of {args.steps} steps on {args.workers} workers, "
          f"{wall:.1f} s ({60 * args.runs / wall:.0f} runs/min); 1-min load "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'runs done':>10s}{'RSS [MB]':>10s}{'objects':>10s}{'futures':>9s}{'tasks':>7s}")
    shown = -1
    for done, rss, objects, futures, tasks in samples:
        if done * 10 // args.runs > shown:
            shown = done * 10 // args.runs
            print(f"{done:10d}{rss / 2**20:10.1f}{objects:10d}{futures:9d}{tasks:7d}")
    print(f"most futures at once {max(s[3] for s in samples)}, most scheduler tasks "
          f"{max(s[4] for s in samples)} (window: one per worker thread)")
    first = next(s for s in samples if s[0] >= args.runs // 10)
    last = samples[-1]
    per_k = 1000 / max(last[0] - first[0], 1)
    print(f"growth per 1000 runs from {first[0]} to {last[0]} runs done: "
          f"RSS {(last[1] - first[1]) * per_k / 2**10:+.0f} kB, "
          f"Python objects {(last[2] - first[2]) * per_k:+.0f}")


if __name__ == "__main__":
    main()
