"""The FMI floor: what one exchange with a Python FMU costs, pythonfmu's binary against the
project's runtime (ccpp_cosim/export/fmi2_runtime.c), measured side by side in one run.

A trivial FMU (one input, one output, ``y = u``, a step that does nothing else) is built twice
from the same sources, once per runtime. Three ways to drive it:

1. a C loop (tests/c_host/fmi2_script.c, no Python in the host): set + doStep + get per step;
2. fmpy from Python: FMU2Slave's raw ctypes calls, set + doStep + get per step;
3. four of them chained through ccpp-cosim's master (FMU mode), per master step: the master of
   commit a22632a (before its native stepper, one ctypes call per set, doStep and get) and this
   checkout's, with its native stepper (one call per step for all four) and without
   (CCPP_COSIM_STEPPER=0); each in a process of its own (bench/baseline.py).

Targets of issue 14: the C loop <= 3 us per FMU per step with the project's runtime, and the
four-FMU floor through the master at most a third of a22632a's on pythonfmu's binary (41 us).
Prints microseconds per step (best of --repeat interleaved runs) and the ratios old/new: the C
loop by the C host's clock, the others in CPU time (the steadier figure on a shared machine).

Usage: python bench/fmi_floor.py [--steps 100000] [--master-steps 20000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import re
import sys
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.export import RUNTIMES, interop
from ccpp_cosim.master import Simulation, parse_system

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import BASE_COMMIT, base_tree, measure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HOST = ROOT / "tests" / "c_host" / "fmi2_script.c"
STEP = 1e-3

TRIVIAL_WRAPPER = '''\
"""Benchmark FMU: y = u, nothing else."""
from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.model import Model, real


class Echo(Model):
    """y = u [1] at every step: the least a model can do."""

    variables = (real("u", "input", 0.0, "1", "input"), real("y", "output", 0.0, "1", "u"))

    def initialize(self, start_time: float) -> None:
        self.y = self.u

    def step(self, t: float, dt: float) -> None:
        self.y = self.u


class CcppBenchEcho(ModelSlave):
    model_class = Echo
'''


def build(folder: Path) -> dict[str, Path]:
    """The trivial FMU once per runtime."""
    script = folder / "src" / "ccpp_bench_echo_fmu.py"
    script.parent.mkdir(parents=True)
    script.write_text(TRIVIAL_WRAPPER, encoding="utf-8")
    source = fmu_source(script)
    return {runtime: build_fmu(source, folder / runtime, runtime) for runtime in RUNTIMES}


def c_loop(host: Path, fmu: Path, steps: int) -> float:
    """Microseconds per set + doStep + get from the C host."""
    unpacked = fmu.with_suffix("")
    if not unpacked.is_dir():
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(unpacked)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    script = (f"lib 0 {unpacked} {md.coSimulation.modelIdentifier} {md.guid}\n"
              f"bench 0 {steps // 10} {STEP} {vr['u']} {vr['y']}\n"  # warm-up
              f"bench 0 {steps} {STEP} {vr['u']} {vr['y']}\n")
    done = subprocess.run([str(host)], input=script, capture_output=True, text=True,
                          timeout=600, env=interop.clean_environment(), check=True)
    found = re.findall(r"bench -> ok ([0-9.]+) us/step", done.stdout)
    if len(found) != 2:
        raise RuntimeError(f"C host: {done.stdout[-500:]}")
    return float(found[-1])


def fmpy_loop(fmu: Path, steps: int) -> float:
    """CPU microseconds per set + doStep + get on fmpy's raw ctypes functions."""
    from fmpy import extract

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    f = slave._functions
    set_real, do_step, get_real = f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"]
    component = slave.component
    u_ref, y_ref = (ctypes.c_uint * 1)(vr["u"]), (ctypes.c_uint * 1)(vr["y"])
    u, y = (ctypes.c_double * 1)(0.0), (ctypes.c_double * 1)(0.0)
    start = time.process_time()
    for k in range(steps):
        u[0] = k % 7
        set_real(component, u_ref, 1, u)
        do_step(component, k * STEP, STEP, 1)
        get_real(component, y_ref, 1, y)
    elapsed = time.process_time() - start
    slave.terminate()
    slave.freeInstance()
    return 1e6 * elapsed / steps


def master_floor(fmu: Path, steps: int, out: Path) -> float:
    """CPU microseconds per master step of four chained trivial FMUs: the difference between a
    run of 2 ``steps`` and one of ``steps`` after a short warm-up run (first imports and
    loads), so that loading and initialising cancel out (CPU time, the writer thread's
    included: the steadier figure on a shared machine)."""
    components = {f"echo{k + 1}": {"fmu": str(fmu)} for k in range(4)}
    components["echo1"]["start"] = {"u": 1.0}
    cpu = []
    for n in (steps // 10, steps, 2 * steps):
        spec = parse_system({
            "system": {"name": "floor", "step": STEP, "stop_time": n * STEP},
            "components": components,
            "connections": [{"from": f"echo{k}.y", "to": f"echo{k + 1}.u"} for k in range(1, 4)]})
        start = time.process_time()
        Simulation(spec, mode="fmu").run(out, progress=False)
        cpu.append(time.process_time() - start)
    return 1e6 * (cpu[2] - cpu[1]) / steps


def master_worker(arguments: dict) -> float:
    """:func:`master_floor` in a process of its own, on the code its PYTHONPATH points at."""
    return master_floor(Path(arguments["fmu"]), arguments["steps"], Path(arguments["out"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--master-steps", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(master_worker(json.loads(args.worker[1]))))
        return
    with tempfile.TemporaryDirectory(prefix="ccpp_fmi_floor_") as tmp:
        folder = Path(tmp)
        fmus = build(folder)
        host = interop.compile_c_host(HOST, folder / "fmi2_script")
        base = base_tree(folder / "base")
        script = Path(__file__).resolve()

        def through_master(tree: Path, environment: dict[str, str]):
            return lambda fmu: measure(tree, script, "master", {
                "fmu": str(fmu), "steps": args.master_steps, "out": str(folder / "out")},
                environment)

        ways = {"C loop, 1 FMU": lambda fmu: c_loop(host, fmu, args.steps),
                "fmpy loop, 1 FMU": lambda fmu: fmpy_loop(fmu, args.steps),
                f"master {BASE_COMMIT}, 4 FMUs": through_master(base, {}),
                "master now, one call at a time": through_master(ROOT,
                                                                 {"CCPP_COSIM_STEPPER": "0"}),
                "master now, native stepper": through_master(ROOT, {})}
        best: dict[tuple[str, str], float] = {}
        for _ in range(args.repeat):  # interleaved, best of N: the machine is shared
            for way, run in ways.items():
                for runtime, fmu in fmus.items():
                    value = run(fmu)
                    best[(way, runtime)] = min(value, best.get((way, runtime), value))
    print(f"{'us per step':32s} {'pythonfmu binary':>17s} {'ccpp runtime':>13s} {'old/new':>8s}")
    for way in ways:
        old, new = best[(way, "pythonfmu")], best[(way, "ccpp")]
        print(f"{way:32s} {old:17.2f} {new:13.2f} {old / new:8.2f}x")
    floor_then = best[(f"master {BASE_COMMIT}, 4 FMUs", "pythonfmu")]
    floor_now = best[("master now, native stepper", "ccpp")]
    print(f"targets: C loop <= 3 us per FMU per step (now {best[('C loop, 1 FMU', 'ccpp')]:.2f});"
          f" master floor <= 1/3 of {BASE_COMMIT}'s on pythonfmu's binary "
          f"(now {floor_now:.2f} / {floor_then:.2f} = {floor_now / floor_then:.2f})")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)  # pythonfmu's binary is loaded here (see exit_process)
