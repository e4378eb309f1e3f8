"""A rig emulator: serves the rig side of the protocol on a pty or a TCP port, driven by a plant.

It behaves as the firmware does (``firmware/ccpp_rig/``): the state machine of
:mod:`ccpp_cosim.hw.states`, a watchdog that makes the outputs safe and enters FAULT when the host
is silent, refusal of out-of-range commands. Its clock is either the wall clock (as a rig) or
``lockstep``: each new COMMAND advances the plant by the command's ``dt`` (repeated step indices
do not advance it again), which makes HIL tests deterministic. ``sample_at_arrival`` makes a
lockstep rig answer as a real rig does, with the sensors as they are when the COMMAND arrives
(the state at the step's start, not its end): the loop then has a real rig's delay of one
communication step, deterministically.

Safety does not depend on the host or the plant: the watchdog runs in a timer thread of its own
(it trips while the serve loop is reading, writing or stepping the plant); writes never block (a
reply the host does not read is dropped and counted in :attr:`RigEmulator.tx_dropped`); the plant
is stepped outside the lock in slices of at most :data:`PLANT_SLICE` of plant time, and SAFE,
HELLO and the watchdog are acted on between slices. It applies the limits table
(:mod:`ccpp_cosim.hw.limits`) and the firmware's stall interlock (Hall edges counted from the
plant's speed).

In real time a plant that cannot keep up with the wall clock (a loaded host) must not look like
a stalled motor: the rig's clock then runs at most :data:`PLANT_SLICE` ahead of the plant's time,
so the stall interlock judges Hall edges and time alike, and the rig's time falls behind the
wall clock (the host sees it in the telemetry; :attr:`RigEmulator.max_lag` records it). The
watchdog stays on the wall clock.

Faults are injected on the frames the rig sends (:class:`FaultPlan`); what was injected is counted
in :attr:`RigEmulator.injected` so a test can compare it with what the host detected.
"""

from __future__ import annotations

import math
import os
import random
import select
import socket
import threading
import time
import tty
from collections import Counter
from dataclasses import dataclass, field

from ccpp_cosim.hw.limits import HALL_EDGES_PER_REV, STALL_EDGE_S, STALL_GRACE_S, STALL_V_REF_MV
from ccpp_cosim.hw.link import FrameDecoder, LinkCounters, SequenceTracker, wire_time
from ccpp_cosim.hw.plant import PlantCommand, PlantReading, RigPlant, plant_step
from ccpp_cosim.hw.protocol import (PROTOCOL_VERSION, Capability, Command, Counters, FaultFlag,
                                    Frame, Hello, Identity, MsgType, Nack, NackCode,
                                    ProtocolError, Status, Telemetry, encode_frame)
from ccpp_cosim.hw.states import WATCHED_STATES, RigState, next_state

LOOP_POLL = 0.002            # s, longest the emulator blocks before it checks its clocks
WATCHDOG_TICK = 0.002        # s, period of the watchdog timer thread
PLANT_SLICE = 0.01           # s of plant time, the most the plant is stepped between two reads


# ---------------------------------------------------------------- transports

class PtyChannel:
    """The master end of a pseudo-terminal pair; the host opens :attr:`device` with pyserial.

    The slave stays open here too, so the host may close and reopen it without a hang-up.
    """

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.device = os.ttyname(self._slave)
        self.closed = False

    def read(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self._master], [], [], max(timeout, 0.0))
        if not ready:
            return b""
        try:
            return os.read(self._master, 4096)
        except OSError:
            return b""

    def write(self, data: bytes) -> int:
        """Write what fits without blocking; returns the number of bytes written."""
        try:
            return os.write(self._master, data)
        except BlockingIOError:
            return 0

    def close(self) -> None:
        """Close both ends: to the host the port vanishes."""
        if not self.closed:
            self.closed = True
            os.close(self._master)
            os.close(self._slave)


class TcpChannel:
    """A TCP server on 127.0.0.1 for one host at a time (pyserial ``socket://127.0.0.1:PORT``)."""

    def __init__(self, port: int = 0) -> None:
        self._server = socket.create_server(("127.0.0.1", port))
        self.port = self._server.getsockname()[1]
        self.device = f"socket://127.0.0.1:{self.port}"
        self._client: socket.socket | None = None
        self.closed = False

    def read(self, timeout: float) -> bytes:
        if self._client is None:
            ready, _, _ = select.select([self._server], [], [], max(timeout, 0.0))
            if ready:
                self._client, _ = self._server.accept()
                self._client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._client.setblocking(False)
            return b""
        ready, _, _ = select.select([self._client], [], [], max(timeout, 0.0))
        if not ready:
            return b""
        try:
            data = self._client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:                      # the host hung up; wait for the next one
            self._client.close()
            self._client = None
        return data

    def write(self, data: bytes) -> int:
        """Send what fits without blocking; returns the number of bytes sent."""
        if self._client is None:
            return len(data)                  # no host: the bytes go nowhere, as on a UART
        try:
            return self._client.send(data)
        except BlockingIOError:
            return 0
        except OSError:
            self._client.close()
            self._client = None
            return len(data)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self._client is not None:
                self._client.close()
            self._server.close()


# ---------------------------------------------------------------- fault injection

@dataclass(frozen=True)
class FaultPlan:
    """Which of the rig's outgoing frames to damage: ``*_every = n`` hits frames n, 2n, 3n, …
    (0 = never). A stall freezes the whole rig (no reading, no writing, no watchdog: a firmware
    hang) for ``stall_s`` after frame ``stall_after``; the port vanishes after frame
    ``vanish_after``. ``seed`` fixes the flipped bits and the garbage bytes."""

    bit_flip_every: int = 0
    drop_every: int = 0
    duplicate_every: int = 0
    delay_every: int = 0
    delay_s: float = 0.0
    garbage_every: int = 0
    garbage_bytes: int = 16
    stall_after: int = 0
    stall_s: float = 0.0
    vanish_after: int = 0
    seed: int = 1

    def hits(self, every: int, n: int) -> bool:
        return every > 0 and n % every == 0


def flip_one_bit(data: bytes, rng: random.Random) -> bytes:
    """Flip one bit of an encoded frame (not its delimiter) so that no new 0x00 appears."""
    out = bytearray(data)
    index = rng.randrange(len(out) - 1)
    bits = [b for b in range(8) if out[index] ^ (1 << b)]
    out[index] ^= 1 << rng.choice(bits)
    return bytes(out)


# ---------------------------------------------------------------- the rig

@dataclass
class RigSnapshot:
    """What the rig is doing now (read by tests and the CLI)."""

    state: RigState
    faults: int
    command: PlantCommand
    rig_time: float
    safe_events: list[tuple[float, str]] = field(default_factory=list)
    tx_dropped: int = 0

    @property
    def outputs_safe(self) -> bool:
        return self.command.is_safe


@dataclass
class _Advance:
    """A lockstep COMMAND being stepped: plant time still to go [s], the request to answer."""

    remaining: float
    request: Frame | None         # None: answered on arrival (sample_at_arrival)


class RigEmulator:
    """The rig side of the protocol over a channel (:class:`PtyChannel`, :class:`TcpChannel`).

    ``baudrate`` (None: off) emulates the UART's wire time in both directions: a reply leaves
    only after the request's wire time (its last byte's arrival), the rig's processing time and
    the reply's own wire time, so a host on a pty sees the round trip of a real UART.
    Run :meth:`serve` in the foreground or :meth:`start` / :meth:`stop` in a thread.
    """

    def __init__(self, channel: PtyChannel | TcpChannel, plant: RigPlant, *,
                 lockstep: bool = True, faults: FaultPlan = FaultPlan(),
                 baudrate: int | None = None, rig_id: str = "ccpp-rig-emulator",
                 serial_number: int = 1, watchdog_s: float = 0.5,
                 sample_at_arrival: bool = False) -> None:
        self.channel: PtyChannel | TcpChannel | None = channel
        self.sample_at_arrival = sample_at_arrival
        self.plant = plant
        self.lockstep = lockstep
        self.faults = faults
        self.baudrate = baudrate
        self.rig_id = rig_id
        self.serial_number = serial_number
        self.watchdog_s = watchdog_s
        self.counters = LinkCounters()
        self.injected: Counter[str] = Counter()
        self.tx_dropped = 0               # frames not sent whole because the host did not read
        self._decoder = FrameDecoder(self.counters)
        self._rx_seq = SequenceTracker(self.counters)
        self._rng = random.Random(faults.seed)
        self._tx_seq = 0
        self._outbox: list[tuple[float, bytes]] = []
        self._tail = b""                  # the unsent rest of a frame the port took in part
        self._wire_free_at = 0.0
        self._rx_wire = 0.0
        self._stalled_until = 0.0
        self._stall_done = False
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.state = RigState.IDLE
        self.fault_flags = 0
        self.command = PlantCommand()
        plant.reset()                      # boot: a first step compiles the plant's kernels,
        plant.advance(self.command, 1e-3)  # which must not happen while a host waits
        self.reading: PlantReading = plant.reset()
        self._boot = time.perf_counter()   # the rig's clock starts once its plant is ready
        self.plant_time = 0.0
        self.last_step: int | None = None
        self._advance: _Advance | None = None
        self._plant_step = plant_step(plant)
        self.max_lag = 0.0           # s, the most the real-time plant fell behind the wall clock
        self._slice_steps = max(1, math.floor(PLANT_SLICE / self._plant_step))
        self._deferred: list[Frame] = []
        self._last_rx = self._boot
        self._hall_edges = 0.0
        self._last_edge = 0.0             # rig time of the last Hall edge [s]
        self._stall_armed_at: float | None = None
        self.safe_events: list[tuple[float, str]] = []

    @property
    def device(self) -> str:
        return self.channel.device if self.channel is not None else ""

    def snapshot(self) -> RigSnapshot:
        with self._lock:
            return RigSnapshot(self.state, self.fault_flags, self.command, self._rig_time(),
                               list(self.safe_events), self.tx_dropped)

    # ------------------------------------------------------------ running

    def start(self) -> RigEmulator:
        self._thread = threading.Thread(target=self.serve, name="rig-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        if self.channel is not None:
            self.channel.close()

    def __enter__(self) -> RigEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def wait_until_stopped(self, timeout: float) -> bool:
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def serve(self, duration: float | None = None) -> None:
        """Serve until :meth:`stop`, ``duration`` [s], or the port vanished and the rig is safe."""
        served = threading.Event()
        helpers = [threading.Thread(target=self._watch, args=(served,), name="rig-watchdog",
                                    daemon=True)]
        if not self.lockstep:              # a rig's plant runs on whatever the link does
            helpers.append(threading.Thread(target=self._run_plant, args=(served,),
                                            name="rig-plant", daemon=True))
        for helper in helpers:
            helper.start()
        try:
            self._serve(duration)
        finally:
            served.set()
            for helper in helpers:
                helper.join(1.0)
            with self._lock:
                self._make_safe("emulator stopped")
                if self.state != RigState.FAULT:  # powered down: no host can be running it now
                    self.state = RigState.IDLE

    def _serve(self, duration: float | None) -> None:
        end = None if duration is None else time.perf_counter() + duration
        while not self._stop.is_set():
            now = time.perf_counter()
            if end is not None and now >= end:
                break
            if now < self._stalled_until:
                time.sleep(min(self._stalled_until - now, LOOP_POLL))
                continue
            self._flush(now)
            wait = 0.0 if self._advance is not None else LOOP_POLL
            if self._outbox:
                wait = max(min(wait, self._outbox[0][0] - now), 0.0)
            if self.channel is None:
                time.sleep(wait)
                data = b""
            else:
                data = self.channel.read(wait)
            with self._lock:
                now = time.perf_counter()
                for frame in self._decoder.feed(data):
                    self._last_rx = now
                    self.counters.frames_received += 1
                    if frame.type == MsgType.HELLO:     # a new session: sequence restarts
                        self._rx_seq.last = None
                    if self._rx_seq.observe(frame.seq) == "new":
                        self._rx_wire = (wire_time(len(encode_frame(frame)), self.baudrate)
                                         if self.baudrate else 0.0)
                        self._dispatch(frame)
            if self.lockstep:
                self._step_plant()
            if self.channel is None and self.state not in WATCHED_STATES:
                break

    def _watch(self, served: threading.Event) -> None:
        """The watchdog timer: host silence in ARMED or RUNNING makes the rig safe, in FAULT,
        whatever the serve loop is doing (it holds the lock only between plant slices)."""
        while not served.wait(WATCHDOG_TICK):
            with self._lock:
                self._check_watchdog(time.perf_counter())

    # ------------------------------------------------------------ the plant

    def _run_plant(self, served: threading.Event) -> None:
        """Real time: the plant follows the wall clock in a thread of its own, so a request is
        answered at once with the latest reading, as a rig samples its sensors."""
        while not served.is_set():
            if not self._step_plant():
                served.wait(LOOP_POLL / 2)

    def _step_plant(self) -> bool:
        """One slice of plant time outside the lock: the rest of a lockstep COMMAND, or up to
        the wall clock in real time. False if there was nothing to step."""
        with self._lock:
            if self.lockstep:
                job = self._advance
                if job is None:
                    return False
                dt = min(job.remaining, PLANT_SLICE)
            else:                          # whole plant steps up to the wall clock
                job = None
                behind = time.perf_counter() - self._boot - self.plant_time
                self.max_lag = max(self.max_lag, behind)
                dt = min(math.floor(behind / self._plant_step), self._slice_steps) \
                    * self._plant_step
                if dt <= 0.0:
                    return False
            command = self.command
        reading = self.plant.advance(command, dt)
        with self._lock:
            self.reading = reading
            self.plant_time += dt
            self._count_hall_edges(reading.hall_speed_rpm, dt)
            self._check_stall()
            if job is not None and self._advance is job:
                job.remaining -= dt
                if job.remaining <= 1e-12:
                    self._advance = None
                    if job.request is not None:
                        self._reply(MsgType.TELEMETRY, job.request, self._telemetry())
                    deferred, self._deferred = self._deferred, []
                    for frame in deferred:
                        self._dispatch(frame)
        return True

    def lag(self) -> float:
        """How far the real-time plant is behind the wall clock now [s] (0 in lockstep)."""
        return 0.0 if self.lockstep else time.perf_counter() - self._boot - self.plant_time

    def _count_hall_edges(self, hall_speed_rpm: float, dt: float) -> None:
        before = int(self._hall_edges)
        self._hall_edges += abs(hall_speed_rpm) / 60.0 * HALL_EDGES_PER_REV * dt
        if int(self._hall_edges) > before:
            self._last_edge = self._rig_time()

    def _check_stall(self) -> None:
        """The firmware's stall interlock (PROTOCOL.md § 4): armed from the moment the drive is
        enabled with a reference above the threshold; the first edge is due within the grace
        time, each next one within the edge time."""
        live = (self.state == RigState.RUNNING and self.command.enable
                and round(self.command.v_ref * 1000) > STALL_V_REF_MV)
        if not live:
            self._stall_armed_at = None
            return
        now = self._rig_time()
        if self._stall_armed_at is None:
            self._stall_armed_at = now
            return
        armed = self._stall_armed_at
        deadline = max(armed + STALL_GRACE_S,
                       self._last_edge + STALL_EDGE_S if self._last_edge > armed else 0.0)
        if now > deadline:
            self._enter_fault(FaultFlag.HALL_STALL, "stall: no Hall edge")

    # ------------------------------------------------------------ rig behaviour

    def _rig_time(self) -> float:
        if self.lockstep:
            return self.plant_time
        return min(time.perf_counter() - self._boot, self.plant_time + PLANT_SLICE)

    def _make_safe(self, reason: str) -> None:
        if not self.command.is_safe or not self.safe_events:
            self.safe_events.append((self._rig_time(), reason))
        self.command = self.command.safe()
        self._stall_armed_at = None

    def _enter_fault(self, flag: FaultFlag, reason: str) -> None:
        self.fault_flags |= flag
        self.state = RigState.FAULT
        self._make_safe(reason)
        job, self._advance = self._advance, None
        if job is not None and job.request is not None:   # the host learns why at once
            self._reply(MsgType.TELEMETRY, job.request, self._telemetry())

    def _check_watchdog(self, now: float) -> None:
        if self.state in WATCHED_STATES and now - self._last_rx > self.watchdog_s:
            self._enter_fault(FaultFlag.WATCHDOG, "watchdog: host silent")

    def _status(self) -> bytes:
        return Status(self.state, self.fault_flags, round(self._rig_time() * 1e6)).pack()

    def _dispatch(self, frame: Frame) -> None:
        """Handle a new frame, or hold it while a lockstep COMMAND is being stepped: SAFE and
        HELLO end that COMMAND at once, a retry of it only changes which request is answered."""
        job = self._advance
        if job is not None:
            if frame.type in (MsgType.SAFE, MsgType.HELLO):
                self._advance = None
            elif (frame.type == MsgType.COMMAND and job.request is not None
                  and self._same_step(frame, job.request)):
                job.request = frame
                return
            else:
                self._deferred.append(frame)
                return
        self._handle(frame)

    @staticmethod
    def _same_step(frame: Frame, request: Frame) -> bool:
        try:
            return Command.unpack(frame.payload).step == Command.unpack(request.payload).step
        except ProtocolError:
            return False

    def _handle(self, frame: Frame) -> None:
        try:
            msg = MsgType(frame.type)
        except ValueError:
            self._nack(frame, NackCode.UNKNOWN_TYPE)
            return
        try:
            if msg == MsgType.HELLO:
                self._on_hello(frame)
            elif msg == MsgType.COMMAND:
                self._on_command(frame)
            elif msg == MsgType.HEARTBEAT:
                self._reply(MsgType.TELEMETRY, frame, self._telemetry())
            elif msg == MsgType.GET_COUNTERS:
                self._reply(MsgType.COUNTERS, frame, self.rig_counters().pack())
            elif msg in (MsgType.ARM, MsgType.SAFE, MsgType.CLEAR_FAULT):
                self._on_control(msg, frame)
            else:
                self._nack(frame, NackCode.UNKNOWN_TYPE)
        except ProtocolError:
            self._nack(frame, NackCode.BAD_LENGTH)

    def _on_hello(self, frame: Frame) -> None:
        hello = Hello.unpack(frame.payload)
        if hello.version != PROTOCOL_VERSION:
            self._nack(frame, NackCode.BAD_VERSION)
            return
        if hello.problem() is not None:
            self._nack(frame, NackCode.BAD_VALUE)
            return
        self.watchdog_s = hello.watchdog_ms / 1000.0
        self.state = next_state(self.state, MsgType.HELLO)
        self._make_safe("hello")
        self._deferred.clear()
        if self.lockstep:  # an emulated run starts from the plant's initial state, as its twin does
            self.reading = self.plant.reset()
            self.plant_time = 0.0
            self.last_step = None
            self._hall_edges, self._last_edge = 0.0, 0.0
        caps = Capability.LOCKSTEP if self.lockstep else Capability.NONE
        self._reply(MsgType.IDENTITY, frame, Identity(
            PROTOCOL_VERSION, self.state, caps, self.serial_number, self.rig_id,
            "emulator-1").pack())

    def _on_control(self, msg: MsgType, frame: Frame) -> None:
        after = next_state(self.state, msg)
        if after is None:
            self._nack(frame, NackCode.BAD_STATE)
            return
        if msg == MsgType.SAFE:
            self._make_safe("host: safe")
        if msg == MsgType.CLEAR_FAULT:
            self.fault_flags = 0
        self.state = after
        self._reply(MsgType.STATUS, frame, self._status())

    def _on_command(self, frame: Frame) -> None:
        command = Command.unpack(frame.payload)
        if next_state(self.state, MsgType.COMMAND) is None:
            self._nack(frame, NackCode.BAD_STATE)
            return
        if command.problem() is not None:
            self._enter_fault(FaultFlag.BAD_COMMAND, f"refused command: {command.problem()}")
            self._nack(frame, NackCode.BAD_VALUE)
            return
        self.state = RigState.RUNNING
        self.command = PlantCommand(command.v_ref, command.enable, command.direction,
                                    command.pulse_rates, command.direction_j)
        self._check_stall()                # arms the stall check when the drive goes live
        new_step = command.step != self.last_step
        self.last_step = command.step
        if self.lockstep and new_step:
            if self.sample_at_arrival:     # the sensors now; the plant then runs the step
                self._reply(MsgType.TELEMETRY, frame, self._telemetry())
                self._advance = _Advance(command.dt, None)
            else:                          # answered when the plant got there
                self._advance = _Advance(command.dt, frame)
            return
        self._reply(MsgType.TELEMETRY, frame, self._telemetry())

    def _telemetry(self) -> bytes:
        return Telemetry.from_si(self.state, self.fault_flags, self._rig_time(),
                                 self.reading.hall_speed_rpm, self.reading.v_pots).pack()

    def rig_counters(self) -> Counters:
        """The rig's end of the link, as GET_COUNTERS reports it."""
        c = self.counters
        return Counters(c.frames_received, c.crc_errors, c.framing_errors, c.gaps, c.duplicates,
                        c.late, c.frames_sent, self.tx_dropped)

    def _nack(self, request: Frame, code: NackCode) -> None:
        self._reply(MsgType.NACK, request,
                    Nack(request.type, code, self.state, self.fault_flags).pack())

    # ------------------------------------------------------------ sending, with faults

    def _reply(self, msg_type: MsgType, request: Frame, payload: bytes) -> None:
        self._tx_seq = (self._tx_seq + 1) & 0xFFFF
        n = self._tx_seq
        data = encode_frame(Frame(msg_type, self._tx_seq, request.seq, payload))
        plan, now = self.faults, time.perf_counter()
        copies = [data]
        if plan.hits(plan.drop_every, n):
            self.injected["drop"] += 1
            copies = []
        else:
            if plan.hits(plan.bit_flip_every, n):
                self.injected["bit_flip"] += 1
                copies = [flip_one_bit(data, self._rng)]
            if plan.hits(plan.garbage_every, n):
                self.injected["garbage"] += 1
                copies[0] = self._rng.randbytes(plan.garbage_bytes) + copies[0]
            if plan.hits(plan.duplicate_every, n):
                self.injected["duplicate"] += 1
                copies.append(copies[0])
        release = now + self._rx_wire     # the request's last byte "arrives" only then
        if plan.hits(plan.delay_every, n):
            self.injected["delay"] += 1
            release = now + plan.delay_s
        for chunk in copies:
            release = max(release, self._outbox[-1][0] if self._outbox else 0.0)
            if self.baudrate:
                release = max(release, self._wire_free_at) + wire_time(len(chunk), self.baudrate)
                self._wire_free_at = release
            self._outbox.append((release, chunk))
            self.counters.frames_sent += 1
        if plan.stall_after and n >= plan.stall_after and not self._stall_done:
            self._stall_done = True
            self._flush(float("inf"))            # frame n goes out, then the rig freezes
            self.injected["stall"] += 1
            self._stalled_until = now + plan.stall_s
        if plan.vanish_after and n >= plan.vanish_after and self.channel is not None:
            self._flush(float("inf"))
            self.injected["vanish"] += 1
            self.channel.close()
            self.channel = None

    def _flush(self, now: float) -> None:
        """Write the frames due by ``now`` without blocking: while the rest of a frame the port
        took only in part waits, frames due are dropped (counted), never queued without bound."""
        with self._lock:
            while self._outbox and self._outbox[0][0] <= now:
                _, chunk = self._outbox.pop(0)
                if self.channel is None:
                    continue
                if self._tail:
                    self._tail = self._tail[self._write(self._tail):]
                if self._tail:
                    self.tx_dropped += 1
                    continue
                self._tail = chunk[self._write(chunk):]
            if self._tail and self.channel is not None:
                self._tail = self._tail[self._write(self._tail):]

    def _write(self, data: bytes) -> int:
        try:
            return self.channel.write(data)
        except OSError:
            return len(data)                 # port gone: nothing is waiting for these bytes
