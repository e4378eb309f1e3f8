"""Run the whole test suite in shuffled orders and under CPU load, and say whether each run passed.

A suite that passes only in its file order, or only on an idle machine, hides order dependence
(shared state, leftover files) and timing dependence (a deadline, a race). Before a release:

    python scripts/suite_under_stress.py                      # seeds 1 and 2, then 2 busy processes
    python scripts/suite_under_stress.py --seeds 7 --busy 0   # one shuffled run only

Each run is ``python -m pytest -q -p random_order --random-order-bucket=B --random-order-seed=N``
(pytest-random-order, in the test extra; bucket ``module`` shuffles the modules and the tests in
each, ``global`` mixes all tests, re-creating module fixtures as it goes, much slower), or the
plain suite with N processes spinning on the CPU beside it. The pytest summary line of each run
and its wall time are printed; the exit code is 0 only if every run passed.
"""

from __future__ import annotations

import argparse
import multiprocessing
import multiprocessing.synchronize
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def spin(stop: multiprocessing.synchronize.Event) -> None:
    """Burn one CPU until ``stop`` is set."""
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x = (x * 1103515245 + 12345) & 0x7FFFFFFF


def run_suite(extra: list[str], label: str) -> bool:
    """Run pytest with ``extra`` options; print its last line and the wall time."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *extra], cwd=REPO, capture_output=True, text=True)
    summary = next((line for line in reversed(done.stdout.splitlines()) if line.strip()),
                   "(no output)")
    print(f"{label}: {summary.strip('= ')} [{time.monotonic() - start:.0f} s]", flush=True)
    if done.returncode != 0:
        # the whole output kept, for the failure's traceback (a failure under load may not
        # come back when the test is run again)
        log = Path(tempfile.mkdtemp(prefix="suite_under_stress-")) / "pytest.log"
        log.write_text(done.stdout + done.stderr, encoding="utf-8")
        print(f"    full output: {log}")
        failures = [line for line in done.stdout.splitlines()
                    if line.startswith(("FAILED", "ERROR"))]
        for line in failures[:20]:
            print(f"    {line}")
    return done.returncode == 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 2], metavar="N",
                        help="random-order seeds, one shuffled run each (default: 1 2)")
    parser.add_argument("--bucket", choices=("module", "package", "global"), default="module",
                        help="what is shuffled (default: module)")
    parser.add_argument("--busy", type=int, default=2, metavar="N",
                        help="CPU-bound processes beside one plain run (default: 2; 0: no run)")
    args = parser.parse_args(argv)
    if args.busy < 0:
        parser.error(f"--busy {args.busy}: must be 0 or more")
    ok = True
    for seed in args.seeds:
        label = f"random order ({args.bucket}), seed {seed}"
        ok &= run_suite(["-p", "random_order", f"--random-order-bucket={args.bucket}",
                         f"--random-order-seed={seed}"], label)
    if args.busy:
        stop = multiprocessing.Event()
        spinners = [multiprocessing.Process(target=spin, args=(stop,), daemon=True)
                    for _ in range(args.busy)]
        for process in spinners:
            process.start()
        try:
            ok &= run_suite([], f"file order, {args.busy} busy processes beside it")
        finally:
            stop.set()
            for process in spinners:
                process.join(5)
    print("all runs passed" if ok else "a run failed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
