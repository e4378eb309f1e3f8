"""Speed of the whole CCPP, before and after: the default system run several ways, side by side.

The default system is ccpp_cosim/systems/ccpp.toml (spin-up to 450 rpm, pitch step at 1 s),
``--stop-time`` (10 s) simulated, each way:

(c) in process, switching motor (BLDC mode 0);      target of issue 19: >= 25x real time
(d) in process, average-value motor (mode 1);
(a) FMUs, switching motor;                          target of issue 19: >= 20x real time
(b) FMUs, average-value motor.

for two copies of the code, each in a worker process of its own: ``before`` (the base commit,
``git archive a22632a`` unpacked into the temp dir, or ``--before DIR``) and ``after`` (the code
this script belongs to). The workers run the cases in turn, interleaved (case by case, before
then after), ``--repeat`` times, and the fastest run of each is shown: the least disturbed by
other load on a shared machine. Real-time factors are of the stepping (initialisation, FMU
loading and kernel compilation excluded); each worker warms up first (FMU builds, numba caches).
The FMUs run on the project's own FMI 2.0 runtime (ccpp_cosim/export/fmi2_runtime.c, what
``ccpp-cosim build`` makes), loaded by the master through fmpy.

Then, from one more in-process run of each code per motor and repeat, each component's doStep
(µs per step, before and after) and, beside them, the limit: the time spent inside each model's
one compiled call per step (the kernels alone, numba's dispatch included; the master, the
exchange and the models' Python around their kernels left out), per component and summed.

Usage: python bench/system_speed.py [--stop-time 10] [--repeat 5] [--before DIR]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from collections import defaultdict
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASE_COMMIT = "a22632a"
CASES = (("c", "in-process", 0, "in process, switching motor", 25.0),
         ("d", "in-process", 1, "in process, average-value motor", None),
         ("a", "fmu", 0, "FMUs, switching motor", 20.0),
         ("b", "fmu", 1, "FMUs, average-value motor", None))
MARKER = "system_speed: "   # starts the worker's answer lines
#: Each model's one compiled call per step: (component, module, function).
KERNELS = (("controller", "ccpp_cosim.controller.samples", "run_samples"),
           ("bldc", "ccpp_cosim.bldc.step", "bldc_step"),
           ("linkage", "ccpp_cosim.linkage.stepping", "linkage_step"),
           ("propeller", "ccpp_cosim.propeller.step_kernel", "propeller_step"))


def default_system(stop_time: float, motor_mode: int):
    from ccpp_cosim import systems
    from ccpp_cosim.master import load_system
    from ccpp_cosim.master.spec import apply_values

    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM])
    return apply_values(spec, {"bldc.mode": motor_mode, "system.stop_time": stop_time})


def _timed(method, bucket: dict[str, float], key: str):
    """``method`` adding its wall time [s] to ``bucket[key]`` (also bench/component_speed.py)."""
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            bucket[key] += time.perf_counter() - start
    return wrapper


def run_case(mode: str, motor: int, stop_time: float, out: Path,
             spent: dict[str, float] | None = None) -> dict[str, float]:
    """One run: simulated time [s], the stepping's wall time [s] and the steps; with ``spent``,
    each component's doStep timed into it (``step:<name>`` [s])."""
    from ccpp_cosim.master import Simulation

    spec = default_system(stop_time, motor)
    simulation = Simulation(spec, mode=mode)
    if spent is not None:
        for name, component in simulation.components.items():
            component.do_step = _timed(component.do_step, spent, f"step:{name}")
    result = simulation.run(out, progress=False)
    return {"simulated": result.end_time - spec.start_time,
            "wall": result.wall_time - result.init_time, "steps": result.steps}


def run_components(motor: int, stop_time: float, out: Path) -> dict[str, float]:
    """An in-process run with each component's doStep and each model's compiled step call
    timed: seconds per component (``step:<name>`` and ``<name>``; a model with no such call
    has no entry of the second kind)."""
    spent: dict[str, float] = defaultdict(float)
    patched = []
    for component, module_name, function in KERNELS:
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        if hasattr(module, function):
            original = getattr(module, function)
            patched.append((module, function, original))
            setattr(module, function, _timed(original, spent, component))
    try:
        result = run_case("in-process", motor, stop_time, out, spent)
    finally:
        for module, function, original in patched:
            setattr(module, function, original)
    return {**spent, **result}


def worker() -> None:
    """Answer one JSON line per request line ``case stop_time`` (a case key or parts0/parts1:
    :func:`run_components` with the switching or the average-value motor)."""
    cases = {key: (mode, motor) for key, mode, motor, *_ in CASES}
    with tempfile.TemporaryDirectory(prefix="ccpp_system_speed_") as tmp:
        count = 0
        for line in sys.stdin:
            key, stop_time = line.split()
            count += 1
            out = Path(tmp) / f"run{count}"
            if key.startswith("parts"):
                result = run_components(int(key[-1]), float(stop_time), out)
            else:
                result = run_case(*cases[key], float(stop_time), out)
            print(MARKER + json.dumps(result), flush=True)


class Worker:
    """A worker process on the code in ``root``."""

    def __init__(self, root: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(root))
        self.process = subprocess.Popen([sys.executable, str(Path(__file__).resolve()),
                                         "--worker"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True, env=env, cwd=root)

    def ask(self, key: str, stop_time: float) -> dict[str, float]:
        assert self.process.stdin and self.process.stdout
        self.process.stdin.write(f"{key} {stop_time}\n")
        self.process.stdin.flush()
        while True:                       # lines other than the answer: the models' own output
            answer = self.process.stdout.readline()
            if not answer:
                raise RuntimeError(f"the worker on {key} died (exit {self.process.wait()})")
            if answer.startswith(MARKER):
                return json.loads(answer[len(MARKER):])

    def close(self) -> None:
        assert self.process.stdin
        self.process.stdin.close()
        self.process.wait()


def unpack_base(folder: Path) -> Path:
    """The base commit's tree in ``folder`` (git archive, as scripts/scratch_copy.py)."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", BASE_COMMIT],
                             capture_output=True, check=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs per case and code, interleaved; the fastest is shown")
    parser.add_argument("--before", type=Path, default=None,
                        help=f"a copy of the code before the change (default: {BASE_COMMIT})")
    parser.add_argument("--save", type=Path, default=None,
                        help="also write the fastest runs to this JSON file")
    parser.add_argument("--load", type=Path, default=None,
                        help="report the runs saved by --save instead of running")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker()
        return
    if args.load:
        saved = json.loads(args.load.read_text())
        report({tuple(k.split("/")): v for k, v in saved["best"].items()}, saved["repeat"])
        return
    with tempfile.TemporaryDirectory(prefix="ccpp_system_speed_base_") as tmp:
        before = args.before or unpack_base(Path(tmp))
        workers = {"before": Worker(before), "after": Worker(REPO)}
        try:
            for w in workers.values():            # warm-up: FMU builds, numba caches
                for key, *_ in CASES:
                    w.ask(key, 0.05)
            keys = [key for key, *_ in CASES] + ["parts0", "parts1"]
            runs: dict[tuple[str, str], list[dict[str, float]]] = defaultdict(list)
            for _ in range(args.repeat):
                for key in keys:
                    for code, w in workers.items():
                        runs[code, key].append(w.ask(key, args.stop_time))
        finally:
            for w in workers.values():
                w.close()
    best = {k: min(v, key=lambda r: r["wall"]) for k, v in runs.items()}
    if args.save:
        args.save.write_text(json.dumps({"repeat": args.repeat,
                                         "best": {"/".join(k): v for k, v in best.items()}}))
    report(best, args.repeat)


def report(best: dict[tuple[str, str], dict[str, float]], repeat: int) -> None:
    def rtf(r: dict[str, float]) -> float:
        return r["simulated"] / r["wall"]

    def per_step(r: dict[str, float], key: str = "wall") -> float:
        return r[key] / r["steps"] * 1e6

    first = best["after", "c"]
    print(f"default system, {first['simulated']:g} s simulated in {first['steps']:.0f} steps, "
          f"fastest of {repeat}; before = {BASE_COMMIT}, after = this code; FMUs on the "
          "project's FMI runtime through fmpy")
    print(f"{'':36s}{'before':>20s}{'after':>20s}{'after/before':>14s}")
    for key, _, _, label, target in CASES:
        b, a = best["before", key], best["after", key]
        goal = f"   (target >= {target:g}x)" if target else ""
        print(f"({key}) {label:32s}{per_step(b):8.1f} us {rtf(b):6.2f}x"
              f"{per_step(a):8.1f} us {rtf(a):6.2f}x{rtf(a) / rtf(b):12.2f}x{goal}")
    for motor, label in ((0, "switching"), (1, "average-value")):
        b, a = best["before", f"parts{motor}"], best["after", f"parts{motor}"]
        print()
        print(f"in process, {label} motor, us per step: each component's doStep before and "
              "after, and its one compiled call")
        names = sorted(k[5:] for k in a if k.startswith("step:"))
        for name in names:
            kernel = f"{per_step(a, name):8.1f}" if name in a else "       -"
            print(f"  {name:12s}{per_step(b, 'step:' + name):8.1f}{per_step(a, 'step:' + name):8.1f}"
                  f"{kernel}")
        kernels = [name for name, *_ in KERNELS if name in a]
        total = sum(a[name] for name in kernels)
        missing = [name for name, *_ in KERNELS if name not in a]
        print(f"  limit: the compiled calls alone (one per component per step) "
              f"{total / a['steps'] * 1e6:.1f} us = {a['simulated'] / total:.1f}x real time"
              + (f" (no compiled step call: {', '.join(missing)})" if missing else ""))
        case = "c" if motor == 0 else "d"
        whole = per_step(best["after", case])
        print(f"  the whole in-process step after: {whole:.1f} us = "
              f"{rtf(best['after', case]):.2f}x real time, {whole / (total / a['steps'] * 1e6):.2f}x "
              "the limit")


if __name__ == "__main__":
    main()
    if "--worker" in sys.argv:
        from ccpp_cosim.master.components import exit_process

        exit_process(None, force=True)   # past pythonfmu's exit-time finaliser (see there)
