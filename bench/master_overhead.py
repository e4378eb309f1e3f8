"""Master overhead: the same three-FMU chains run several ways in one process.

Three chained pythonfmu lags (10 000 steps):
1. ccpp-cosim's master (FMU mode, results to CSV every step);
2. a hand-written fmpy loop: raw ctypes calls, preallocated arrays, results kept in memory;
3. libcosimpy on the same FMUs, if it is installed.
Target for ours: <= 1.3x the hand-written loop.

Three chained native C FMUs that do almost nothing (tests/native/native_counter.c, compiled
here with gcc; 100 000 steps), where the master's own costs show:
1. ccpp-cosim's master recording its three outputs at every step (CSV), with its native
   stepper (one call per step for the three FMUs, which fills the rows too), without it
   (CCPP_COSIM_STEPPER=0: one ctypes call per set, doStep and get), the master of commit
   e3fc698 (the stepper, rows recorded from Python) and that of a22632a (before the stepper),
   each in a process of its own (bench/baseline.py), after a warm-up run;
2. the same masters (now and e3fc698) recording only the first and last rows (decimation =
   steps): what recording every step costs is the CPU ratio of 1. to 2. (target, issue 15:
   <= 1.1x), the stepper filling the rows itself now;
3. a hand-written fmpy loop on raw ctypes calls that records nothing.
Target (issue 15): ours recording every step <= 1.1x the hand-written loop.
A run's time is the run's alone (not the check of its rows after).

The master's own cost in process (issue 19): the default system (ccpp_cosim/systems/ccpp.toml)
in process with every model's step replaced by nothing, so that what is left per 2 ms step is the
exchange of inputs and outputs, events, finite checks and the stepping loop; a22632a's master
against this one, each in a process of its own (CPU time per step, best of --repeat).

The FMI share of the default system (issue 14): CPU time per simulated second through the FMUs
against in process, (FMU - in process) / FMU, for a22632a's master on FMUs with pythonfmu's binary
and with the project's runtime, and for this master on the project's runtime (the same FMU files
for both masters, built here; each run in a process of its own, after a warm-up run; CPU time of
the stepping, the initialisation left out).

Prints wall times and the ratios to the hand-written loops in wall and in CPU time (all of the
process's threads: the writer thread counts), best of --repeat interleaved runs.
Usage: python bench/master_overhead.py [--stop-time 10] [--native-steps 100000] [--repeat 3]
                                      [--system-stop-time 2]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ccpp_cosim import systems
from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.master import parse_system, run_system

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import BASE_COMMIT, base_tree, measure  # noqa: E402

#: The master before its stepper recorded rows itself (issue 15).
RECORDING_COMMIT = "e3fc698"

ROOT = Path(__file__).resolve().parents[1]
WRAPPER = ROOT / "tests" / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
NATIVE = ROOT / "tests" / "native"
TIME_CONSTANTS = (0.1, 0.05, 0.2)
STEP = 1e-3
NATIVE_GAINS = (2.0, 0.5, 3.0)


def system(fmu: Path, stop: float) -> dict:
    components = {f"lag{k + 1}": {"fmu": str(fmu), "parameters": {"T": tau}}
                  for k, tau in enumerate(TIME_CONSTANTS)}
    components["lag1"]["start"] = {"u": 1.0}
    return {"system": {"name": "chain", "step": STEP, "stop_time": stop},
            "components": components,
            "connections": [{"from": "lag1.y", "to": "lag2.u"}, {"from": "lag2.y", "to": "lag3.u"}]}


def ours(fmu: Path, stop: float, out: Path) -> tuple[float, float]:
    start = time.perf_counter()
    result = run_system(parse_system(system(fmu, stop)), out, mode="fmu")
    wall = time.perf_counter() - start
    last = result.csv.read_text().splitlines()[-1].split(",")
    return wall, float(last[-1])


def hand_written(fmu: Path, parameter: str, values: tuple[float, ...], steps: int,
                 record: bool = True) -> tuple[float, float]:
    """A chain of instances of ``fmu`` (``parameter`` set to each of ``values``; u of the first
    = 1, y of each into u of the next) on raw fmi2SetReal / fmi2DoStep / fmi2GetReal calls;
    ``record``: keep every step's outputs in a preallocated array. Each instance is unpacked on
    its own (pythonfmu FMUs want that)."""
    start = time.perf_counter()
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dirs, slaves = [], []
    for k, value in enumerate(values):
        unzip = extract(str(fmu))
        dirs.append(unzip)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{k}")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.setReal([vr[parameter]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves.append(slave)
    u_ref = (ctypes.c_uint * 1)(vr["u"])
    y_ref = (ctypes.c_uint * 1)(vr["y"])
    inputs = [(ctypes.c_double * 1)(0.0) for _ in slaves]
    inputs[0][0] = 1.0
    outputs = [(ctypes.c_double * 1)(0.0) for _ in slaves]
    calls = [(s.component, s._functions["fmi2SetReal"], s._functions["fmi2DoStep"],
              s._functions["fmi2GetReal"]) for s in slaves]
    kept = np.empty((steps if record else 1, len(slaves)))
    for k in range(steps):
        t = k * STEP
        for j, (component, set_real, do_step, get_real) in enumerate(calls):
            if j:
                inputs[j][0] = outputs[j - 1][0]
            set_real(component, u_ref, 1, inputs[j])
            do_step(component, t, STEP, 1)
            get_real(component, y_ref, 1, outputs[j])
            if record:
                kept[k, j] = outputs[j][0]
    for slave in slaves:
        slave.terminate()
        slave.freeInstance()
        slave.freeLibrary()
    for unzip in dirs:
        shutil.rmtree(unzip, ignore_errors=True)
    return time.perf_counter() - start, float(outputs[-1][0])


def libcosim(fmu: Path, stop: float) -> tuple[float, float] | None:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimSlave import CosimLocalSlave
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError:
        return None
    log_output_level(CosimLogLevel.ERROR)
    start = time.perf_counter()
    execution = CosimExecution.from_step_size(step_size=int(STEP * 1e9))
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    indices = [execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=f"lag{k}"))
               for k in range(3)]
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    for index, tau in zip(indices, TIME_CONSTANTS):
        execution.real_initial_value(slave_index=index, variable_reference=vr["T"], value=tau)
    execution.real_initial_value(slave_index=indices[0], variable_reference=vr["u"], value=1.0)
    for a, b in zip(indices, indices[1:]):
        execution.connect_real_variables(output_slave_index=a, output_variable_reference=vr["y"],
                                    input_slave_index=b, input_variable_reference=vr["u"])
    execution.simulate_until(target_time=int(round(stop * 1e9)))
    last = observer.last_real_values(slave_index=indices[2], variable_references=[vr["y"]])[0]
    return time.perf_counter() - start, float(last)


def load_default_step() -> float:
    from ccpp_cosim.master import load_system

    return load_system(Path(systems.__file__).parent / "ccpp.toml").step


def native_fmu(folder: Path) -> Path:
    """tests/native/native_counter.c compiled and packed as an FMU."""
    library = folder / "native_counter.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                    "-o", str(library), str(NATIVE / "native_counter.c"), "-lm"], check=True)
    fmu = folder / "native_counter.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.write(NATIVE / "modelDescription.xml", "modelDescription.xml")
        archive.write(library, "binaries/linux64/native_counter.so")
    return fmu


def native_system(fmu: Path, steps: int, decimation: int) -> dict:
    components = {f"n{k + 1}": {"fmu": str(fmu), "parameters": {"gain": gain}}
                  for k, gain in enumerate(NATIVE_GAINS)}
    components["n1"]["start"] = {"u": 1.0}
    return {"system": {"name": "native-chain", "step": STEP, "stop_time": steps * STEP},
            "components": components,
            "connections": [{"from": "n1.y", "to": "n2.u"}, {"from": "n2.y", "to": "n3.u"}],
            "outputs": {"signals": ["n1.y", "n2.y", "n3.y"], "decimation": decimation}}


def ours_native(fmu: Path, steps: int, decimation: int, out: Path) -> tuple[float, float, float]:
    """(wall, CPU of every thread, last value) of the run alone (the check of its rows after)."""
    start, cpu = time.perf_counter(), time.process_time()
    result = run_system(parse_system(native_system(fmu, steps, decimation)), out, mode="fmu")
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    rows = result.csv.read_text().splitlines()
    assert len(rows) == 2 + steps // decimation, len(rows)
    return wall, cpu, float(rows[-1].split(",")[-1])


def native_worker(arguments: dict) -> tuple[float, float, float]:
    """(wall, CPU, last value) of :func:`ours_native` in a process of its own, on the code its
    PYTHONPATH points at, after a warm-up run of 1000 steps (a process's first run loads and
    initialises what later runs find ready, as they do in the benchmark's own process)."""
    fmu, steps, out = Path(arguments["fmu"]), arguments["steps"], Path(arguments["out"])
    ours_native(fmu, 1000, min(arguments["decimation"], 1000), out)
    return ours_native(fmu, steps, arguments["decimation"], out)


def in_process_master_worker(arguments: dict) -> float:
    """CPU microseconds per step of the default system in process with every model's step
    replaced by nothing (the master's own cost), best of ``repeat`` rounds."""
    from ccpp_cosim.master import Simulation, load_system

    spec = load_system(Path(systems.__file__).parent / "ccpp.toml")
    steps = arguments["steps"]
    simulation = Simulation(spec.with_changes(stop_time=2 * steps * spec.step), mode="in-process")
    simulation.initialize()
    for component in simulation.components.values():
        component.model.step = lambda t, dt: None
    best = float("inf")
    for _ in range(arguments["repeat"]):
        start = time.process_time()
        for k in range(steps):
            simulation.advance(k)
        best = min(best, (time.process_time() - start) / steps * 1e6)
    simulation.close()
    return best


def system_cpu_worker(arguments: dict) -> float:
    """CPU seconds per simulated second of the default system's stepping in ``mode`` (FMUs
    from ``fmu_dir``), after a warm-up run: a run's CPU time less its initialisation's."""
    from ccpp_cosim.master import Simulation, load_system

    spec = load_system(Path(systems.__file__).parent / "ccpp.toml")
    fmu_dir = Path(arguments["fmu_dir"]) if arguments.get("fmu_dir") else None
    for stop in (0.1, arguments["stop"]):
        simulation = Simulation(spec.with_changes(stop_time=stop), mode=arguments["mode"],
                                fmu_dir=fmu_dir)
        initialize, spent = simulation.initialize, []

        def timed_initialize() -> None:
            start = time.process_time()
            initialize()
            spent.append(time.process_time() - start)

        simulation.initialize = timed_initialize  # type: ignore[method-assign]
        start = time.process_time()
        simulation.run(Path(arguments["out"]), progress=False)
        cpu = time.process_time() - start - sum(spent)
    return cpu / arguments["stop"]


WORKERS = {"native": native_worker, "in-process-master": in_process_master_worker,
           "system-cpu": system_cpu_worker}


def fmi_share(base: Path, folder: Path, stop: float, repeat: int) -> None:
    """The default system's FMI share in CPU time, a22632a's master against this one."""
    from system_speed import default_system, system_fmus

    spec = default_system(stop, 1)
    fmus = {runtime: system_fmus(spec, folder / runtime, runtime)
            for runtime in ("pythonfmu", "ccpp")}
    script = Path(__file__).resolve()
    runs = {f"{BASE_COMMIT}, in process": (base, "in-process", None),
            f"{BASE_COMMIT}, FMUs on pythonfmu's binary": (base, "fmu", fmus["pythonfmu"]),
            f"{BASE_COMMIT}, FMUs on the project's runtime": (base, "fmu", fmus["ccpp"]),
            "now, in process": (ROOT, "in-process", None),
            "now, FMUs on the project's runtime": (ROOT, "fmu", fmus["ccpp"])}
    best: dict[str, float] = {}
    for _ in range(repeat):
        for label, (tree, mode, fmu_dir) in runs.items():
            value = measure(tree, script, "system-cpu", {
                "mode": mode, "fmu_dir": str(fmu_dir) if fmu_dir else None, "stop": stop,
                "out": str(folder / "out")})
            best[label] = min(value, best.get(label, value))
    print(f"the default system (average-value motor), CPU s per simulated s (best of {repeat}), "
          "and the FMI share (FMU - in process) / FMU")
    for label, value in best.items():
        in_process = best[label.split(",")[0] + ", in process"]
        share = "" if "in process" in label else f"   FMI share {1 - in_process / value:6.1%}"
        print(f"  {label:48s} {value:7.3f}{share}")
    old = 1 - best[f"{BASE_COMMIT}, in process"] / best[f"{BASE_COMMIT}, FMUs on pythonfmu's binary"]
    new = 1 - best["now, in process"] / best["now, FMUs on the project's runtime"]
    print(f"  FMI share now / {BASE_COMMIT}'s on pythonfmu's binary: {new / old:.2f} "
          "(target <= 0.33)")


def best_of(runs: dict, repeat: int) -> dict[str, tuple[float, float, float]]:
    """(wall, CPU, last value) of each, the fastest wall and CPU of ``repeat`` interleaved runs:
    CPU time (of every thread of the process) is the steadier figure on a shared machine. A run
    in a process of its own returns its own (wall, CPU, value)."""
    best: dict[str, tuple[float, float, float]] = {}
    for _ in range(repeat):  # interleaved, best of N: the machine is shared and noisy
        for name, run in runs.items():
            cpu = time.process_time()
            measured = run()
            cpu = time.process_time() - cpu
            if measured is None:
                continue
            if len(measured) == 3:
                wall, cpu, value = measured
            else:
                wall, value = measured
            if name in best:
                wall, cpu = min(wall, best[name][0]), min(cpu, best[name][1])
            best[name] = (wall, cpu, value)
    return best


def report(title: str, best: dict[str, tuple[float, float, float]], reference: str, steps: int,
           last: str) -> None:
    print(title)
    wall_0, cpu_0, _ = best[reference]
    for name, (wall, cpu, value) in best.items():
        print(f"  {name:40s} {wall:7.3f} s  {wall / steps * 1e6:6.1f} us/step  "
              f"ratio {wall / wall_0:5.2f}x wall, {cpu / cpu_0:5.2f}x CPU  "
              f"({last} at end {value:.6f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stop-time", type=float, default=10.0)
    parser.add_argument("--native-steps", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--system-stop-time", type=float, default=2.0)
    parser.add_argument("--native-only", action="store_true",
                        help="only the chain of native C FMUs (what recording costs)")
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(WORKERS[args.worker[0]](json.loads(args.worker[1]))))
        return
    script = Path(__file__).resolve()
    with tempfile.TemporaryDirectory(prefix="ccpp_bench_") as tmp:
        base = base_tree(Path(tmp) / "base")
        if not args.native_only:
            in_process_and_lags(args, base, Path(tmp), script)
        if shutil.which("gcc") is None:
            print("native chain: gcc is not installed")
            return
        native_chain(args, base, Path(tmp), script)


def in_process_and_lags(args: argparse.Namespace, base: Path, tmp: Path, script: Path) -> None:
    """The in-process master's own cost, the FMI share, the chain of pythonfmu lags."""
    per_step = {}
    for _ in range(args.repeat):
        for label, tree in ((f"master {BASE_COMMIT}", base), ("master now", ROOT)):
            value = measure(tree, script, "in-process-master", {"steps": 20_000, "repeat": 3})
            per_step[label] = min(value, per_step.get(label, value))
    print(f"the default system in process, models' steps replaced by nothing: the master's "
          f"own cost per {load_default_step() * 1e3:g} ms step (CPU, best of {args.repeat})")
    for label, value in per_step.items():
        print(f"  {label:40s} {value:6.2f} us/step")
    old, new = per_step[f"master {BASE_COMMIT}"], per_step["master now"]
    print(f"  {'old/new':40s} {old / new:6.2f}x")
    fmi_share(base, tmp, args.system_stop_time, args.repeat)
    steps = int(round(args.stop_time / STEP))
    fmu = build_fmu(fmu_source(WRAPPER), tmp)
    best = best_of({
        "hand-written fmpy loop": lambda: hand_written(fmu, "T", TIME_CONSTANTS, steps),
        "ccpp-cosim master": lambda: ours(fmu, args.stop_time, tmp / "out"),
        "libcosimpy": lambda: libcosim(fmu, args.stop_time)}, args.repeat)
    report(f"3 chained pythonfmu lags, {steps} steps of {STEP * 1e3:g} ms "
           f"(best of {args.repeat})", best, "hand-written fmpy loop", steps, "lag3.y")
    if "libcosimpy" not in best:
        print("  libcosimpy               not installed (pip install libcosimpy)")


def native_chain(args: argparse.Namespace, base: Path, tmp: Path, script: Path) -> None:
    """The chain of native C FMUs: the master's own costs, recording's among them."""
    native = native_fmu(tmp)
    n = args.native_steps
    recording_base = base_tree(tmp / "before", RECORDING_COMMIT)

    def own_process(tree: Path, decimation: int, out: str, **environment: str):
        return lambda: measure(tree, script, "native", {
            "fmu": str(native), "steps": n, "decimation": decimation, "out": str(tmp / out)},
            environment)

    # Every master in a process of its own (bench/baseline.py), warmed up alike.
    every = "ccpp-cosim master, recording every step"
    ends = "ccpp-cosim master, first and last rows"
    every_before = f"  the same, master {RECORDING_COMMIT} (rows from Python)"
    ends_before = f"ccpp-cosim master {RECORDING_COMMIT}, first and last rows"
    best = best_of({
        "hand-written fmpy loop, nothing recorded": lambda: hand_written(
            native, "gain", NATIVE_GAINS, n, record=False),
        every: own_process(ROOT, 1, "native-every"),
        "  the same, one call at a time": own_process(ROOT, 1, "native-single",
                                                      CCPP_COSIM_STEPPER="0"),
        every_before: own_process(recording_base, 1, "native-before"),
        f"  the same, master {BASE_COMMIT}": own_process(base, 1, "native-base"),
        ends: own_process(ROOT, n, "native-ends"),
        ends_before: own_process(recording_base, n, "native-before-ends")}, args.repeat)
    report(f"3 chained native C FMUs, {n} steps (best of {args.repeat}; target: recording "
           "every step <= 1.1x)", best, "hand-written fmpy loop, nothing recorded", n, "n3.y")
    now = best[every][1] / best[ends][1]
    before = best[every_before][1] / best[ends_before][1]
    print("  recording every step over the same master recording the first and last rows "
          f"(CPU, target <= 1.10x): now {now:5.2f}x, master {RECORDING_COMMIT} {before:5.2f}x")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
