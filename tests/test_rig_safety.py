"""The emulated rig is safe whatever the host and the plant do: a watchdog of its own that no
read, write or plant step can block, the limits table on every request, the stall interlock.

Each case here is one the issue found live: a host that stops reading (the emulator blocked in
its write), a huge ``dt_us`` (the plant stepped for minutes under the lock), a drive enabled from
rest (the firmware's false stall), limits the parts disagreed on.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Iterator

import pytest
import serial

from ccpp_cosim.hw.emulator import PLANT_SLICE, PtyChannel, RigEmulator
from ccpp_cosim.hw.limits import STALL_GRACE_S, STALL_V_REF_MV
from ccpp_cosim.hw.link import Link
from ccpp_cosim.hw.plant import PlantCommand, PlantReading, StandInPlant
from ccpp_cosim.hw.protocol import (Command, FaultFlag, Frame, Hello, MsgType, Nack, NackCode,
                                    Telemetry, encode_frame)
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.hw.vectors import VECTORS_FILE

WATCHDOG_S = 0.2


class SlowPlant(StandInPlant):
    """A stand-in whose computing takes ``wall_per_plant_s`` seconds per plant second."""

    def __init__(self, wall_per_plant_s: float) -> None:
        super().__init__()
        self.wall_per_plant_s = wall_per_plant_s

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        time.sleep(dt * self.wall_per_plant_s)
        return super().advance(command, dt)


class DeadMotor(StandInPlant):
    """A motor that never turns (seized, or its Hall sensors unplugged)."""

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        return super().advance(PlantCommand(pulse_rates=command.pulse_rates,
                                            directions=command.directions), dt)


@contextlib.contextmanager
def rig(plant=None, **options) -> Iterator[RigEmulator]:
    emulator = RigEmulator(PtyChannel(), plant or StandInPlant(), **options).start()
    try:
        yield emulator
    finally:
        emulator.stop()


def wait_for(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


def hello(link: Link, watchdog_ms: int = round(WATCHDOG_S * 1000)) -> Frame:
    reply = link.request(MsgType.HELLO, Hello(1, watchdog_ms).pack(), {MsgType.IDENTITY}, 1.0)
    assert reply is not None
    return reply


def command(step: int, dt_us: int = 10_000, v_ref_mv: int = 4000) -> bytes:
    return Command(v_ref_mv, True, 1, (0, 0, 0), (0, 0, 0), step, dt_us).pack()


def running(link: Link) -> None:
    hello(link)
    assert link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0) is not None
    reply = link.request(MsgType.COMMAND, command(1), {MsgType.TELEMETRY}, 1.0)
    assert reply is not None and reply.type == MsgType.TELEMETRY


def live_fault(emulator: RigEmulator, flag: FaultFlag) -> bool:
    snap = emulator.snapshot()
    return snap.state == RigState.FAULT and snap.outputs_safe and bool(snap.faults & flag)


# ---------------------------------------------------------------- watchdog

def test_a_host_that_stops_reading_cannot_block_the_watchdog() -> None:
    with rig() as emulator, Link(emulator.device) as link:
        running(link)
        heartbeat = b"".join(encode_frame(Frame(MsgType.HEARTBEAT, seq, 0))
                             for seq in range(100, 10_100))          # ~250 kB of replies
        with contextlib.suppress(serial.SerialTimeoutException):
            link._serial.write(heartbeat)                         # and never read them
        # the host is silent from here on: within one watchdog period (plus the timer's tick
        # and the test's polling) the rig is in FAULT with its outputs safe
        assert wait_for(lambda: live_fault(emulator, FaultFlag.WATCHDOG), 3 * WATCHDOG_S)
        assert emulator.snapshot().tx_dropped > 0       # replies nobody read were dropped


def test_a_huge_dt_is_refused_at_once_and_the_rig_made_safe() -> None:
    with rig() as emulator, Link(emulator.device) as link:
        running(link)
        reply = link.request(MsgType.COMMAND, command(2, dt_us=0xFFFFFFFF), {MsgType.TELEMETRY},
                             WATCHDOG_S)
        assert reply is not None and reply.type == MsgType.NACK
        nack = Nack.unpack(reply.payload)
        assert nack.code == NackCode.BAD_VALUE and nack.faults & FaultFlag.BAD_COMMAND
        assert live_fault(emulator, FaultFlag.BAD_COMMAND)


def test_safe_takes_effect_within_a_watchdog_period_while_the_plant_computes() -> None:
    # 1 s of plant time (the longest dt_us) that takes 10 s to compute
    with rig(SlowPlant(wall_per_plant_s=10.0)) as emulator, Link(emulator.device) as link:
        running(link)   # step 1: 10 ms of plant, 0.1 s of computing
        link.send(MsgType.COMMAND, command(2, dt_us=1_000_000))
        time.sleep(PLANT_SLICE * 10.0 / 2)                 # the plant is busy with it
        reply = link.request(MsgType.SAFE, b"", {MsgType.STATUS}, WATCHDOG_S)
        assert reply is not None and reply.type == MsgType.STATUS
        snap = emulator.snapshot()
        assert snap.state == RigState.IDLE and snap.outputs_safe
        assert snap.rig_time < 0.5                       # the long step was abandoned


def test_the_watchdog_trips_while_the_plant_computes() -> None:
    with rig(SlowPlant(wall_per_plant_s=10.0)) as emulator, Link(emulator.device) as link:
        running(link)
        link.send(MsgType.COMMAND, command(2, dt_us=1_000_000))   # then silence
        assert wait_for(lambda: live_fault(emulator, FaultFlag.WATCHDOG), 3 * WATCHDOG_S)
        # the COMMAND is answered at once with the FAULT, not after the 10 s of computing
        reply = link.receive(time.perf_counter() + WATCHDOG_S)
        assert reply is not None and reply.type == MsgType.TELEMETRY
        assert Telemetry.unpack(reply.payload).state == RigState.FAULT


# ---------------------------------------------------------------- limits table

def test_the_emulator_applies_the_limit_vectors() -> None:
    cases = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))["limits"]
    with rig() as emulator, Link(emulator.device) as link:
        for case in cases:
            if case["kind"] == "hello":
                reply = link.request(MsgType.HELLO, bytes.fromhex(case["payload"]),
                                     {MsgType.IDENTITY}, 1.0)
                assert reply is not None
                assert (reply.type == MsgType.IDENTITY) == case["valid"], case["name"]
                if not case["valid"]:
                    assert Nack.unpack(reply.payload).code == NackCode.BAD_VALUE
                continue
            hello(link)
            if emulator.snapshot().state == RigState.FAULT:
                link.request(MsgType.CLEAR_FAULT, b"", {MsgType.STATUS}, 1.0)
            link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
            payload = bytes.fromhex(case["payload"])
            reply = link.request(MsgType.COMMAND, payload, {MsgType.TELEMETRY}, 1.0)
            assert reply is not None
            assert (reply.type == MsgType.TELEMETRY) == case["valid"], case["name"]
            snap = emulator.snapshot()
            if case["valid"]:
                assert snap.state == RigState.RUNNING
            else:
                assert Nack.unpack(reply.payload).code == NackCode.BAD_VALUE
                assert snap.state == RigState.FAULT and snap.outputs_safe


def test_a_hello_with_an_out_of_range_watchdog_changes_nothing() -> None:
    with rig() as emulator, Link(emulator.device) as link:
        hello(link, watchdog_ms=300)
        for ms in (0, 65535):
            reply = link.request(MsgType.HELLO, Hello(1, ms).pack(), {MsgType.IDENTITY}, 1.0)
            assert reply is not None and reply.type == MsgType.NACK
        assert emulator.watchdog_s == pytest.approx(0.3)


# ---------------------------------------------------------------- stall interlock

def run_enabled(link: Link, steps: int, dt_us: int = 10_000) -> list[Frame]:
    replies = []
    for k in range(steps):
        reply = link.request(MsgType.COMMAND, command(k + 2, dt_us), {MsgType.TELEMETRY}, 1.0)
        assert reply is not None
        replies.append(reply)
        if Telemetry.unpack(reply.payload).state == RigState.FAULT:
            break
    return replies


def test_a_drive_enabled_from_rest_does_not_fault_as_stalled() -> None:
    # the firmware's bug: after the rig sat idle, the stall timer counted from the last edge
    with rig(StandInPlant(time_constant=0.3)) as emulator, Link(emulator.device) as link:
        hello(link, watchdog_ms=2000)
        link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
        for _ in range(3):                               # 1.5 s of rig time standing still
            link.request(MsgType.HEARTBEAT, b"", {MsgType.TELEMETRY}, 1.0)
        link.request(MsgType.COMMAND, Command(0, False, 1, (0, 0, 0), (0, 0, 0), 1,
                                              1_000_000).pack(), {MsgType.TELEMETRY}, 2.0)
        replies = run_enabled(link, 200)
        states = {Telemetry.unpack(r.payload).state for r in replies}
        assert states == {RigState.RUNNING}


def test_a_motor_that_never_turns_faults_after_the_grace_time() -> None:
    with rig(DeadMotor()) as emulator, Link(emulator.device) as link:
        hello(link, watchdog_ms=2000)
        link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
        replies = run_enabled(link, 300)
        last = Telemetry.unpack(replies[-1].payload)
        assert last.state == RigState.FAULT and last.faults & FaultFlag.HALL_STALL
        # armed at the first enabled command (rig time 0), faulted in the slice past the grace
        assert STALL_GRACE_S - 1e-6 <= last.time_us * 1e-6 <= STALL_GRACE_S + PLANT_SLICE + 1e-6
        assert emulator.snapshot().outputs_safe


def test_a_reference_below_the_stall_threshold_does_not_arm_it() -> None:
    with rig(DeadMotor()) as emulator, Link(emulator.device) as link:
        hello(link, watchdog_ms=2000)
        link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
        for k in range(150):
            reply = link.request(MsgType.COMMAND, command(k + 2, v_ref_mv=STALL_V_REF_MV),
                                 {MsgType.TELEMETRY}, 1.0)
            assert Telemetry.unpack(reply.payload).state == RigState.RUNNING


# ---------------------------------------------------------------- real time

class SteppedPlant(StandInPlant):
    """A stand-in that, like a system plant, advances only in whole steps of 2 ms."""

    class subsystem:                       # noqa: N801 - the attribute path a system plant has
        class spec:                        # noqa: N801
            step = 0.002

    def __init__(self) -> None:
        super().__init__()
        self.dts: list[float] = []

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        self.dts.append(dt)
        return super().advance(command, dt)


def test_in_real_time_the_plant_follows_the_wall_clock_in_whole_plant_steps() -> None:
    plant = SteppedPlant()
    with rig(plant, lockstep=False) as emulator, Link(emulator.device) as link:
        hello(link, watchdog_ms=2000)
        link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
        first = Telemetry.unpack(link.request(MsgType.COMMAND, command(1), {MsgType.TELEMETRY},
                                              1.0).payload)
        time.sleep(0.3)
        reply = link.request(MsgType.HEARTBEAT, b"", {MsgType.TELEMETRY}, 1.0)
        last = Telemetry.unpack(reply.payload)
        steps = plant.dts[2:]                           # after the boot's warm-up step
        assert steps and all(abs(dt / 0.002 - round(dt / 0.002)) < 1e-9 for dt in steps)
        # the stand-in's step response (300 rpm/V, 0.1 s) at the rig's time since the command,
        # the plant up to one slice behind the clock
        elapsed = (last.time_us - first.time_us) * 1e-6
        low, high = (1200.0 * (1 - math.exp(-t / 0.1)) for t in (elapsed - 0.015, elapsed + 0.003))
        assert low <= last.hall_speed_rpm <= high
