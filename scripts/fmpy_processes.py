"""Many fmpy processes that load, run and exit: how many abort (issue 14's exit-time check).

Each process simulates the given FMUs one after another with fmpy's ``simulate_fmu`` and then
exits the ordinary way (no ``os._exit``): whatever the FMUs' native libraries do at exit shows
in the exit status. Builds the default system's FMUs (FMI 2.0 or, ``--fmi-version 3.0``, the
FMI 3.0 builds; or takes ``--fmu`` files) and runs ``--processes`` of them, two at a time; prints
the count of clean exits and every failure.

Usage: python scripts/fmpy_processes.py [--processes 100] [--runtime ccpp|pythonfmu]
                                        [--fmi-version 2.0|3.0] [--fmu F ...]
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from ccpp_cosim.build import build_fmu, discover
from ccpp_cosim.export import RUNTIMES
from ccpp_cosim.export.fmi3 import build_fmi3

CHILD = """
import sys
from fmpy import simulate_fmu
for fmu in sys.argv[1:]:
    simulate_fmu(fmu, stop_time=0.01, output_interval=1e-3)
"""
DEFAULT_FMUS = ("bldc", "propeller", "linkage", "controller")


def run_one(fmus: list[Path]) -> int:
    return subprocess.run([sys.executable, "-c", CHILD, *map(str, fmus)], capture_output=True,
                          timeout=600).returncode


def describe(code: int) -> str:
    return f"signal {signal.Signals(-code).name}" if code < 0 else f"exit {code}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--processes", type=int, default=100)
    parser.add_argument("--runtime", choices=RUNTIMES, default="ccpp")
    parser.add_argument("--fmi-version", choices=("2.0", "3.0"), default="2.0")
    parser.add_argument("--fmu", type=Path, nargs="*", default=[])
    args = parser.parse_args()
    build = build_fmu if args.fmi_version == "2.0" else build_fmi3
    with tempfile.TemporaryDirectory(prefix="ccpp_processes_") as tmp:
        sources = discover()
        fmus = args.fmu or [build(sources[name], Path(tmp), args.runtime)
                            for name in DEFAULT_FMUS]
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            codes = list(pool.map(lambda _: run_one(fmus), range(args.processes)))
    counts = collections.Counter(codes)
    print(f"{args.processes} fmpy processes (FMI {args.fmi_version}, {args.runtime} runtime, "
          f"{', '.join(f.name for f in fmus)}): {counts.get(0, 0)} clean exits")
    for code, count in sorted(counts.items()):
        if code:
            print(f"  {count} x {describe(code)}")
    return 0 if counts.get(0, 0) == args.processes else 1


if __name__ == "__main__":
    sys.exit(main())
