"""Master overhead: the same three-FMU chain run three ways in one process.

1. ccpp-cosim's master (FMU mode, results to CSV every step);
2. a hand-written fmpy loop: raw ctypes calls, preallocated arrays, results kept in memory;
3. libcosimpy on the same FMUs, if it is installed.

Prints wall times and the ratios to the hand-written loop (target for ours: <= 1.3x).
Usage: python bench/master_overhead.py [--stop-time 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.master import parse_system, run_system

ROOT = Path(__file__).resolve().parents[1]
WRAPPER = ROOT / "tests" / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
TIME_CONSTANTS = (0.1, 0.05, 0.2)
STEP = 1e-3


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


def hand_written(fmu: Path, stop: float) -> tuple[float, float]:
    start = time.perf_counter()
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dirs, slaves = [], []
    for k, tau in enumerate(TIME_CONSTANTS):
        unzip = extract(str(fmu))
        dirs.append(unzip)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"lag{k}")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.setReal([vr["T"]], [tau])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves.append(slave)
    u_ref = (ctypes.c_uint * 1)(vr["u"])
    y_ref = (ctypes.c_uint * 1)(vr["y"])
    values = [(ctypes.c_double * 1)(0.0) for _ in slaves]
    values[0][0] = 1.0
    outputs = [(ctypes.c_double * 1)(0.0) for _ in slaves]
    calls = [(s.component, s._functions["fmi2SetReal"], s._functions["fmi2DoStep"],
              s._functions["fmi2GetReal"]) for s in slaves]
    n = int(round(stop / STEP))
    record = np.empty((n, 3))
    for k in range(n):
        t = k * STEP
        for j, (component, set_real, do_step, get_real) in enumerate(calls):
            if j:
                values[j][0] = outputs[j - 1][0]
            set_real(component, u_ref, 1, values[j])
            do_step(component, t, STEP, 1)
            get_real(component, y_ref, 1, outputs[j])
            record[k, j] = outputs[j][0]
    for slave in slaves:
        slave.terminate()
        slave.freeInstance()
        slave.freeLibrary()
    for unzip in dirs:
        shutil.rmtree(unzip, ignore_errors=True)
    return time.perf_counter() - start, float(record[-1, 2])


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stop-time", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ccpp_bench_") as tmp:
        fmu = build_fmu(fmu_source(WRAPPER), Path(tmp))
        best: dict[str, tuple[float, float]] = {}
        for _ in range(args.repeat):  # interleaved, best of N: the machine is shared and noisy
            for name, run in (("hand-written fmpy loop", lambda: hand_written(fmu, args.stop_time)),
                              ("ccpp-cosim master", lambda: ours(fmu, args.stop_time, Path(tmp) / "out")),
                              ("libcosimpy", lambda: libcosim(fmu, args.stop_time))):
                measured = run()
                if measured is not None and (name not in best or measured[0] < best[name][0]):
                    best[name] = measured
    steps = int(round(args.stop_time / STEP))
    reference = best["hand-written fmpy loop"][0]
    print(f"3 chained pythonfmu lags, {steps} steps of {STEP * 1e3:g} ms (best of {args.repeat})")
    for name, (wall, last) in best.items():
        print(f"  {name:24s} {wall:7.3f} s  {wall / steps * 1e6:6.1f} us/step  "
              f"ratio {wall / reference:5.2f}x  (lag3.y at end {last:.6f})")
    if "libcosimpy" not in best:
        print("  libcosimpy               not installed (pip install libcosimpy)")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
