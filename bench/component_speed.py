"""Per-component cost of the default system: µs per communication step, in process and through fmpy.

The default system (ccpp_cosim/systems/ccpp.toml: controller, BLDC, linkage, propeller) runs
its own scenario — spin-up to 450 rpm, then the pitch step at 1 s under propeller load — once
with the models in process and once as FMUs through fmpy, in this one process. Every component's
doStep and its input/output exchange are timed inside the closed loop, so each model sees the
operating conditions it has there (speed creeping every step, actuators moving after the pitch
step, Hall edges, quantised pots). Printed side by side: µs per step of each component's doStep
and exchange in both modes, the FMU/in-process ratio, and the real-time factor of each mode.

The stepping is repeated ``--repeats`` times and the fastest run of each mode is reported (the
machine is shared: the slower runs measure the neighbours). A warm-up run first builds the FMUs
(cached in the temp dir) and loads the compiled-kernel caches, so no timed run pays for them.

Usage: python bench/component_speed.py [--stop-time 3] [--motor 1] [--repeats 3]
                                       [--resolve-tolerance 0]
       (--motor 0: switching BLDC model, 1: average-value; --resolve-tolerance: the propeller's
       opt-in reuse of its steady solution, 0 = exact, the system file's default)
"""

from __future__ import annotations

import argparse
import tempfile
from collections import defaultdict
from pathlib import Path

from ccpp_cosim import systems
from ccpp_cosim.master import Simulation, load_system
from ccpp_cosim.master.spec import SystemSpec, apply_values

from system_speed import _timed  # noqa: E402  (same folder: the one timing wrapper)

MODES = ("in-process", "fmu")


def default_system(stop_time: float, motor_mode: int, resolve_tolerance: float) -> SystemSpec:
    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM])
    values = {"bldc.mode": motor_mode, "system.stop_time": stop_time}
    if resolve_tolerance:
        values["propeller.resolve_tolerance"] = resolve_tolerance
    return apply_values(spec, values)


def timed_run(spec: SystemSpec, mode: str, out: Path) -> dict[str, float]:
    """One run: seconds spent in each component's doStep and exchange, the stepping's wall time
    (initialisation excluded) and the number of steps."""
    simulation = Simulation(spec, mode=mode)
    spent: dict[str, float] = defaultdict(float)
    for name, component in simulation.components.items():
        component.do_step = _timed(component.do_step, spent, f"step:{name}")
        component.write_inputs = _timed(component.write_inputs, spent, f"exchange:{name}")
        component.read_outputs = _timed(component.read_outputs, spent, f"exchange:{name}")
        component.exit_initialization = _timed(component.exit_initialization, spent, "init")
    result = simulation.run(out, progress=False)
    spent["wall"] = result.wall_time - spent.pop("init", 0.0)
    spent["simulated"] = result.end_time - spec.start_time
    spent["steps"] = round(spent["simulated"] / spec.step)
    return dict(spent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stop-time", type=float, default=3.0, help="simulated time [s]")
    parser.add_argument("--motor", type=int, default=1, choices=(0, 1),
                        help="BLDC mode: 0 switching, 1 average-value")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per mode")
    parser.add_argument("--resolve-tolerance", type=float, default=0.0,
                        help="the propeller's opt-in resolve_tolerance (0: exact, the default)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ccpp_component_speed_") as tmp:
        out = Path(tmp)
        for mode in MODES:                      # warm-up: FMU builds, numba caches
            timed_run(default_system(0.05, args.motor, args.resolve_tolerance), mode,
                      out / "warm")
        best: dict[str, dict[str, float]] = {}
        for _ in range(args.repeats):
            for mode in MODES:
                r = timed_run(default_system(args.stop_time, args.motor, args.resolve_tolerance),
                              mode, out / mode)
                if mode not in best or r["wall"] < best[mode]["wall"]:
                    best[mode] = r
    local, fmu = best["in-process"], best["fmu"]
    names = sorted(k[5:] for k in local if k.startswith("step:"))
    motor = "average-value" if args.motor == 1 else "switching"
    print(f"default system, {motor} motor, propeller resolve_tolerance "
          f"{args.resolve_tolerance:g}, {local['simulated']:g} s simulated in "
          f"{local['steps']:.0f} steps; µs per step, fastest of {args.repeats} runs per mode")
    print(f"{'component':<12}{'doStep':>12}{'':>10}{'':>8}{'exchange':>12}{'':>10}")
    print(f"{'':<12}{'in process':>12}{'fmpy':>10}{'ratio':>8}{'in process':>12}{'fmpy':>10}")
    for name in names:
        # (components the master steps natively, in one C call for several FMUs, have no
        # Python-level doStep or exchange to time: 0 here, their time is the master's loop's)
        a = local.get(f"step:{name}", 0.0) / local["steps"] * 1e6
        b = fmu.get(f"step:{name}", 0.0) / fmu["steps"] * 1e6
        ea = local.get(f"exchange:{name}", 0.0) / local["steps"] * 1e6
        eb = fmu.get(f"exchange:{name}", 0.0) / fmu["steps"] * 1e6
        ratio = f"{b / a:8.2f}" if a and b else f"{'-':>8}"
        print(f"{name:<12}{a:12.1f}{b:10.1f}{ratio}{ea:12.1f}{eb:10.1f}")
    for label, r in (("in process", local), ("fmpy", fmu)):
        steps = sum(v for k, v in r.items() if k.startswith("step:"))
        exchange = sum(v for k, v in r.items() if k.startswith("exchange:"))
        print(f"{label:<11} whole step {r['wall'] / r['steps'] * 1e6:7.1f} µs (doSteps "
              f"{steps / r['steps'] * 1e6:.1f}, exchange {exchange / r['steps'] * 1e6:.1f}, "
              f"master's loop {(r['wall'] - steps - exchange) / r['steps'] * 1e6:.1f}): "
              f"{r['simulated'] / r['wall']:.2f}x real time")
    print(f"in process / fmpy real-time factor: {fmu['wall'] / local['wall']:.2f}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
