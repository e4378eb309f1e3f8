"""Real-time factor of the BLDC FMU through fmpy, beside the same model in process.

Builds the FMU into a temporary folder, then runs each case at a 1 ms communication step: one
setReal (v_ref, T_load), one fmi2DoStep and one getReal of the outputs a master would read, per
step, through fmpy's raw FMI functions with preallocated ctypes arrays. Cases: the switching mode
at a 10 µs internal step and at its default (40 µs), the average-value and the first-order modes.
Prints simulated seconds per wall second. Targets: switching mode at a 10 µs internal step ≥ 10×,
average-value mode ≥ 30×.

    python bench/bldc_speed.py [--seconds 2] [--repeat 5]
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ccpp_cosim.bldc import BldcMotor
from ccpp_cosim.build import FMU_SOURCES, build_fmu, fmu_source

STEP = 1e-3
OUTPUTS = ("T_e", "omega_m", "hall_speed_rpm", "theta_m", "i_a", "i_b", "i_c", "P_elec")
CASES = (("switching, 10 us", {"mode": 0, "dt_internal": 10e-6}),
         ("switching, default 40 us", {"mode": 0}),
         ("average-value", {"mode": 1}),
         ("first-order (thesis)", {"mode": 2}))


def fmu_rtf(fmu: Path, parameters: dict, seconds: float) -> float:
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = extract(str(fmu))
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName="bldc")
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in parameters.items():
            if isinstance(value, int):
                slave.setInteger([refs[name]], [value])
            else:
                slave.setReal([refs[name]], [value])
        slave.setReal([refs["v_ref"]], [7.0])
        slave.exitInitializationMode()
        in_refs = (ctypes.c_uint * 2)(refs["v_ref"], refs["T_load"])
        in_values = (ctypes.c_double * 2)(7.0, 1.0)
        out_refs = (ctypes.c_uint * len(OUTPUTS))(*(refs[n] for n in OUTPUTS))
        out_values = (ctypes.c_double * len(OUTPUTS))()
        component = slave.component
        set_real, get_real, do_step = slave.fmi2SetReal, slave.fmi2GetReal, slave.fmi2DoStep
        steps = int(round(seconds / STEP))
        t = 0.0
        start = time.perf_counter()
        for _ in range(steps):
            set_real(component, in_refs, 2, in_values)
            do_step(component, t, STEP, 1)
            get_real(component, out_refs, len(OUTPUTS), out_values)
            t += STEP
        wall = time.perf_counter() - start
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    return seconds / wall


def in_process_rtf(parameters: dict, seconds: float) -> float:
    motor = BldcMotor(**parameters, v_ref=7.0, T_load=1.0)
    motor.initialize(0.0)
    motor.step(0.0, STEP)  # load the compiled kernel outside the timing
    steps = int(round(seconds / STEP))
    t = STEP
    start = time.perf_counter()
    for _ in range(steps):
        motor.v_ref = 7.0
        motor.T_load = 1.0
        motor.step(t, STEP)
        _ = [getattr(motor, name) for name in OUTPUTS]
        t += STEP
    return seconds / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs per case; the best is shown (least disturbed by other load)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ccpp_bench_bldc_") as tmp:
        fmu = build_fmu(fmu_source(FMU_SOURCES / "bldc" / "ccpp_bldc_fmu.py"), Path(tmp))
        fmu_rtf(fmu, CASES[0][1], 0.01)  # warm-up: the FMU's first load pulls kernels from cache
        print(f"BLDC real-time factor, {STEP * 1e3:g} ms communication step, "
              f"{args.seconds:g} s simulated per run, best of {args.repeat}")
        print(f"{'case':<26}{'FMU via fmpy':>14}{'in process':>12}{'target (FMU)':>14}")
        targets = {"switching, 10 us": 10.0, "average-value": 30.0}
        for label, parameters in CASES:
            through_fmu = max(fmu_rtf(fmu, parameters, args.seconds) for _ in range(args.repeat))
            direct = max(in_process_rtf(parameters, args.seconds) for _ in range(args.repeat))
            target = targets.get(label)
            mark = "" if target is None else (f">= {target:g}x " +
                                              ("ok" if through_fmu >= target else "MISSED"))
            print(f"{label:<26}{through_fmu:>13.1f}x{direct:>11.1f}x  {mark}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
