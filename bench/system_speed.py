"""Speed of the whole CCPP: the default system run several ways in one process.

The default system is ccpp_cosim/systems/ccpp.toml:

(a) FMUs through fmpy, switching motor (BLDC mode 0);
(b) FMUs through fmpy, average-value motor (BLDC mode 1);
(c) the same models in process, switching motor;
(d) in process, average-value motor (for reference).

Each run simulates ``--stop-time`` (10 s) of the default system (spin-up to 450 rpm, pitch step at
1 s). Printed: wall time, real-time factor (simulated / wall), and where the wall time goes —
the components' doStep, the master's exchange of inputs and outputs (FMI set/get or attribute
access) and the rest of the master (stepping loop, events, finite checks, CSV). Targets of
issue 7: (a) >= 5x, (b) >= 20x, (c) >= 2x (a). A warm-up run first builds the FMUs (cached in
the temp dir) and fills the compiled-kernel caches, so no run pays for them.

Beside them, the floor: four trivial pythonfmu FMUs (first-order lags, one input and one output
each, tests/fmus/lag) chained through the same master at the same step, i.e. the FMI exchange
that four FMUs cost before any physics. Then what the targets imply, from the measured walls
(per simulated second): (b) needs at most 1/20 s; (c) >= 2x (a) needs the FMU overhead of (a)
over (c) to be at least the whole wall of (c).

Issue 14: the FMI share of the wall time, (FMU wall - in-process wall) / FMU wall, for the
switching (a vs c) and average-value (b vs d) motor, with the FMUs on the project's FMI runtime
and, built from the same sources in this run, on pythonfmu's binary ((a0), (b0)); target: at
most a third of pythonfmu's share.

Usage: python bench/system_speed.py [--stop-time 10] [--repeat 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from ccpp_cosim import systems
from ccpp_cosim.master import Simulation, load_system, parse_system
from ccpp_cosim.master.spec import SystemSpec, apply_values

RUNS = (("a", "fmu", 0, "FMUs (fmpy), switching motor"),
        ("b", "fmu", 1, "FMUs (fmpy), average-value motor"),
        ("c", "in-process", 0, "in process, switching motor"),
        ("d", "in-process", 1, "in process, average-value motor"),
        ("a0", "fmu", 0, "(a) on pythonfmu's binary"),
        ("b0", "fmu", 1, "(b) on pythonfmu's binary"))
OLD_RUNTIME = ("a0", "b0")  # built with runtime="pythonfmu" into their own folder


LAG_FMU = Path(__file__).resolve().parents[1] / "tests" / "fmus" / "lag" / "ccpp_test_lag_fmu.py"


def lag_chain(stop_time: float, step: float, n: int = 4) -> SystemSpec:
    """``n`` pythonfmu lag FMUs in a chain: the FMI floor of an ``n``-FMU system."""
    components = {f"lag{k + 1}": {"fmu": str(LAG_FMU), "parameters": {"T": 0.05}}
                  for k in range(n)}
    components["lag1"]["start"] = {"u": 1.0}
    return parse_system({
        "system": {"name": "floor", "step": step, "stop_time": stop_time},
        "components": components,
        "connections": [{"from": f"lag{k}.y", "to": f"lag{k + 1}.u"} for k in range(1, n)]})


def default_system(stop_time: float, motor_mode: int) -> SystemSpec:
    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM])
    return apply_values(spec, {"bldc.mode": motor_mode, "system.stop_time": stop_time})


def _timed(method, bucket: dict[str, float], key: str):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            bucket[key] += time.perf_counter() - start
    return wrapper


def system_fmus(spec: SystemSpec, folder: Path, runtime: str) -> Path:
    """The system's FMUs built on ``runtime`` into ``folder``, once for the whole run (the
    master's own cache rebuilds them when any source file changes under it)."""
    from ccpp_cosim.build import build_fmu, discover

    sources = discover()
    for component in spec.components:
        if component.fmu in sources:
            build_fmu(sources[component.fmu], folder, runtime=runtime)
    return folder


def timed_run(spec: SystemSpec, mode: str, out: Path,
              fmu_dir: Path | None = None) -> dict[str, float]:
    """Run once; wall time of the stepping, and the time inside the components, by kind."""
    simulation = Simulation(spec, mode=mode, fmu_dir=fmu_dir)
    spent: dict[str, float] = defaultdict(float)
    for name, component in simulation.components.items():
        component.do_step = _timed(component.do_step, spent, f"step:{name}")
        component.write_inputs = _timed(component.write_inputs, spent, "exchange")
        component.read_outputs = _timed(component.read_outputs, spent, "exchange")
        component.exit_initialization = _timed(component.exit_initialization, spent, "init")
    result = simulation.run(out, progress=False)
    spent["wall"] = result.wall_time - spent.pop("init", 0.0)
    spent["simulated"] = result.end_time - spec.start_time
    return dict(spent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stop-time", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs per case, interleaved; the fastest is shown (the least "
                             "disturbed by other load on a shared machine)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ccpp_system_speed_") as tmp:
        out = Path(tmp)
        fmus = {runtime: system_fmus(default_system(0.05, 0), out / runtime, runtime)
                for runtime in ("ccpp", "pythonfmu")}
        folders = {key: fmus["pythonfmu" if key in OLD_RUNTIME else "ccpp"] for key, *_ in RUNS}
        for key, mode, motor, _ in RUNS:  # warm-up: FMU builds, numba caches
            if mode == "fmu":
                timed_run(default_system(0.05, motor), mode, out / "warm", folders[key])
        timed_run(lag_chain(0.05, 1e-3), "fmu", out / "warm")
        runs: dict[str, list[dict[str, float]]] = defaultdict(list)
        for _ in range(args.repeat):
            for key, mode, motor, _ in RUNS:
                runs[key].append(timed_run(default_system(args.stop_time, motor), mode, out / key,
                                           folders[key]))
        results = {key: min(runs[key], key=lambda r: r["wall"]) for key in runs}
        for key, mode, motor, label in RUNS:
            r = results[key]
            steps = sum(v for k, v in r.items() if k.startswith("step:"))
            master = r["wall"] - steps - r["exchange"]
            per_component = ", ".join(f"{k[5:]} {v / r['wall']:.0%}" for k, v in sorted(r.items())
                                      if k.startswith("step:"))
            print(f"({key}) {label:34s} wall {r['wall']:7.2f} s for {r['simulated']:g} s: "
                  f"{r['simulated'] / r['wall']:6.2f}x real time")
            print(f"    doStep {steps / r['wall']:.0%} ({per_component}); exchange "
                  f"{r['exchange'] / r['wall']:.0%}; master's own loop {master / r['wall']:.0%}; "
                  f"master total (exchange + loop) {(master + r['exchange']) / r['wall']:.0%}")
        step = default_system(1.0, 0).step
        floor = min((timed_run(lag_chain(args.stop_time, step), "fmu", out / "floor")
                     for _ in range(args.repeat)), key=lambda r: r["wall"])
    rtf = {k: r["simulated"] / r["wall"] for k, r in results.items()}
    print()
    print(f"(a) FMU, switching:        {rtf['a']:6.2f}x real time   (target >= 5x)")
    print(f"(b) FMU, average-value:    {rtf['b']:6.2f}x real time   (target >= 20x)")
    print(f"(c) in process, switching: {rtf['c']:6.2f}x real time = {rtf['c'] / rtf['a']:.2f} x (a)"
          f"   (target >= 2x (a))")
    print(f"(d) in process, average:   {rtf['d']:6.2f}x real time = "
          f"{rtf['d'] / rtf['b']:.2f} x (b)")
    per_step = 1e6 * step / floor["simulated"]   # [us of wall per simulated second] -> per step
    wall = {k: r["wall"] / r["simulated"] for k, r in results.items()}  # [s per simulated s]
    print()
    for fmu, old, in_process, motor in (("a", "a0", "c", "switching"),
                                        ("b", "b0", "d", "average-value")):
        share = {key: (wall[key] - wall[in_process]) / wall[key] for key in (fmu, old)}
        print(f"FMI share of the wall time, {motor} motor: {share[fmu]:.1%} on the project's "
              f"runtime, {share[old]:.1%} on pythonfmu's binary = "
              f"{share[fmu] / share[old]:.2f} of it (target <= 0.33)")
    print()
    print(f"floor: four trivial pythonfmu FMUs through this master, {step * 1e3:g} ms step: "
          f"{floor['wall'] * per_step:.1f} us per step = {floor['simulated'] / floor['wall']:.1f}x "
          f"real time")
    print(f"(b) >= 20x allows {step / 20 * 1e6:.0f} us per step for everything; the floor takes "
          f"{floor['wall'] / floor['simulated'] * 20:.0%} of it, the models and their exchange "
          f"take {wall['b'] * 20:.0%} now")
    print(f"(c) >= 2x (a) needs FMU overhead (a) - (c) >= (c): {wall['a'] - wall['c']:.3f} s "
          f"against {wall['c']:.3f} s per simulated second, of which the switching motor's "
          f"doStep alone is {results['c']['step:bldc'] / results['c']['simulated']:.3f} s")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
