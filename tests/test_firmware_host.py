"""The real firmware in the loop: ``firmware/ccpp_rig`` compiled for the host against the Arduino
stub, serving a pty, its pins driven by a plant in lockstep. Checked against the stand-in's closed
form through the firmware's own sensing (Hall edge timing, 10-bit ADC), against the interlocks
the issue found broken, and against the emulator by a seeded fuzz of valid and invalid frames.
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import shutil
import time
from collections.abc import Iterator

import pytest
import serial

from ccpp_cosim.hw.emulator import PtyChannel, RigEmulator
from ccpp_cosim.hw.limits import (DT_US, PULSE_RATE_MPPS, STALL_GRACE_S, V_REF_MV, WATCHDOG_MS)
from ccpp_cosim.hw.link import FrameDecoder, Link, LinkCounters
from ccpp_cosim.hw.plant import PlantCommand, PlantReading, StandInPlant
from ccpp_cosim.hw.protocol import (Capability, Command, FaultFlag, Frame, Hello, Identity,
                                    MsgType, Nack, NackCode, Status, Telemetry, encode_frame)
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.hw.vectors import VECTORS_FILE

if shutil.which("g++") is None or shutil.which("gcc") is None:
    pytest.skip("g++", allow_module_level=True)

from ccpp_cosim.hw.firmware_host import FirmwareRig, build  # noqa: E402

GAIN, TAU, POT_PER_PULSE, POT_0 = 300.0, 0.1, 1e-3, 1.0
ADC_MV = 10_000 / 1023          # one count of the firmware's 10-bit ADC behind the 2:1 divider
DT_US_STEP = 10_000


@pytest.fixture(scope="module")
def binary(tmp_path_factory):
    return build(tmp_path_factory.mktemp("firmware"))


@contextlib.contextmanager
def firmware(binary, plant=None) -> Iterator[FirmwareRig]:
    rig = FirmwareRig(plant or StandInPlant(GAIN, TAU, POT_PER_PULSE, POT_0), binary=binary)
    with rig:
        yield rig
    assert rig.error is None


class DeadMotor(StandInPlant):
    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        return super().advance(PlantCommand(pulse_rates=command.pulse_rates,
                                            directions=command.directions), dt)


def start(link: Link, watchdog_ms: int = 2000) -> Identity:
    reply = link.request(MsgType.HELLO, Hello(1, watchdog_ms).pack(), {MsgType.IDENTITY}, 1.0)
    assert reply is not None and reply.type == MsgType.IDENTITY
    assert link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0).type == MsgType.STATUS
    return Identity.unpack(reply.payload)


def command(link: Link, step: int, v_ref_mv: int = 4000, rate_mpps: int = 200_000,
            enable: bool = True, dt_us: int = DT_US_STEP) -> Telemetry:
    payload = Command(v_ref_mv, enable, 1, (rate_mpps, 0, 0), (1, 0, 0), step, dt_us).pack()
    reply = link.request(MsgType.COMMAND, payload, {MsgType.TELEMETRY}, 1.0)
    assert reply is not None and reply.type == MsgType.TELEMETRY, reply
    return Telemetry.unpack(reply.payload)


def test_the_firmware_senses_the_stand_in_plant_through_its_pins(binary) -> None:
    with firmware(binary) as rig, Link(rig.device) as link:
        identity = start(link)
        assert identity.firmware == "fw-1.2-host" and identity.capabilities & Capability.LOCKSTEP
        for k in range(40):
            telemetry = command(link, k + 1)
        t = 40 * DT_US_STEP * 1e-6
        # the firmware times the Hall edges of the last slice: the speed up to one slice earlier,
        # between the closed form at t - slice and t (the stand-in is monotonic here)
        low, high = (GAIN * 4.0 * (1 - math.exp(-s / TAU)) for s in (t - 0.0101, t))
        assert low - 1.0 <= telemetry.hall_speed_rpm <= high + 1.0
        # 200 pulse/s from the 20 kHz timer, integrated by the stand-in, read by the ADC
        pot = 1000 * (POT_0 + POT_PER_PULSE * 200.0 * t)
        assert abs(telemetry.v_pot_mv[0] - pot) <= ADC_MV
        assert abs(telemetry.v_pot_mv[1] - 1000 * POT_0) <= ADC_MV
        assert rig.plant_time == pytest.approx(t)


@pytest.mark.parametrize("rate", [2000.0, 9000.0])
def test_the_step_timer_gives_the_commanded_pulse_rate(binary, rate: float) -> None:
    # the phase accumulator once skipped the tick that ends a pulse: 2000 pulse/s came out
    # as 2000 / (1 + 2000 / 20 000) = 1818
    with firmware(binary) as rig, Link(rig.device) as link:
        start(link)
        for k in range(50):
            telemetry = command(link, k + 1, v_ref_mv=0, rate_mpps=round(rate * 1000),
                                enable=False)
        pulses = rate * 50 * DT_US_STEP * 1e-6
        pot = 1000 * (POT_0 + POT_PER_PULSE * pulses)
        assert abs(telemetry.v_pot_mv[0] - pot) <= ADC_MV + 1000 * POT_PER_PULSE


def test_a_drive_enabled_after_idle_does_not_fault_as_stalled(binary) -> None:
    # issue #16: after 1 s idle, the first enabled COMMAND above 500 mV was answered RUNNING and
    # the next HEARTBEAT reported FAULT, HALL_STALL
    with firmware(binary, StandInPlant(GAIN, 0.3, POT_PER_PULSE, POT_0)) as rig, \
            Link(rig.device) as link:
        start(link)
        time.sleep(1.2)
        link.request(MsgType.HEARTBEAT, b"", {MsgType.TELEMETRY}, 1.0)
        states = [command(link, k + 1).state for k in range(20)]
        reply = link.request(MsgType.HEARTBEAT, b"", {MsgType.TELEMETRY}, 1.0)
        heartbeat = Telemetry.unpack(reply.payload)
        assert set(states) == {RigState.RUNNING}
        assert heartbeat.state == RigState.RUNNING and heartbeat.faults == 0


def test_a_motor_that_never_turns_faults_after_the_grace_time(binary) -> None:
    with firmware(binary, DeadMotor()) as rig, Link(rig.device) as link:
        start(link)
        for k in range(200):
            telemetry = command(link, k + 1)
            if telemetry.state == RigState.FAULT:
                break
        assert telemetry.faults & FaultFlag.HALL_STALL
        assert STALL_GRACE_S <= rig.plant_time <= STALL_GRACE_S + 0.05


def test_the_firmware_applies_the_limit_vectors(binary) -> None:
    cases = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))["limits"]
    with firmware(binary) as rig, Link(rig.device) as link:
        for case in cases:
            payload = bytes.fromhex(case["payload"])
            if case["kind"] == "hello":
                reply = link.request(MsgType.HELLO, payload, {MsgType.IDENTITY}, 1.0)
                assert (reply.type == MsgType.IDENTITY) == case["valid"], case["name"]
                continue
            link.request(MsgType.HELLO, Hello(1, 2000).pack(), {MsgType.IDENTITY}, 1.0)
            link.request(MsgType.CLEAR_FAULT, b"", {MsgType.STATUS}, 1.0)
            link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0)
            reply = link.request(MsgType.COMMAND, payload, {MsgType.TELEMETRY}, 3.0)
            assert (reply.type == MsgType.TELEMETRY) == case["valid"], case["name"]
            if not case["valid"]:
                assert Nack.unpack(reply.payload).code == NackCode.BAD_VALUE


def test_in_real_time_the_firmware_clock_and_plant_follow_the_wall_clock(binary) -> None:
    from test_rig_safety import SteppedPlant          # advances in whole 2 ms steps only

    plant = SteppedPlant()
    plant.gain_rpm_per_v, plant.time_constant = GAIN, TAU
    plant.pot_v_per_pulse, plant.pot_start_v = POT_PER_PULSE, POT_0
    with FirmwareRig(plant, lockstep=False, binary=binary) as rig, Link(rig.device) as link:
        identity = start(link)
        assert identity.capabilities == 0                  # a real rig: no lockstep
        first = command(link, 1, dt_us=1000)                 # lockstep would count 1 ms each
        wall = time.perf_counter()
        for k in range(30):
            time.sleep(0.01)
            last = command(link, k + 2, dt_us=1000)
        wall = time.perf_counter() - wall
        rig_dt = (last.time_us - first.time_us) * 1e-6
        assert wall > 0.3 and rig_dt == pytest.approx(wall, abs=0.1)   # the wall's, not 31 ms
        # 200 pulse/s over that time, as the stand-in integrates them (the plant follows the
        # clock in 1 ms exchanges, so it may trail by one)
        travel = last.v_pot_mv[0] - first.v_pot_mv[0]
        assert travel == pytest.approx(1000 * POT_PER_PULSE * 200 * rig_dt,
                                       abs=2 * ADC_MV + 1000 * POT_PER_PULSE * 200 * 0.002)
        assert last.state == RigState.RUNNING
    steps = plant.dts[1:]                                   # after the warm-up step
    assert steps and all(abs(dt / 0.002 - round(dt / 0.002)) < 1e-9 for dt in steps)


def test_in_real_time_the_firmware_reads_a_steady_motor_at_its_speed(binary) -> None:
    # The paced run of the default system against this build swung 450 +- 42 rpm (down to 200):
    # the stub fired the Hall edges in plant time, which trails the sketch's clock by up to a
    # plant step and more, so the sketch's bound for a slowing motor (no edge for longer than
    # the last period) read a steady 450 rpm (an edge every 3.7 ms) as anything down to ~290.
    from test_rig_safety import SteppedPlant          # advances in whole 2 ms steps only

    plant = SteppedPlant()
    plant.gain_rpm_per_v, plant.time_constant = GAIN, TAU
    volts = 1.5                                       # 450 rpm, the default system's setpoint
    with FirmwareRig(plant, lockstep=False, binary=binary) as rig, Link(rig.device) as link:
        start(link)
        first = command(link, 1, v_ref_mv=round(volts * 1000), rate_mpps=0, dt_us=2000)
        speeds, k = [], 1
        while len(speeds) < 150:
            time.sleep(0.002)
            k += 1
            telemetry = command(link, k, v_ref_mv=round(volts * 1000), rate_mpps=0, dt_us=2000)
            if (telemetry.time_us - first.time_us) * 1e-6 > 12 * TAU:   # settled to 450 e^-12
                speeds.append(telemetry.hall_speed_rpm)
    # an edge period to the microsecond: 3703 or 3704 us at 450 rpm, 0.12 rpm apart
    assert max(abs(s - GAIN * volts) for s in speeds) < 0.5, sorted(speeds)[:5]


def test_the_firmware_watchdog_trips_when_the_host_stops_reading(binary) -> None:
    with firmware(binary) as rig, Link(rig.device) as link:
        start(link, watchdog_ms=200)
        command(link, 1)
        flood = b"".join(encode_frame(Frame(MsgType.HEARTBEAT, s, 0)) for s in range(10, 8000))
        with contextlib.suppress(serial.SerialTimeoutException):
            link._serial.write(flood)
        time.sleep(0.6)                               # silent for 3 watchdog periods
        link.drain()                                  # a new session: the flood's numbers end
        link.request(MsgType.HELLO, Hello(1, 2000).pack(), {MsgType.IDENTITY}, 1.0)
        reply = link.request(MsgType.HEARTBEAT, b"", {MsgType.TELEMETRY}, 1.0)
        telemetry = Telemetry.unpack(reply.payload)
        assert telemetry.state == RigState.FAULT and telemetry.faults & FaultFlag.WATCHDOG


# ---------------------------------------------------------------- fuzz: firmware = emulator

class RawPeer:
    """Raw frames to one rig, replies summarised as what both implementations must agree on."""

    def __init__(self, device: str) -> None:
        self.port = serial.serial_for_url(device, timeout=0.002, write_timeout=2.0)
        self.decoder = FrameDecoder(LinkCounters())

    def exchange(self, data: bytes, wait: float) -> list[tuple]:
        self.port.write(data)
        end = time.perf_counter() + wait
        replies = []
        while time.perf_counter() < end and not replies:
            replies += self.decoder.feed(self.port.read(256))
        if replies:                                  # a second reply would be a bug: look
            time.sleep(0.003)
            replies += self.decoder.feed(self.port.read(self.port.in_waiting or 1))
        return [summary(frame) for frame in replies]

    def close(self) -> None:
        self.port.close()


def summary(frame: Frame) -> tuple:
    body: tuple = ()
    if frame.type == MsgType.IDENTITY:
        identity = Identity.unpack(frame.payload)
        body = (identity.version, identity.state, identity.capabilities)
    elif frame.type in (MsgType.STATUS, MsgType.TELEMETRY):
        message = (Status if frame.type == MsgType.STATUS else Telemetry).unpack(frame.payload)
        body = (message.state, message.faults, message.time_us)   # lockstep: the plant's time
    elif frame.type == MsgType.NACK:
        nack = Nack.unpack(frame.payload)
        body = (nack.request, nack.code, nack.state, nack.faults)
    elif frame.type == MsgType.COUNTERS:        # what each counts on garbage may differ
        body = (len(frame.payload),)
    return (frame.type, frame.ack, *body)


def random_command(rng: random.Random, step: int, valid: bool) -> bytes:
    values = dict(v_ref_mv=rng.randrange(V_REF_MV.max + 1), enable=rng.random() < 0.7,
                  direction=rng.choice((1, -1)),
                  rates=tuple(rng.randrange(PULSE_RATE_MPPS.max + 1) for _ in range(3)),
                  dirs=tuple(rng.choice((-1, 0, 1)) for _ in range(3)),
                  dt_us=rng.randrange(1_000, 20_001))
    if not valid:
        field = rng.choice(("v_ref_mv", "direction", "rates", "dirs", "dt_us"))
        values[field] = {"v_ref_mv": rng.randrange(V_REF_MV.max + 1, 65536),
                         "direction": rng.choice((0, 2, -2, 127)),
                         "rates": (0, PULSE_RATE_MPPS.max + rng.randrange(1, 10**6), 0),
                         "dirs": (0, 0, rng.choice((2, -2, 100))),
                         "dt_us": rng.choice((0, DT_US.max + 1, 0xFFFFFFFF))}[field]
    return Command(values["v_ref_mv"], values["enable"], values["direction"], values["rates"],
                   values["dirs"], step, values["dt_us"]).pack()


def fuzz_actions(seed: int, n: int) -> Iterator[tuple[bytes, float]]:
    """(bytes to send, how long to wait for a reply [s]): the same stream for both rigs."""
    rng = random.Random(seed)
    seq, step, last = 0, 0, b""
    for index in range(n):
        kind = "hello" if index == 0 else rng.choices(
            ("hello", "arm", "safe", "clear", "heartbeat", "command", "bad_command",
             "retry", "bad_length", "unknown", "corrupt", "garbage", "duplicate", "oversize",
             "gap", "late", "counters"),
            (3, 12, 2, 10, 3, 30, 3, 4, 2, 2, 3, 2, 2, 1, 2, 2, 2))[0]
        wait = 5.0                                     # a reply due: ends the wait when it comes
        if kind in ("duplicate", "corrupt", "garbage", "oversize", "late") and last:
            wait = 0.03                               # no reply is due
        if kind == "duplicate" and last:
            yield last, wait
            continue
        seq = (seq + (rng.randrange(2, 50) if kind == "gap" else 1)) & 0xFFFF
        frame_seq = (seq - rng.randrange(2, 100)) & 0xFFFF if kind == "late" else seq
        if kind == "late":
            seq = (seq - 1) & 0xFFFF                  # the stream's next frame is still new
        if kind == "hello":
            payload = Hello(rng.choice((1, 1, 1, 2)),
                            rng.choice((2000, 5000, 0, WATCHDOG_MS.min - 1, WATCHDOG_MS.max + 1,
                                        65535))).pack()
            frame = Frame(MsgType.HELLO, frame_seq, 0, payload)
        elif kind in ("arm", "safe", "clear", "heartbeat", "counters"):
            msg = {"arm": MsgType.ARM, "safe": MsgType.SAFE, "clear": MsgType.CLEAR_FAULT,
                   "heartbeat": MsgType.HEARTBEAT, "counters": MsgType.GET_COUNTERS}[kind]
            frame = Frame(msg, frame_seq, 0)
        elif kind in ("command", "bad_command", "retry", "gap", "late"):
            if kind != "retry":
                step += 1
            frame = Frame(MsgType.COMMAND, frame_seq, 0,
                          random_command(rng, step, kind != "bad_command"))
        elif kind == "bad_length":
            msg = rng.choice((MsgType.HELLO, MsgType.COMMAND))
            size = rng.choice((0, 2, 26, 28)) if msg == MsgType.COMMAND else rng.choice((0, 2, 4))
            frame = Frame(msg, frame_seq, 0, rng.randbytes(size))
        elif kind == "unknown":
            frame = Frame(rng.choice((0x00, 0x07, 0x40, 0x7F, 0x81, 0x83, 0xFF)), frame_seq, 0)
        elif kind == "oversize":
            frame = Frame(MsgType.HEARTBEAT, frame_seq, 0, rng.randbytes(300))
            from ccpp_cosim.hw.protocol import HEADER, cobs_encode, crc16
            body = HEADER.pack(frame.type, frame.seq, 0) + frame.payload
            yield cobs_encode(body + crc16(body).to_bytes(2, "big")) + b"\x00", 0.03
            continue
        else:                                         # corrupt / garbage
            frame = Frame(MsgType.HEARTBEAT, frame_seq, 0)
        data = encode_frame(frame)
        if kind == "corrupt":
            damaged = bytearray(data)
            index_ = rng.randrange(len(damaged) - 1)
            damaged[index_] = damaged[index_] ^ (1 << rng.randrange(8)) or 0x55
            data, wait = bytes(damaged), 0.03
            seq = (seq - 1) & 0xFFFF                  # never seen: the number is still free
        elif kind == "garbage":
            data, wait = bytes(rng.randrange(1, 256) for _ in range(rng.randrange(1, 40))) + \
                b"\x00", 0.03
            seq = (seq - 1) & 0xFFFF
        else:
            last = data
        yield data, wait


class FastPlant(StandInPlant):
    """Spins up fast enough (3000 rpm/V, 20 ms) that no reference above the stall threshold
    leaves a gap of Hall edges: the fuzz compares the state machines, not the interlock."""

    def __init__(self) -> None:
        super().__init__(gain_rpm_per_v=3000.0, time_constant=0.02)


@pytest.mark.parametrize("seed", [1, 2])
def test_fuzz_the_firmware_answers_as_the_emulator(binary, seed: int) -> None:
    emulator = RigEmulator(PtyChannel(), FastPlant()).start()
    try:
        with firmware(binary, FastPlant()) as rig:
            peers = RawPeer(emulator.device), RawPeer(rig.device)
            try:
                for k, (data, wait) in enumerate(fuzz_actions(seed, 300)):
                    want, got = (peer.exchange(data, wait) for peer in peers)
                    assert got == want, f"action {k}: {data.hex()}"
            finally:
                for peer in peers:
                    peer.close()
    finally:
        emulator.stop()
