"""HIL link benchmark: sustained command/telemetry exchange rate and deadline misses over a pty.

The rig emulator runs in its own process (``ccpp-cosim rig-emulator --pty --stand-in``: a
closed-form plant that takes microseconds, standing in for the firmware's response time; the
link is what is measured) and the hardware proxy steps against it, paced to the wall clock by
:class:`ccpp_cosim.hw.pacing.WallClockPacer`.

A pty ignores the baud rate, so the emulator (``--baud``) models the UART of both directions:
a reply leaves only after the command's wire time (bytes × 10 bit / baud, 8N1: 36 bytes with
its delimiter), the emulator's processing time and the reply's own wire time (26 bytes). The pty
and scheduling latency come on top, so the figures are conservative. Not modelled: the
byte-by-byte arrival inside a frame (frames are decoded whole) and USB-serial adapter latency
(1 ms per transfer on FTDI chips unless the latency timer is lowered; add it for a real rig).

The same cases run against the rig firmware itself (``rig-emulator --firmware``: the sketch
compiled for the host, real time, its pins driven by the stand-in plant). It cannot model the
UART's wire time (a pty has none), so it is compared with the emulator at the pty's own speed
(baud "pty") in the same run.

``--simavr`` adds the firmware's board build (ATmega2560, arduino-mk) on simavr, its UART on a
pty: each COMMAND's reply time in simulated time (from the request's first byte entering the
UART to the reply's delimiter leaving the firmware), which host load does not change, at 115200
baud and 1 Mbaud, with the wire time and what is left for the firmware's work.

Run: ``python bench/hil_link.py [--seconds S] [--simavr]``. Targets: 100 Hz at 115200 baud and 500 Hz at
1 Mbaud with < 1 % deadline misses on an idle machine. A miss is a step the pacer released more
than its tolerance (0.5 ms) after the deadline, wherever the lateness arose.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import time

from ccpp_cosim.cli.rig_emulator import spawn
from ccpp_cosim.hw.link import wire_time
from ccpp_cosim.hw.pacing import WallClockPacer
from ccpp_cosim.hw.protocol import Command, Frame, MsgType, Telemetry, encode_frame
from ccpp_cosim.hw.proxy import HardwareProxy
from ccpp_cosim.model import ModelError



def exchange_bytes() -> int:
    """Bytes on the wire for one COMMAND and its TELEMETRY, delimiters included."""
    command = Command.from_si(4.0, True, 1, (200.0, 0.0, 0.0), (1, 0, 0), 1, 0.01)
    telemetry = Telemetry.from_si(2, 0, 0.01, 100.0, (1.0, 1.0, 1.0))
    return (len(encode_frame(Frame(MsgType.COMMAND, 1, 1, command.pack())))
            + len(encode_frame(Frame(MsgType.TELEMETRY, 1, 1, telemetry.pack()))))


def start_rig(rig: str, baud: int, seconds: float) -> tuple[subprocess.Popen, str]:
    """The emulator (wire time at ``baud``; 0: the pty's own) or the host-built firmware."""
    options = (["--firmware", "--clock", "realtime"] if rig == "firmware"
               else ["--baud", str(baud)])
    return spawn(*options, "--stand-in", "--duration", str(seconds))


def run_case(rig: str, baud: int, rate: float | None, seconds: float) -> dict[str, float]:
    """Paced at ``rate`` [Hz] (None: as fast as the link goes) for ``seconds`` of wall time."""
    process, device = start_rig(rig, baud, seconds + 15.0)
    try:
        proxy = HardwareProxy(port=device, baudrate=baud or 115200, emulate_wire_time=False,
                              timeout=0.05, retries=0, max_link_errors=1000)
        proxy.initialize(0.0)
        proxy.set_values({"v_ref": 4.0, "enable": True, "pulse_rate_1": 200.0,
                          "direction_1": 1})
        dt = 1.0 / rate if rate else 0.002
        steps = round(seconds * rate) if rate else 1000
        pacer = WallClockPacer() if rate else None
        if pacer:
            pacer.start()
        started = time.perf_counter()
        ended = ""
        try:
            for k in range(steps):
                proxy.step(k * dt, dt)
                if pacer:
                    pacer.wait((k + 1) * dt)
        except ModelError as error:      # the rig faulted or the link was lost: say so
            ended, steps = f"ended at step {k + 1}: {error}", k + 1
        elapsed = time.perf_counter() - started
        link = proxy.monitor.snapshot()
        proxy.terminate()
    finally:
        process.terminate()
        process.wait(10)
    report = pacer.report() if pacer else None
    return {"rig": rig, "baud": baud, "target": rate or 0.0, "steps": steps,
            "rate": steps / elapsed,
            "misses": report.late_steps if report else 0, "failed": link.missed_steps,
            "miss_pct": 100 * report.late_fraction if report else 0.0,
            "worst_late_ms": 1e3 * report.worst_lateness if report else 0.0,
            "rt_mean_ms": 1e3 * link.round_trip_mean, "rt_p99_ms": 1e3 * link.round_trip_p99,
            "rt_p999_ms": 1e3 * link.round_trip_p999, "rt_max_ms": 1e3 * link.round_trip_max,
            "wire_ms": 1e3 * wire_time(exchange_bytes(), baud) if baud else 0.0,
            "ended": ended}


def simavr_cases(steps: int = 200) -> None:
    """The board's COMMAND -> TELEMETRY time in simulated µs at both baud rates."""
    import statistics
    import tempfile
    from pathlib import Path

    from ccpp_cosim.hw.link import Link
    from ccpp_cosim.hw.simavr_rig import SimavrRig, build_firmware, build_harness, hello

    request = len(encode_frame(Frame(MsgType.COMMAND, 1, 1, bytes(27))))
    reply = len(encode_frame(Frame(MsgType.TELEMETRY, 1, 1, bytes(17))))
    print(f"{'board (simavr)':>16} {'baud':>8} {'replies':>7} {'median us':>9} {'max us':>8} "
          f"{'wire us':>8} {'work us':>8}")
    with tempfile.TemporaryDirectory() as out:
        harness = build_harness(Path(out))
        for baud in (115200, 1_000_000):
            elf = build_firmware(Path(out) / str(baud), baud)
            with SimavrRig(harness, elf) as rig, Link(rig.device, baud) as link:
                hello(link, 5000)
                link.request(MsgType.ARM, b"", {MsgType.STATUS}, 5.0)
                rig.take_replies(2)
                for k in range(1, steps + 1):
                    command = Command.from_si(2.0, True, 1, (100.0, 0.0, 0.0), (1, 0, 0), k,
                                              0.002)
                    link.request(MsgType.COMMAND, command.pack(), {MsgType.TELEMETRY}, 5.0)
                times = rig.take_replies(steps)
                link.request(MsgType.SAFE, b"", {MsgType.STATUS}, 5.0)
            wire = 1e6 * wire_time(request + reply - 1, baud)
            median = statistics.median(times)
            print(f"{'ATmega2560':>16} {baud:>8} {len(times):>7} {median:>9.1f} "
                  f"{max(times):>8.1f} {wire:>8.1f} {median - wire:>8.1f}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="wall time per paced case")
    parser.add_argument("--simavr", action="store_true",
                        help="also time the board build on simavr (simulated time)")
    args = parser.parse_args()
    cases = [("emulator", 115200, 100.0), ("emulator", 1_000_000, 500.0),
             ("emulator", 115200, None), ("emulator", 1_000_000, None),
             ("emulator", 115200, 500.0),
             ("emulator", 0, 100.0), ("firmware", 0, 100.0),
             ("emulator", 0, 500.0), ("firmware", 0, 500.0),
             ("emulator", 0, None), ("firmware", 0, None)]
    print(f"load average at the start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'rig':>8} {'baud':>8} {'target Hz':>9} {'steps':>6} {'rate Hz':>8} {'misses':>7} "
          f"{'miss %':>7} {'worst late ms':>13} {'RTT mean ms':>11} {'p99':>7} {'p99.9':>7} "
          f"{'RTT max ms':>10} {'wire ms':>8} {'failed':>6}")
    for rig, baud, rate in cases:
        r = run_case(rig, baud, rate, args.seconds)
        target = f"{r['target']:.0f}" if rate else "max"
        print(f"{r['rig']:>8} {r['baud'] or 'pty':>8} {target:>9} {r['steps']:>6} "
              f"{r['rate']:>8.1f} {r['misses']:>7} {r['miss_pct']:>7.2f} "
              f"{r['worst_late_ms']:>13.3f} {r['rt_mean_ms']:>11.3f} {r['rt_p99_ms']:>7.3f} "
              f"{r['rt_p999_ms']:>7.3f} {r['rt_max_ms']:>10.3f} "
              f"{r['wire_ms']:>8.3f} {r['failed']:>6}" + (f"  {r['ended']}" if r["ended"] else ""),
              flush=True)
    print(f"wire ms: UART time of one command + telemetry exchange ({exchange_bytes()} bytes, "
          "8N1); "
          "115200 baud cannot carry 500 Hz (last line, shown for contrast); RTT percentiles "
          "in 10 µs bins up to 10 ms; load average at the end: "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if args.simavr:
        simavr_cases()
    return 0


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
