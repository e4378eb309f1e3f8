"""``ccpp-cosim sweep``: run a parameter sweep or ensemble on Dask, write its table and plots."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

NAME = "sweep"
HELP = "run a parameter sweep / Monte Carlo / Latin hypercube ensemble of a system on Dask"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="sweep file (.toml), see docs/sweeps.md")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: out/sweeps/<sweep name>)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2,
                        help="worker processes of the local cluster (one thread each)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="use a running Dask scheduler (tcp://host:port, or a scheduler "
                             "file *.json) instead of a local cluster; FMUs are shipped to its "
                             "workers, in-process model modules must be importable there")
    parser.add_argument("--mode", choices=("fmu", "in-process"), default=None,
                        help="override the sweep file's mode")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="use prebuilt FMUs from this folder (ccpp-cosim build)")
    parser.add_argument("--keep-runs", choices=("none", "failed", "all"), default="failed",
                        help="which run folders (CSV of each run) to keep under OUT/runs/")
    parser.add_argument("--retry-failed", action="store_true",
                        help="rerun the runs that failed before (successful ones are skipped)")
    parser.add_argument("--restart", action="store_true",
                        help="discard the table in OUT and run every run again")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs (id and parameter values) and run nothing")
    parser.add_argument("--no-plots", action="store_true", help="write no plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim.sweep.engine import run_sweep
    from ccpp_cosim.sweep.plots import plot_sweep
    from ccpp_cosim.sweep.spec import load_sweep

    from ccpp_cosim.sweep.spec import SweepFileError

    if args.workers < 1 and args.scheduler is None:
        raise SweepFileError(None, "--workers", f"{args.workers} must be at least 1")
    spec = load_sweep(args.spec)
    if args.mode is not None:
        spec = dataclasses.replace(spec, mode=args.mode)
    cases = spec.runs()
    if args.dry_run:
        print(f"{spec.name}: {len(cases)} runs of {spec.system.name} ({spec.mode})")
        for case in cases:
            values = ", ".join(f"{k} = {v!r}" for k, v in case.values.items())
            print(f"{case.run_id}  {values}")
        return 0
    out = args.out or Path("out") / "sweeps" / spec.name
    from ccpp_cosim.master.records import writable_folder

    writable_folder(out, "--out" if args.out else "the output folder")
    where = args.scheduler or f"local cluster of {args.workers} worker processes"
    print(f"{spec.name}: {len(cases)} runs of {spec.system.name} ({spec.mode}) on {where}")
    result = run_sweep(spec, out, n_workers=args.workers, scheduler=args.scheduler,
                       keep=args.keep_runs, retry_failed=args.retry_failed, restart=args.restart,
                       progress=not args.no_progress and sys.stderr.isatty(), fmu_dir=args.fmu_dir)
    rate = f", {result.throughput:.2f} runs/s" if result.ran else ""
    print(f"ran {result.ran}, skipped {result.skipped} already done, failed {result.failed} "
          f"(of {result.total}) in {result.wall_time:.1f} s{rate}")
    print(f"table: {result.table}")
    if result.parquet is not None:
        print(f"table: {result.parquet}")
    if result.failed:
        print(f"failed runs: see the status and message columns; their folders are in "
              f"{out / 'runs'}" if args.keep_runs != "none" else
              "failed runs: see the status and message columns")
    if not args.no_plots:
        for png in plot_sweep(spec, result.table, out):
            print(f"plot: {png}")
    return 0
