"""The hardware proxy: the plant side of the rig interface, served by the real rig over a link.

It has the variables of the simulated plant's side of the controller interface, so the master swaps
it in for the motor and linkage models with no change to the controller or its connections.

Inputs (commands): ``v_ref`` [V] 0–10, ``enable``, ``direction`` (+1/−1), ``pulse_rate_1..3``
[pulse/s] ≥ 0, ``direction_1..3`` (+1/−1/0).
Outputs (telemetry): ``hall_speed_rpm`` [rpm], ``V_pot_1..3`` [V], ``rig_state``, ``fault_flags``,
``rig_time`` [s], ``link_ok``, the link counters ``link_*`` and ``round_trip`` [s].
Parameters: ``port`` (device path or pyserial URL), ``baudrate`` [1/s], ``timeout`` [s] per reply,
``connect_timeout`` [s] for the handshake, ``retries`` per step, ``max_link_errors`` (consecutive steps without a valid reply before the step
fails), ``watchdog_timeout`` [s] asked of the rig, ``emulate_wire_time`` (for ptys).

Life: ``initialize`` opens the link, exchanges versions and identity and reads the sensors (the rig
stays IDLE, safe); the first ``step`` arms the rig; each step sends the inputs held over the step
and takes the telemetry of the reply. In lockstep (emulator) the reply is the state at t + dt; on a
real rig it is sampled when the command arrives, one communication step earlier.

Every way out — :meth:`terminate`, a bad input, a lost link, a rig fault, any exception including
KeyboardInterrupt — commands the rig to its safe state (SAFE: motor disabled, actuators held)
before it returns. If the host dies without that, the rig's watchdog does it.

The rig is not trusted: an IDENTITY of another protocol version, a reply that does not decode,
a TELEMETRY in a state the request cannot leave it in, sensor values outside the limits table
(:mod:`ccpp_cosim.hw.limits`) or rig time running backwards stop the run (:class:`RigFault`,
naming the field and value), the rig commanded safe first.
"""

from __future__ import annotations

import logging
import math
import time
import weakref

from ccpp_cosim.hw.limits import WATCHDOG_MS
from ccpp_cosim.hw.link import Link, LinkClosed
from ccpp_cosim.hw.protocol import (DT_MAX, PROTOCOL_VERSION, PULSE_RATE_MAX, V_REF_MAX,
                                    Command, FaultFlag, Frame, Hello, Identity, MsgType, Nack,
                                    NackCode, ProtocolError, Telemetry)
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.model import Model, ModelError, boolean, integer, real, string

log = logging.getLogger("ccpp_cosim.hw")

#: States a TELEMETRY may report, by the request it answers (a FAULT is reported as such).
HEARTBEAT_STATES = frozenset({RigState.IDLE, RigState.ARMED, RigState.RUNNING})
COMMAND_STATES = frozenset({RigState.RUNNING})

HANDSHAKE_TIMEOUT = 0.25   # s, shortest wait for each reply of the handshake

COUNTER_OUTPUTS = {
    "link_crc_errors": "crc_errors", "link_framing_errors": "framing_errors",
    "link_gaps": "gaps", "link_duplicates": "duplicates", "link_late": "late",
    "link_stale": "stale", "link_timeouts": "timeouts",
}


class LinkError(ModelError):
    """The link to the rig is lost or too corrupt: no valid reply within the configured limit."""


class RigFault(ModelError):
    """The rig reports FAULT or refused a request; the message names the flags or the code."""


def _safe_on_exit(link: Link) -> None:
    """Last resort at interpreter exit or garbage collection: SAFE without waiting, then close."""
    if link.is_open:
        try:
            link.send(MsgType.SAFE)
        except (LinkClosed, OSError):
            pass
        link.close()


def fault_names(flags: int) -> str:
    names = [flag.name for flag in FaultFlag if flag and flags & flag]
    return "|".join(names) if names else "none"


class HardwareProxy(Model):
    """Plant side of the rig interface, served by the rig (or its emulator) over a serial link."""

    variables = (
        real("v_ref", "input", 0.0, "V", "amplifier reference (0-10 V)"),
        boolean("enable", "input", False, "drive enable"),
        integer("direction", "input", 1, "rotation direction (+1 / -1)"),
        *(real(f"pulse_rate_{j}", "input", 0.0, "pulse/s", f"actuator {j} pulse rate (>= 0)")
          for j in (1, 2, 3)),
        *(integer(f"direction_{j}", "input", 0, f"actuator {j} direction (+1 / -1 / 0 hold)")
          for j in (1, 2, 3)),
        real("hall_speed_rpm", "output", 0.0, "rpm", "motor speed from the Hall sensor"),
        *(real(f"V_pot_{j}", "output", 0.0, "V", f"potentiometer {j} voltage") for j in (1, 2, 3)),
        integer("rig_state", "output", 0, "rig state (0 idle, 1 armed, 2 running, 3 fault)"),
        integer("fault_flags", "output", 0, "rig fault flags (PROTOCOL.md)"),
        real("rig_time", "output", 0.0, "s", "rig timestamp of the last telemetry"),
        boolean("link_ok", "output", True, "the last step got a valid reply"),
        *(integer(name, "output", 0, f"link counter: {field.replace('_', ' ')}")
          for name, field in COUNTER_OUTPUTS.items()),
        integer("link_failed_steps", "output", 0, "steps without a valid reply"),
        real("round_trip", "output", 0.0, "s", "wall time of the last command-telemetry exchange"),
        string("port", "parameter", "", "device path or pyserial URL of the rig"),
        integer("baudrate", "parameter", 115200, "baud rate", unit="1/s"),
        real("timeout", "parameter", 0.05, "s", "time to wait for each reply"),
        real("connect_timeout", "parameter", 3.0, "s",
             "time the rig may take to answer HELLO (boards that reset when the port opens)"),
        integer("retries", "parameter", 1, "resends of a command per step before it fails"),
        integer("max_link_errors", "parameter", 3,
                "consecutive failed steps that end the run with an error"),
        real("watchdog_timeout", "parameter", 0.5, "s",
             "rig watchdog: host silence that makes the rig safe"),
        boolean("emulate_wire_time", "parameter", False,
                "wait the UART time of each frame (for a pty)"),
    )
    default_step = 0.01
    default_stop_time = 1.0

    def __init__(self, **values: object) -> None:
        super().__init__(**values)
        self._link: Link | None = None
        self._finalizer: weakref.finalize | None = None
        self.identity: Identity | None = None
        self._armed = False
        self._step_index = 0
        self._consecutive_failures = 0
        self._last_time_us: int | None = None

    # ------------------------------------------------------------ life cycle

    def initialize(self, start_time: float) -> None:
        if not self.port:
            raise ModelError("port = '' must name the rig's device or a pyserial URL")
        if self.baudrate <= 0:
            raise ModelError(f"baudrate = {self.baudrate!r} must be positive")
        self.require_positive("timeout", "watchdog_timeout", "connect_timeout")
        watchdog_ms = round(self.watchdog_timeout * 1000)
        if WATCHDOG_MS.problem(watchdog_ms):
            raise ModelError(f"watchdog_timeout = {self.watchdog_timeout!r} s: the rig accepts "
                             f"{WATCHDOG_MS.min / 1000:g} to {WATCHDOG_MS.max / 1000:g} s")
        if self.retries < 0:
            raise ModelError(f"retries = {self.retries!r} must be >= 0")
        if self.max_link_errors < 1:
            raise ModelError(f"max_link_errors = {self.max_link_errors!r} must be >= 1")
        self.close()
        try:
            self._link = Link(self.port, self.baudrate, self.emulate_wire_time)
        except LinkClosed as error:
            raise LinkError(f"port = {self.port!r}: {error}") from None
        self._finalizer = weakref.finalize(self, _safe_on_exit, self._link)
        self._armed = False
        self._step_index = 0
        self._consecutive_failures = 0
        try:
            self._handshake()
        except BaseException:
            self.close()
            raise

    def _handshake(self) -> None:
        assert self._link is not None
        self._link.drain()
        hello = Hello(PROTOCOL_VERSION, round(self.watchdog_timeout * 1000)).pack()
        wait = max(self.timeout, HANDSHAKE_TIMEOUT)
        attempts = max(1, math.ceil(self.connect_timeout / wait))
        reply = self._exchange(MsgType.HELLO, hello, MsgType.IDENTITY, attempts, wait)
        if reply is None:
            raise LinkError(f"port = {self.port!r}: no answer to HELLO from the rig within "
                            f"connect_timeout = {self.connect_timeout} s")
        self.identity = self._decode(Identity, reply)
        if self.identity.version != PROTOCOL_VERSION:
            raise RigFault(f"port = {self.port!r}: the rig speaks protocol version "
                           f"{self.identity.version}, this host version {PROTOCOL_VERSION}")
        self._last_time_us = None                 # a new session: the rig's clock may restart
        if self.identity.state == RigState.FAULT:
            if self._exchange(MsgType.CLEAR_FAULT, b"", MsgType.STATUS, 3, wait) is None:
                raise LinkError(f"port = {self.port!r}: no answer to CLEAR_FAULT")
        reply = self._exchange(MsgType.HEARTBEAT, b"", MsgType.TELEMETRY, 3, wait)
        if reply is None:
            raise LinkError(f"port = {self.port!r}: no telemetry from the rig")
        self._take_telemetry(self._decode(Telemetry, reply), "HEARTBEAT")
        log.info("rig %s (serial %d, firmware %s) on %s", self.identity.rig_id,
                 self.identity.serial_number, self.identity.firmware, self.port)

    def terminate(self) -> None:
        """Command the rig safe and close the link (the normal end of a run)."""
        self.close()

    def close(self, reason: str = "end of run") -> None:
        """Send SAFE (waiting briefly for the rig's STATUS) and close the link; idempotent."""
        link, self._link = self._link, None
        if link is None:
            return
        if link.is_open:
            try:
                reply = None
                for _ in range(2):
                    reply = link.request(MsgType.SAFE, b"", {MsgType.STATUS},
                                         min(self.timeout, 0.2))
                    if reply is not None:
                        break
                if reply is None:
                    log.warning("%s: rig did not confirm SAFE (%s); its watchdog takes over",
                                self.port, reason)
            except (LinkClosed, OSError):
                pass
        link.close()
        if self._finalizer is not None:
            self._finalizer.detach()
        self._armed = False
        self._update_counters(link)

    # ------------------------------------------------------------ stepping

    def _check_inputs(self) -> None:
        self.require_finite_inputs()
        self.require_range("v_ref", 0.0, V_REF_MAX)
        if self.direction not in (1, -1):
            raise ModelError(f"direction = {self.direction!r} must be +1 or -1")
        for j in (1, 2, 3):
            self.require_range(f"pulse_rate_{j}", 0.0, PULSE_RATE_MAX)
            value = getattr(self, f"direction_{j}")
            if value not in (1, -1, 0):
                raise ModelError(f"direction_{j} = {value!r} must be +1, -1 or 0")

    def step(self, t: float, dt: float) -> None:
        try:
            self._step(t, dt)
        except BaseException as error:
            self.close(reason=f"{type(error).__name__}: {error}")
            raise

    def _step(self, t: float, dt: float) -> None:
        self._check_inputs()
        if self._link is None:
            raise LinkError(f"port = {self.port!r}: link is closed")
        if not 0.0 < dt <= DT_MAX:
            raise ModelError(f"communication step dt = {dt!r} s: the rig accepts up to "
                             f"{DT_MAX:g} s")
        self._step_index += 1
        started = time.perf_counter()
        reply = None
        if not self._armed:
            reply = self._exchange(MsgType.ARM, b"", MsgType.STATUS, self.retries + 1)
            self._armed = reply is not None
        if self._armed:
            command = Command.from_si(
                self.v_ref, self.enable, self.direction,
                tuple(getattr(self, f"pulse_rate_{j}") for j in (1, 2, 3)),
                tuple(getattr(self, f"direction_{j}") for j in (1, 2, 3)),
                self._step_index, dt).pack()
            reply = self._exchange(MsgType.COMMAND, command, MsgType.TELEMETRY, self.retries + 1)
        self._update_counters(self._link)
        if reply is None:
            self._step_failed(t)
            return
        self._consecutive_failures = 0
        self.link_ok = True
        self.round_trip = time.perf_counter() - started
        self._take_telemetry(self._decode(Telemetry, reply), "COMMAND")

    def _step_failed(self, t: float) -> None:
        self._consecutive_failures += 1
        self.link_failed_steps += 1
        self.link_ok = False
        detail = self._link.health() if self._link is not None else "port closed"
        if self._consecutive_failures >= self.max_link_errors:
            raise LinkError(f"port = {self.port!r}: no valid reply from the rig in "
                            f"{self._consecutive_failures} consecutive steps ({detail})")
        log.warning("%s at t = %.9g s: no valid reply from the rig, outputs held from rig time "
                    "%.6f s (%d of %d allowed; %s)", self.port, t, self.rig_time,
                    self._consecutive_failures, self.max_link_errors, detail)

    def _exchange(self, msg_type: MsgType, payload: bytes, expect: MsgType,
                  attempts: int, timeout: float | None = None) -> Frame | None:
        """Request with resends; None if no valid reply. A NACK raises RigFault."""
        assert self._link is not None
        for _ in range(attempts):
            try:
                reply = self._link.request(msg_type, payload, {expect}, timeout or self.timeout)
            except LinkClosed as error:     # a closed port does not come back: say so at once
                raise LinkError(f"port = {self.port!r}: {error} (during {msg_type.name})") \
                    from None
            if reply is None:
                continue
            if reply.type == MsgType.NACK:
                nack = Nack.unpack(reply.payload)
                self.rig_state, self.fault_flags = nack.state, nack.faults
                raise RigFault(f"rig refused {msg_type.name}: {_nack_name(nack.code)} (rig "
                               f"{_state_name(nack.state)}, fault_flags = {nack.faults} "
                               f"({fault_names(nack.faults)}))")
            return reply
        return None

    def _decode(self, message: type, reply: Frame):
        try:
            return message.unpack(reply.payload)
        except ProtocolError as error:
            raise RigFault(f"port = {self.port!r}: the rig's {message.__name__.upper()} does not "
                           f"decode: {error}") from None

    def _take_telemetry(self, telemetry: Telemetry, request: str) -> None:
        """Check the rig's reply to ``request`` and take it; RigFault naming what is wrong."""
        if telemetry.state == RigState.FAULT:
            self.rig_state, self.fault_flags = telemetry.state, telemetry.faults
            raise RigFault(f"rig in FAULT, fault_flags = {telemetry.faults} "
                           f"({fault_names(telemetry.faults)})")
        allowed = HEARTBEAT_STATES if request == "HEARTBEAT" else COMMAND_STATES
        if telemetry.state not in allowed:
            raise RigFault(f"port = {self.port!r}: rig telemetry after {request}: state = "
                           f"{telemetry.state} ({_state_name(telemetry.state)}), expected "
                           + " or ".join(s.name for s in sorted(allowed)))
        problem = telemetry.problem()
        if problem:
            raise RigFault(f"port = {self.port!r}: rig telemetry out of range: {problem}")
        previous_s = self.rig_time if self._last_time_us is not None else 0.0
        rig_time = _unwrap_time(previous_s, telemetry.time_us)
        if self._last_time_us is not None and rig_time < previous_s:
            raise RigFault(f"port = {self.port!r}: rig telemetry: time_us = {telemetry.time_us} "
                           f"runs backwards (rig_time {rig_time:.6f} s after {previous_s:.6f} s)")
        self._last_time_us = telemetry.time_us
        self.hall_speed_rpm = telemetry.hall_speed_rpm
        self.V_pot_1, self.V_pot_2, self.V_pot_3 = telemetry.v_pots
        self.rig_state = telemetry.state
        self.fault_flags = telemetry.faults
        self.rig_time = rig_time

    def _update_counters(self, link: Link) -> None:
        counters = link.counters
        for name, field in COUNTER_OUTPUTS.items():
            setattr(self, name, getattr(counters, field))

    @property
    def link(self) -> Link | None:
        return self._link


def _nack_name(code: int) -> str:
    try:
        return NackCode(code).name
    except ValueError:
        return f"code {code}"


def _state_name(state: int) -> str:
    try:
        return RigState(state).name
    except ValueError:
        return f"state {state}"


def _unwrap_time(previous: float, time_us: int) -> float:
    """Rig time [s] from its 32-bit µs counter, unwrapped against the previous value."""
    wrap = 2 ** 32
    base = math.floor(previous * 1e6 / wrap) * wrap
    value = base + time_us
    if value < previous * 1e6 - wrap / 2:
        value += wrap
    return value * 1e-6


__all__ = ["HardwareProxy", "LinkError", "RigFault", "ProtocolError"]
