"""``ccpp-cosim rig-emulator``: serve the rig protocol on a pty or a local TCP port.

The plant is the plant of a system file (default: the default system's motor, linkage and
propeller, as its ``[hil]`` table names them), stepped by the master in process.
The pty's device path (or the ``socket://`` URL) is printed on the first line of stdout; pass
it to ``ccpp-cosim run --hil PORT`` or to the proxy's ``port`` parameter.

``--firmware`` serves the rig firmware itself (``firmware/ccpp_rig``, compiled for the host
against the Arduino stub in ``firmware/host``) on a pty, its pins driven by the same plant.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import subprocess
import sys
import time

from ccpp_cosim.hw.emulator import FaultPlan, PtyChannel, RigEmulator, TcpChannel

NAME = "rig-emulator"
PLANT_LAG_NOTE = 0.05    # s: a plant this far behind the wall clock is not keeping real time
HELP = "serve the rig protocol on a pty or a 127.0.0.1 TCP port, driven by the plant models"

_FAULT_HELP = {
    "bit_flip_every": "flip one bit in every Nth frame sent",
    "drop_every": "drop every Nth frame sent",
    "duplicate_every": "send every Nth frame twice",
    "delay_every": "hold every Nth frame for --delay-s seconds",
    "delay_s": "delay of a held frame [s]",
    "garbage_every": "prefix every Nth frame with random bytes",
    "garbage_bytes": "length of a garbage burst [bytes]",
    "stall_after": "freeze the rig after its Nth frame (a firmware hang)",
    "stall_s": "length of the stall [s]",
    "vanish_after": "close the port after the Nth frame",
    "seed": "random seed of flipped bits and garbage",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal")
    where.add_argument("--tcp", type=int, metavar="PORT",
                       help="serve on 127.0.0.1:PORT (0 picks a free port)")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: each command advances the plant by its dt (default); "
                             "realtime: the plant follows the wall clock, as a rig")
    parser.add_argument("--system", default=None,
                        help="system file or built-in name whose [hil] components are the plant "
                             "(default: the default system)")
    parser.add_argument("--stand-in", action="store_true",
                        help="serve a closed-form stand-in plant (a speed lag, integrating pots) "
                             "that takes next to no time: for link tests and benchmarks")
    parser.add_argument("--plant-mode", type=int, choices=(0, 1, 2), default=None,
                        help="override the motor model: 0 switching, 1 average, 2 first-order "
                             "(default: as the system file says)")
    parser.add_argument("--sample-at-arrival", action="store_true",
                        help="lockstep, but each TELEMETRY is the sensors when the COMMAND arrives "
                             "(a real rig's one-step delay, deterministically)")
    parser.add_argument("--firmware", action="store_true",
                        help="serve the rig firmware compiled for the host (needs gcc and g++; "
                             "pty only, no --baud, no fault injection)")
    parser.add_argument("--baud", type=int, default=0,
                        help="emulate the UART wire time at this baud rate (0: off)")
    parser.add_argument("--watchdog", type=float, default=0.5,
                        help="host silence that makes the rig safe [s] (HELLO may change it)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: until Ctrl-C)")
    faults = parser.add_argument_group("fault injection (on the frames the rig sends)")
    for field in dataclasses.fields(FaultPlan):
        flag = "--" + field.name.replace("_", "-")
        faults.add_argument(flag, type=type(field.default), default=field.default,
                            help=_FAULT_HELP.get(field.name, field.name))


def fault_plan(args: argparse.Namespace) -> FaultPlan:
    return FaultPlan(**{f.name: getattr(args, f.name) for f in dataclasses.fields(FaultPlan)})


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim.hw.plant import StandInPlant, project_plant
    try:
        plant = StandInPlant() if args.stand_in else project_plant(args.plant_mode, args.system)
    except ValueError as error:
        print(f"rig-emulator: {error}", file=sys.stderr)
        return 2
    if args.firmware:
        return _serve_firmware(args, plant)
    try:
        channel = PtyChannel() if args.pty else TcpChannel(args.tcp)
    except OSError as error:
        print(f"rig-emulator: cannot open the port: {error}", file=sys.stderr)
        return 2
    emulator = RigEmulator(channel, plant, lockstep=args.clock == "lockstep",
                           faults=fault_plan(args), baudrate=args.baud or None,
                           watchdog_s=args.watchdog, sample_at_arrival=args.sample_at_arrival)
    print(channel.device, flush=True)
    what = "stand-in plant" if args.stand_in else f"plant of {args.system or 'the default system'}"
    print(f"rig emulator ({args.clock}, {what}) serving on "
          f"{channel.device}; Ctrl-C stops", file=sys.stderr, flush=True)
    try:
        emulator.serve(duration=args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        channel.close()
    snap = emulator.snapshot()
    counters = ", ".join(f"{k.replace('_', ' ')} {v}"
                         for k, v in vars(emulator.rig_counters()).items())
    print(f"rig emulator stopped: state {snap.state.name}, outputs "
          f"{'safe' if snap.outputs_safe else 'LIVE'}, injected {dict(emulator.injected)}; "
          f"counters: {counters}" + (_lag_text(emulator.max_lag) if args.clock == "realtime"
                                     else ""), file=sys.stderr)
    return 0


def _lag_text(lag: float) -> str:
    """The plant's worst lag behind the wall clock, for the stop line [s]."""
    return (f"; plant behind the wall clock by up to {1e3 * lag:.1f} ms"
            + (" (the host could not step it in real time)" if lag > PLANT_LAG_NOTE else ""))


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _serve_firmware(args: argparse.Namespace, plant) -> int:
    from ccpp_cosim.hw.firmware_host import FirmwareBuildError, FirmwareRig

    if args.tcp is not None or args.baud or fault_plan(args) != FaultPlan():
        print("rig-emulator: --firmware serves a pty only, without --baud or fault injection",
              file=sys.stderr)
        return 2
    try:
        rig = FirmwareRig(plant, lockstep=args.clock == "lockstep").start()
    except (FirmwareBuildError, OSError) as error:
        print(f"rig-emulator: {error}", file=sys.stderr)
        return 2
    print(rig.device, flush=True)
    print(f"rig firmware (host build, {args.clock}) serving on {rig.device}; Ctrl-C stops",
          file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, _interrupt)   # a terminated server still stops its firmware
    try:
        end = None if args.duration is None else time.monotonic() + args.duration
        while (end is None or time.monotonic() < end) and rig.error is None:
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        rig.stop()
    print(f"rig firmware stopped after {rig.plant_time:.3f} s of plant time"
          + (_lag_text(rig.max_lag) if args.clock == "realtime" else "")
          + (f": {rig.error}" if rig.error else ""), file=sys.stderr)
    return 1 if rig.error else 0


def spawn(*options: str) -> tuple[subprocess.Popen, str]:
    """``ccpp-cosim rig-emulator --pty OPTIONS`` in a process of its own (for benchmarks and
    scripts): the process and the pty it serves. RuntimeError if it did not start."""
    process = subprocess.Popen([sys.executable, "-m", "ccpp_cosim.cli", NAME, "--pty", *options],
                               text=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    device = process.stdout.readline().strip()
    if not device.startswith("/dev/"):
        process.kill()
        process.wait()
        raise RuntimeError(f"{NAME} {' '.join(options)} did not start")
    return process, device
