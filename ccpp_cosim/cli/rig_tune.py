"""``ccpp-cosim rig-tune PORT``: tune the speed loop's gains through the rig link (a relay
experiment with the rig in the loop, Ziegler–Nichols; :mod:`ccpp_cosim.hw.autotune`).

The experiment runs at the system's ``[hil]`` step and baud rate (``--step``, ``--baud``
override them), paced to the wall clock unless the rig says it runs in lockstep (the emulator's
default). It prints the relay's figures, the gains, the link's figures, and the ``--set``
options that run the system with them. The rig is left safe. Exit 0, or 1 with a one-line
message (also when more than 1 % of the paced exchanges were late: the relay then measured the
host's delay, not the link's).
"""

from __future__ import annotations

import argparse
import sys

NAME = "rig-tune"
HELP = "tune the speed PID through the rig link (relay auto-tune, Ziegler-Nichols)"
LATE_LIMIT = 0.01    # of the exchanges: more late than this and the experiment is not the link's


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("port", help="device path or pyserial URL of the rig")
    parser.add_argument("--system", default=None,
                        help="system file or built-in name whose [hil] table gives the step and "
                             "baud rate (default: the default system)")
    parser.add_argument("--setpoint", type=float, default=450.0, help="speed to tune at [rpm]")
    parser.add_argument("--relay", type=float, default=0.05,
                        help="relay amplitude: v_ref swings by +-this about its bias [V]")
    parser.add_argument("--hysteresis", type=float, default=2.0,
                        help="relay hysteresis against the Hall speed's noise [rpm]")
    parser.add_argument("--seconds", type=float, default=4.0, help="length of the experiment [s]")
    parser.add_argument("--kind", choices=("P", "PI", "PID"), default="PI",
                        help="Ziegler-Nichols rule (default PI: the speed loop's form)")
    parser.add_argument("--step", type=float, default=None, help="exchange step [s]")
    parser.add_argument("--baud", type=int, default=None, help="serial baud rate")
    parser.add_argument("--timeout", type=float, default=None, help="reply timeout [s]")


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim import systems
    from ccpp_cosim.hw.autotune import tune_speed
    from ccpp_cosim.hw.pacing import WallClockPacer
    from ccpp_cosim.hw.protocol import Capability
    from ccpp_cosim.hw.proxy import HardwareProxy
    from ccpp_cosim.master import load_system
    from ccpp_cosim.master.errors import MasterError
    from ccpp_cosim.master.hil import swap_in_proxy
    from ccpp_cosim.model import ModelError

    try:
        spec = swap_in_proxy(load_system(systems.resolve(args.system)), args.port)
        step = args.step or spec.step
        settings = dict(spec.component("rig").parameters)
        if args.baud:
            settings["baudrate"] = args.baud
        if args.timeout:
            settings["timeout"] = args.timeout
        proxy = HardwareProxy(**settings)
        proxy.initialize(0.0)
    except (MasterError, ModelError, ValueError) as error:
        print(f"rig-tune: {error}", file=sys.stderr)
        return 1
    try:
        lockstep = bool(proxy.identity.capabilities & Capability.LOCKSTEP)
        pacer = None if lockstep else WallClockPacer()
        if pacer is not None:
            pacer.start()
        tuning = tune_speed(proxy, setpoint_rpm=args.setpoint, dt=step, relay_v=args.relay,
                            duration=args.seconds, hysteresis_rpm=args.hysteresis,
                            kind=args.kind, wait=pacer.wait if pacer is not None else None)
    except ModelError as error:
        print(f"rig-tune: {error}", file=sys.stderr)
        return 1
    finally:
        proxy.terminate()
    print(tuning.summary())
    print(proxy.monitor.snapshot().summary())
    sets = " ".join(f"--set {name}={value:.6g}" for name, value in tuning.settings().items())
    if pacer is not None:
        report = pacer.report()
        print(f"pacing: {report.summary()}")
        if report.late_fraction > LATE_LIMIT:
            print(f"rig-tune: {100 * report.late_fraction:.1f} % of the exchanges were late: the "
                  "host did not keep real time, so the relay saw more delay than the link has; "
                  "not tuned (re-run on an idle machine)", file=sys.stderr)
            return 1
    print(f"run with them: ccpp-cosim run --hil {args.port} {sets}")
    return 0
