"""Master overhead: the same three-FMU chains run several ways in one process.

Three chained pythonfmu lags (10 000 steps):
1. ccpp-cosim's master (FMU mode, results to CSV every step);
2. a hand-written fmpy loop: raw ctypes calls, preallocated arrays, results kept in memory;
3. libcosimpy on the same FMUs, if it is installed.
Target for ours: <= 1.3x the hand-written loop.

Three chained native C FMUs that do almost nothing (tests/native/native_counter.c, compiled
here with gcc; 100 000 steps), where the master's own costs show:
1. ccpp-cosim's master recording its three outputs at every step (CSV, and Parquet with pyarrow);
2. the same master recording only the first and last rows (decimation = steps), for reference;
3. a hand-written fmpy loop on raw ctypes calls that records nothing.
Target: ours recording every step <= 1.1x the hand-written loop.

Prints wall times and the ratios to the hand-written loops in wall and in CPU time (all of the
process's threads: the writer thread counts), best of --repeat interleaved runs.
Usage: python bench/master_overhead.py [--stop-time 10] [--native-steps 100000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.master import parse_system, run_system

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


def ours_native(fmu: Path, steps: int, decimation: int, out: Path) -> tuple[float, float]:
    start = time.perf_counter()
    result = run_system(parse_system(native_system(fmu, steps, decimation)), out, mode="fmu")
    wall = time.perf_counter() - start
    rows = result.csv.read_text().splitlines()
    assert len(rows) == 2 + steps // decimation, len(rows)
    return wall, float(rows[-1].split(",")[-1])


def best_of(runs: dict, repeat: int) -> dict[str, tuple[float, float, float]]:
    """(wall, CPU, last value) of each, the fastest wall and CPU of ``repeat`` interleaved runs:
    CPU time (of every thread of the process) is the steadier figure on a shared machine."""
    best: dict[str, tuple[float, float, float]] = {}
    for _ in range(repeat):  # interleaved, best of N: the machine is shared and noisy
        for name, run in runs.items():
            cpu = time.process_time()
            measured = run()
            cpu = time.process_time() - cpu
            if measured is None:
                continue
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
    args = parser.parse_args()
    steps = int(round(args.stop_time / STEP))
    with tempfile.TemporaryDirectory(prefix="ccpp_bench_") as tmp:
        fmu = build_fmu(fmu_source(WRAPPER), Path(tmp))
        best = best_of({
            "hand-written fmpy loop": lambda: hand_written(fmu, "T", TIME_CONSTANTS, steps),
            "ccpp-cosim master": lambda: ours(fmu, args.stop_time, Path(tmp) / "out"),
            "libcosimpy": lambda: libcosim(fmu, args.stop_time)}, args.repeat)
        report(f"3 chained pythonfmu lags, {steps} steps of {STEP * 1e3:g} ms "
               f"(best of {args.repeat})", best, "hand-written fmpy loop", steps, "lag3.y")
        if "libcosimpy" not in best:
            print("  libcosimpy               not installed (pip install libcosimpy)")
        if shutil.which("gcc") is None:
            print("native chain: gcc is not installed")
            return
        native = native_fmu(Path(tmp))
        n = args.native_steps
        best = best_of({
            "hand-written fmpy loop, nothing recorded": lambda: hand_written(
                native, "gain", NATIVE_GAINS, n, record=False),
            "ccpp-cosim master, recording every step": lambda: ours_native(
                native, n, 1, Path(tmp) / "native-every"),
            "ccpp-cosim master, first and last rows": lambda: ours_native(
                native, n, n, Path(tmp) / "native-ends")}, args.repeat)
        report(f"3 chained native C FMUs, {n} steps (best of {args.repeat}; target: recording "
               "every step <= 1.1x)", best, "hand-written fmpy loop, nothing recorded", n, "n3.y")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
