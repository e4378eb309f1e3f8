"""Propeller speed before and after, side by side in one run: µs per step in process.

Three loads, each timed on the code of the base commit (a copy made with ``git archive``, run in
a subprocess with its ``PYTHONPATH``) and on this tree, alternately:

* ``closed loop``: the propeller's inputs at every 2 ms step of the default system (spin-up to
  450 rpm, the pitch step at 1 s, steady running; recorded once from this tree, in process),
  replayed into a fresh model: the step the closed loop pays;
* ``creep steady`` / ``creep dynamic``: the shaft speed creeping at a 1 ms step, the underwater
  CCPP at 18° collective with cyclic pitch (the figure this bench gave before);
* the compiled step alone (``step_kernel.propeller_step`` called with the closed loop's inputs,
  no attribute traffic): what is left when everything around the kernels is gone.

Also printed: revolution averages evaluated per step (this tree counts them; the base commit's
quasi-Newton solve is counted through the generic ``pitt_peters.steady_harmonics`` over the same
inputs, the same algorithm), and the largest difference of any output between the two codes
over each load, relative to that output's largest magnitude.

    python bench/propeller_speed.py [--base a22632a] [--repeats 5] [--stop-time 3]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASE_COMMIT = "a22632a"
INPUT_NAMES = ("omega", "shaft_angle", "v_axial", "blade_pitch_1", "blade_pitch_2",
               "blade_pitch_3", "blade_pitch_4", "collective", "cyclic1", "cyclic2")
OUTPUT_NAMES = ("thrust", "force_y", "force_z", "torque", "moment_y", "moment_z", "power",
                "thrust_mean", "force_y_mean", "force_z_mean", "torque_mean", "moment_y_mean",
                "moment_z_mean", "power_mean", "v_induced_mean", "v_induced_cos",
                "v_induced_sin")
LOOP_STEP = 2e-3
CREEP_STEP, CREEP_STEPS, OMEGA = 1e-3, 1000, 45.0
CREEP_SETTINGS = {"collective": 18.0, "cyclic1": 5.0, "cyclic2": -2.0}


# ---- the worker: runs on whichever ccpp_cosim is first on the path ---------------------------

def _replay(parameters: dict, rows: list[list[float]], step: float) -> tuple[float, list, float]:
    """(µs per step, outputs of every step, revolution evaluations per step or nan)."""
    from ccpp_cosim.propeller.model import Propeller

    model = Propeller(**parameters, **dict(zip(INPUT_NAMES, rows[0])))
    model.initialize(0.0)
    counter = _evaluation_counter(model)
    evaluations = counter()
    outputs = []
    start = time.perf_counter()
    for k, row in enumerate(rows):
        model.__dict__.update(zip(INPUT_NAMES, row))
        model.step(k * step, step)
        outputs.append([getattr(model, name) for name in OUTPUT_NAMES])
    elapsed = (time.perf_counter() - start) / len(rows) * 1e6
    return elapsed, outputs, (counter() - evaluations) / len(rows)


def _evaluation_counter(model):
    try:
        from ccpp_cosim.propeller import step_kernel
    except ImportError:                     # the base commit counts nothing
        return lambda: math.nan
    state = model._arrays[6]
    return lambda: float(state[step_kernel.S_EVALUATIONS])


def _creep_rows(steps: int) -> list[list[float]]:
    return [[OMEGA * (1.0 + 1e-4 * math.sin(0.01 * k)), OMEGA * k * CREEP_STEP, 0.0, 0.0, 0.0,
             0.0, 0.0, *CREEP_SETTINGS.values()] for k in range(steps)]


def _kernel_alone(rows: list[list[float]], step: float, repeats: int) -> float:
    """µs per call of the compiled step on the closed loop's inputs (nan: the base commit
    has none)."""
    try:
        from ccpp_cosim.propeller import step_kernel
    except ImportError:
        return math.nan
    from ccpp_cosim.propeller.model import Propeller

    best = math.inf
    for _ in range(repeats):
        model = Propeller(rotor=0, pitch_input=0, **dict(zip(INPUT_NAMES, rows[0])))
        model.initialize(0.0)
        arrays, kernel = model._arrays, step_kernel.propeller_step
        start = time.perf_counter()
        for row in rows:
            kernel(*row, step, False, 0, 0, 0.0, *arrays)
        best = min(best, (time.perf_counter() - start) / len(rows) * 1e6)
    return best


def worker(inputs_file: Path, repeats: int) -> dict:
    """Every load once per repeat (the fastest kept), outputs of the last run."""
    rows = json.loads(inputs_file.read_text())
    loads = {"closed loop": ({"rotor": 0, "pitch_input": 0}, rows, LOOP_STEP),
             "creep steady": ({"inflow_model": 0}, _creep_rows(CREEP_STEPS), CREEP_STEP),
             "creep dynamic": ({"inflow_model": 1}, _creep_rows(CREEP_STEPS), CREEP_STEP)}
    for parameters, load_rows, step in loads.values():       # warm-up: compile or load cache
        _replay(parameters, load_rows[:20], step)
    result = {}
    for name, (parameters, load_rows, step) in loads.items():
        runs = [_replay(parameters, load_rows, step) for _ in range(repeats)]
        result[name] = {"us": min(r[0] for r in runs), "outputs": runs[-1][1],
                        "evaluations": runs[-1][2]}
    result["kernel"] = _kernel_alone(rows, LOOP_STEP, repeats)
    return result


# ---- the driver ------------------------------------------------------------------------------

def record_closed_loop(stop_time: float) -> list[list[float]]:
    """The propeller's inputs at every step of the default system in process (this tree)."""
    from ccpp_cosim import systems
    from ccpp_cosim.master import Simulation, load_system

    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM]).with_changes(
        stop_time=stop_time)
    simulation = Simulation(spec, mode="in-process")
    model = simulation.components["propeller"].model
    recorded: list[list[float]] = []
    step = model.step

    def recording_step(t: float, dt: float) -> None:
        recorded.append([float(getattr(model, name)) for name in INPUT_NAMES])
        step(t, dt)

    model.step = recording_step
    with tempfile.TemporaryDirectory(prefix="propeller_speed_run_") as tmp:
        simulation.run(Path(tmp), progress=False)
    return recorded


def old_solver_evaluations(rows: list[list[float]]) -> float:
    """Revolution averages per step of the base commit's steady solve on the closed loop: its
    quasi-Newton algorithm (the generic steady_harmonics, which the base commit's compiled
    solve repeated operation for operation) counted over the same inputs, with its warm start."""
    import numpy as np

    from ccpp_cosim.propeller import loads, pitt_peters
    from ccpp_cosim.propeller.elements import revolution_loads
    from ccpp_cosim.propeller.geometry import PRESETS
    from ccpp_cosim.propeller.inflow import InflowState

    rotor = PRESETS[0]()
    count, previous, previous_eq, previous_omega = 0, None, None, None
    for row in rows:
        omega = row[0]
        azimuth = loads.blade_azimuths(4, row[1])
        settings = loads.settings_from_blade_pitch(azimuth, np.array(row[3:7]))
        eq = pitt_peters.equilibrium(rotor, omega, 0.0, settings[0], previous_eq)
        previous_eq = eq
        if settings[1] == 0.0 and settings[2] == 0.0:
            count, previous, previous_omega = count + 1, None, omega
            continue

        def averaged(x, omega=omega, settings=settings, eq=eq):
            nonlocal count
            count += 1
            return revolution_loads(rotor, omega, 0.0, *settings, InflowState(eq.v_b, *x))

        start = (None, None) if previous is None else loads.harmonic_warm_start(
            previous, previous_omega, omega)
        previous = pitt_peters.steady_harmonics(rotor, 0.0, eq, averaged, *start)
        previous_omega = omega
    return count / len(rows)


def base_copy(commit: str, folder: Path) -> Path:
    archive = subprocess.run(["git", "archive", commit], cwd=REPO, capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def run_worker(source: Path, inputs_file: Path, repeats: int, out: Path) -> dict:
    environment = {**os.environ, "PYTHONPATH": str(source)}
    subprocess.run([sys.executable, __file__, "--worker", str(inputs_file), "--repeats",
                    str(repeats), "--out", str(out)], env=environment, check=True, cwd=source)
    return json.loads(out.read_text())


def largest_difference(old: list, new: list) -> float:
    worst = 0.0
    for column in range(len(OUTPUT_NAMES)):
        scale = max(abs(row[column]) for row in old) or 1.0
        worst = max(worst, max(abs(a[column] - b[column]) for a, b in zip(old, new)) / scale)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", default=BASE_COMMIT)
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs of each load; the fastest is kept (shared machine)")
    parser.add_argument("--rounds", type=int, default=2,
                        help="base and this tree alternately, this many times each")
    parser.add_argument("--stop-time", type=float, default=3.0,
                        help="simulated seconds of the recorded closed loop")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        args.out.write_text(json.dumps(worker(args.worker, args.repeats)))
        return
    with tempfile.TemporaryDirectory(prefix="propeller_speed_") as tmp:
        tmp_path = Path(tmp)
        rows = record_closed_loop(args.stop_time)
        inputs_file = tmp_path / "closed_loop.json"
        inputs_file.write_text(json.dumps(rows))
        (tmp_path / "base").mkdir()
        base = base_copy(args.base, (tmp_path / "base").resolve())
        results: dict[str, list[dict]] = {"base": [], "this tree": []}
        for _ in range(args.rounds):
            for label, source in (("base", base), ("this tree", REPO)):
                results[label].append(run_worker(source, inputs_file, args.repeats,
                                                 tmp_path / f"{label}.json"))
        kernel = min(r.pop("kernel") for r in results["this tree"])
        for r in results["base"]:
            r.pop("kernel")
        old_evaluations = old_solver_evaluations(rows)
    before = {name: min(r[name]["us"] for r in results["base"]) for name in results["base"][0]}
    after = {name: min(r[name]["us"] for r in results["this tree"])
             for name in results["this tree"][0]}
    print(f"µs per propeller step in process, fastest of {args.rounds} x {args.repeats} runs, "
          f"base {args.base} against this tree alternately; closed loop: {len(rows)} steps of "
          f"{LOOP_STEP * 1e3:g} ms of the default system")
    print(f"{'load':<16}{'before':>9}{'after':>9}{'ratio':>8}{'evals before':>14}"
          f"{'evals after':>13}{'max rel diff':>14}")
    for name in before:
        old, new = results["base"][-1][name], results["this tree"][-1][name]
        evaluations_before = old_evaluations if name == "closed loop" else math.nan
        print(f"{name:<16}{before[name]:9.1f}{after[name]:9.1f}{before[name] / after[name]:8.2f}"
              f"{evaluations_before:14.2f}{new['evaluations']:13.2f}"
              f"{largest_difference(old['outputs'], new['outputs']):14.1e}")
    print(f"{'compiled step alone, closed loop':<34}{kernel:9.1f} µs (this tree, measured "
          "in the same runs)")
    print("evals: revolution averages per step (after: each with its derivatives in the steady "
          "solve); before: counted through the same quasi-Newton algorithm")


if __name__ == "__main__":
    main()
