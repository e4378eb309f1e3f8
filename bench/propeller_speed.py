"""Propeller FMU speed: µs per doStep through fmpy (raw fmi2 calls) and in process, one run.

Each step sets the shaft speed and angle (the speed creeps, so the inflow is re-solved every
step, as in a co-simulation with the motor), steps, and reads the 14 load outputs. Both inflow
models, the underwater CCPP with collective and cyclic pitch.

    python bench/propeller_speed.py [--steps N]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.propeller.model import LOAD_NAMES, Propeller

WRAPPER = Path(__file__).resolve().parents[1] / "fmus" / "propeller" / "ccpp_propeller_fmu.py"
DT = 1e-3
OMEGA = 45.0
SETTINGS = {"collective": 18.0, "cyclic1": 5.0, "cyclic2": -2.0}
OUTPUTS = [*LOAD_NAMES, *(f"{n}_mean" for n in LOAD_NAMES)]


def speed(k: int) -> float:
    return OMEGA * (1.0 + 1e-4 * math.sin(0.01 * k))


def in_process(inflow_model: int, steps: int) -> float:
    model = Propeller(omega=OMEGA, inflow_model=inflow_model, **SETTINGS)
    model.initialize(0.0)
    start = time.perf_counter()
    for k in range(steps):
        model.omega = speed(k)
        model.shaft_angle = OMEGA * k * DT
        model.step(k * DT, DT)
        [getattr(model, name) for name in OUTPUTS]
    return (time.perf_counter() - start) / steps * 1e6


def through_fmpy(fmu: Path, unzipped: Path, inflow_model: int, steps: int) -> float:
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=str(unzipped),
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName=f"propeller{inflow_model}")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setInteger([refs["inflow_model"]], [inflow_model])
    slave.setReal([refs[n] for n in ("omega", *SETTINGS)], [OMEGA, *SETTINGS.values()])
    slave.exitInitializationMode()
    in_refs = (fmi2ValueReference * 2)(refs["omega"], refs["shaft_angle"])
    in_values = (fmi2Real * 2)()
    out_refs = (fmi2ValueReference * len(OUTPUTS))(*(refs[n] for n in OUTPUTS))
    out_values = (fmi2Real * len(OUTPUTS))()
    component = slave.component
    set_real, do_step, get_real = slave.fmi2SetReal, slave.fmi2DoStep, slave.fmi2GetReal
    start = time.perf_counter()
    for k in range(steps):
        in_values[0] = speed(k)
        in_values[1] = OMEGA * k * DT
        set_real(component, in_refs, 2, in_values)
        do_step(component, k * DT, DT, fmi2True)
        get_real(component, out_refs, len(OUTPUTS), out_values)
    elapsed = (time.perf_counter() - start) / steps * 1e6
    slave.terminate()
    slave.freeInstance()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs of --steps each; the fastest is reported (the machine is "
                             "shared, the slower runs measure the neighbours)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="propeller_bench_") as tmp:
        fmu = build_fmu(fmu_source(WRAPPER), Path(tmp))
        unzipped = Path(extract(str(fmu), Path(tmp) / "unzipped"))
        for inflow_model in (0, 1):       # warm-up: numba compiles or loads its cache
            in_process(inflow_model, 20)
            through_fmpy(fmu, unzipped, inflow_model, 20)
        print(f"µs per doStep (set 2 inputs, step, get {len(OUTPUTS)} outputs), best of "
              f"{args.repeats} x {args.steps} steps of {DT * 1e3:g} ms, underwater CCPP, "
              "inflow re-solved every step")
        print(f"{'inflow model':<22}{'in process':>12}{'fmpy raw':>12}{'ratio':>8}")
        for inflow_model, label in ((0, "steady"), (1, "dynamic Pitt-Peters")):
            local = min(in_process(inflow_model, args.steps) for _ in range(args.repeats))
            fmi = min(through_fmpy(fmu, unzipped, inflow_model, args.steps)
                      for _ in range(args.repeats))
            print(f"{label:<22}{local:12.1f}{fmi:12.1f}{fmi / local:8.2f}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
