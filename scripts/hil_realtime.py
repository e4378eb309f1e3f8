"""A paced run of the default system against a rig that runs in real time, compared with the
all-simulated run: does the HIL configuration hold the speed within the README's tolerance?

The rig is ``ccpp-cosim rig-emulator --clock realtime`` (the plant follows the wall clock, as a
real rig's does; the telemetry is sampled when a command arrives) or, with ``--rig firmware``, the
rig firmware compiled for the host in real time. The same system, with the same controller
settings, is run all-simulated for the reference. Printed: the speed over the settled part of
both runs (mean, standard deviation, largest deviation from the setpoint), the link's figures
(round trips, misses, retries, errors, how far the rig's clock fell behind), the pacing report
and the load average before and after; the verdict: the HIL speed's settled mean within 1 % of
the setpoint of the all-simulated run's, and its standard deviation within 1 % of the setpoint
(no limit cycle). A rig whose plant fell more than 50 ms behind the wall clock (a host that
could not step it in real time), or more than 1 % of the steps late, is named as the cause, not
the loop.

Run: ``python scripts/hil_realtime.py [--seconds 60] [--rig emulator|firmware] [--baud B]
[--step S] [--set controller.speed_kp=0.0044 ...] [--out DIR]`` (default: the system's ``[hil]``
table; ``--out`` keeps both runs' CSV and ``run.json`` in ``DIR/sim`` and ``DIR/hil``).
The all-simulated run uses the controller settings the ``[hil]`` table gives the rig. Needs an otherwise idle machine: a host
that cannot keep real time shows up as late steps, and so does its effect on the loop.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ccpp_cosim import systems
from ccpp_cosim.cli.rig_emulator import spawn
from ccpp_cosim.hw.hil_pacer import HilPacer
from ccpp_cosim.master import Simulation, SimulationError, load_system, read_results
from ccpp_cosim.master.hil import swap_in_proxy
from ccpp_cosim.master.spec import apply_values

SETPOINT_RPM = 450.0
TOLERANCE = 0.01          # of the setpoint (README)
SETTLE_S = 2.0            # s: the spin-up is over
LAG_LIMIT = 0.05          # s: a rig clock further behind did not keep real time
LATE_LIMIT = 0.01         # of the steps: more late ones, and the host did not keep real time


def start_rig(rig: str, baud: int, seconds: float) -> tuple[subprocess.Popen, str]:
    options = ["--firmware"] if rig == "firmware" else (["--baud", str(baud)] if baud else [])
    return spawn("--clock", "realtime", *options, "--duration", str(seconds))


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def settled(rows: dict, speed: str) -> np.ndarray:
    return rows[speed][rows["time"] > SETTLE_S]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated = wall time [s]")
    parser.add_argument("--rig", choices=("emulator", "firmware"), default="emulator")
    parser.add_argument("--baud", type=int, default=None,
                        help="baud rate of the link, whose wire time the emulator models "
                             "(default: the [hil] table's; 0: the pty's own)")
    parser.add_argument("--step", type=float, default=None,
                        help="communication step with the rig [s] (default: [hil] step)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a parameter for both runs, e.g. controller.speed_kp=0.0011")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep both runs' results here (sim/, hil/; default: a temp dir)")
    args = parser.parse_args()
    values = {}
    for item in args.set:
        name, _, value = item.partition("=")
        values[name.strip()] = float(value)
    spec = load_system(systems.resolve(None)).with_changes(stop_time=args.seconds)
    spec = apply_values(spec, values, source="--set") if values else spec
    hil_settings = {k: v for k, v in spec.hil.parameters.items()
                    if "." in k and k not in values}
    simulated_spec = apply_values(spec, hil_settings, source="[hil]") if hil_settings else spec
    print(f"load average before: {load()}")
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or scratch
        simulated = read_results(Simulation(simulated_spec, mode="in-process").run(
            Path(out) / "sim", progress=False).csv)[0]
        baud = args.baud if args.baud is not None else int(spec.hil.parameters.get("baudrate", 0))
        process, device = start_rig(args.rig, baud, args.seconds + 60.0)
        try:
            hil_spec = swap_in_proxy(spec, device, **({"baudrate": baud} if baud else {}))
            if args.step:
                hil_spec = hil_spec.with_changes(step=args.step)
            if hil_spec.outputs:
                hil_spec = hil_spec.with_changes(outputs=hil_spec.outputs + ("rig.round_trip",))
            pacer = HilPacer()
            try:
                Simulation(hil_spec, mode="fmu").run(Path(out) / "hil", progress=False,
                                                     pacer=pacer)
                status = "ok"
            except SimulationError as error:      # the rows before it are on disk
                status = f"error: {error}"
            hil = read_results(Path(out) / "hil" / f"{hil_spec.name}.csv")[0]
        finally:
            process.terminate()
            process.wait(10)
    sim_speed, hil_speed = settled(simulated, "bldc.hall_speed_rpm"), settled(hil, "rig.hall_speed_rpm")
    if not hil_speed.size:
        print(f"HIL run ({status}) ended before {SETTLE_S:g} s: no settled speed to compare")
        return 1
    reference = sim_speed.mean()
    for name, speed in (("all-simulated", sim_speed), (f"HIL ({args.rig})", hil_speed)):
        print(f"{name:>16}: speed after {SETTLE_S:g} s mean {speed.mean():.2f} rpm, std "
              f"{speed.std():.2f}, largest deviation from {SETPOINT_RPM:g} rpm "
              f"{np.abs(speed - SETPOINT_RPM).max():.2f}")
    round_trip = hil.get("rig.round_trip")
    if round_trip is not None:
        print(f"round trip: mean {1e3 * round_trip[1:].mean():.2f} ms, max "
              f"{1e3 * round_trip.max():.2f} ms")
    report = pacer.report()
    print(f"pacing: {report.summary()}")
    print(f"run: {status}")
    print(f"load average after: {load()}")
    tolerance = TOLERANCE * SETPOINT_RPM
    offset = abs(hil_speed.mean() - reference)
    ok = offset <= tolerance and hil_speed.std() <= tolerance and status == "ok"
    print(f"HIL speed mean {offset:.2f} rpm from the all-simulated mean, std "
          f"{hil_speed.std():.2f} rpm: {'within' if ok else 'OUTSIDE'} {100 * TOLERANCE:g} % of "
          f"{SETPOINT_RPM:g} rpm")
    lag = max((link.rig_clock_lag_max or 0.0 for link in report.links), default=0.0)
    if lag > LAG_LIMIT:
        print(f"not a real-time test: the rig's clock fell up to {lag:.3f} s behind the host's "
              "(its plant could not be stepped in real time on this machine), not a rig fault")
    if report.pacing is not None and report.pacing.late_fraction > LATE_LIMIT:
        print(f"not a real-time test: {100 * report.pacing.late_fraction:.1f} % of the steps "
              "were late (the host could not keep the step's wall deadlines), which the loop "
              "felt as a shorter and uneven step")
    return 0 if ok else 1


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)
