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

Live figures and operator controls (:mod:`ccpp_cosim.hw.monitor`): :attr:`HardwareProxy.monitor`
(also found by ``ccpp_cosim.hw.monitor.latest()``) gives a thread-safe snapshot of the link's
counters, round trips, retries, missed steps and the rig's clock lag, and the thread-safe
``emergency_stop(reason)`` (SAFE at once from the calling thread, the run ends at its next step
with a RigFault naming the reason), ``disarm()`` (SAFE at once, the run goes on with the rig held
IDLE, telemetry by HEARTBEAT) and ``arm()`` (the next step arms the rig and commands resume).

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

from ccpp_cosim.hw import monitor as link_monitor
from ccpp_cosim.hw.limits import WATCHDOG_MS
from ccpp_cosim.hw.link import Link, LinkClosed
from ccpp_cosim.hw.monitor import LinkMonitor, LinkSnapshot, RoundTrips
from ccpp_cosim.hw.protocol import (DT_MAX, PROTOCOL_VERSION, PULSE_RATE_MAX, V_REF_MAX,
                                    Capability, Command, FaultFlag, Frame, Hello, Identity,
                                    MsgType, Nack, NackCode, ProtocolError, Status,
                                    Telemetry)
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.model import Model, ModelError, boolean, integer, real, string

log = logging.getLogger("ccpp_cosim.hw")

#: States a TELEMETRY may report, by the request it answers (a FAULT is reported as such).
HEARTBEAT_STATES = frozenset({RigState.IDLE, RigState.ARMED, RigState.RUNNING})
COMMAND_STATES = frozenset({RigState.RUNNING})

HANDSHAKE_TIMEOUT = 0.25   # s, shortest wait for each reply of the handshake
#: s: a rig clock this far behind the host's is reported (a real rig's crystal drifts by about
#: 50 ppm: 3 ms in a minute; a rig stub whose plant cannot keep real time falls far behind).
CLOCK_LAG_WARNING = 0.1
PERCENTILE_EVERY = 32      # steps between refreshes of the round-trip percentiles (and at the end)

COUNTER_OUTPUTS = {
    "link_crc_errors": "crc_errors", "link_framing_errors": "framing_errors",
    "link_gaps": "gaps", "link_duplicates": "duplicates", "link_late": "late",
    "link_stale": "stale", "link_timeouts": "timeouts",
}


class LinkError(ModelError):
    """The link to the rig is lost or too corrupt: no valid reply within the configured limit."""


class RigFault(ModelError):
    """The rig reports FAULT or refused a request; the message names the flags or the code."""


class Refused(RigFault):
    """The rig answered a request with NACK ``code``."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _safe_on_exit(link: Link) -> None:
    """Last resort at interpreter exit or garbage collection: SAFE without waiting, then close."""
    if link.is_open:
        try:
            link.send(MsgType.SAFE)
        except (LinkClosed, OSError):
            pass
        link.close()


def _sender(link: Link):
    """SAFE on ``link`` from any thread, without waiting for the reply (which the stepping
    thread drops as stale); False if the link is closed."""
    def send_safe() -> bool:
        try:
            link.send(MsgType.SAFE)
            return True
        except (LinkClosed, OSError):
            return False
    return send_safe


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
        self.monitor: LinkMonitor | None = None
        self._round_trips = RoundTrips()
        self._retries = 0
        self._clock_offset: float | None = None    # s, least host time minus rig time seen
        self._clock_lag: float | None = None
        self._clock_lag_max: float | None = None
        self._lag_warned = False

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
        self._round_trips = RoundTrips()
        self._retries = 0
        self._clock_offset = self._clock_lag = self._clock_lag_max = None
        self._lag_warned = False
        self.monitor = LinkMonitor(self.port, _sender(self._link))
        link_monitor.register(self.monitor)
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
        self._publish()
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
                elif reply.type == MsgType.STATUS:
                    try:
                        status = Status.unpack(reply.payload)
                        self.rig_state, self.fault_flags = status.state, status.faults
                    except ProtocolError:
                        pass
            except (LinkClosed, OSError):
                pass
        link.close()
        if self._finalizer is not None:
            self._finalizer.detach()
        self._armed = False
        self._update_counters(link)
        self._publish(link)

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
            stop = self.monitor.stop_reason if self.monitor is not None else ""
            self.close(reason=f"{type(error).__name__}: {error}")
            if stop and not isinstance(error, KeyboardInterrupt):
                raise RigFault(f"emergency stop at t = {t:.9g} s ({stop}): rig commanded "
                               "SAFE") from None
            raise
        finally:
            self._publish()

    # ------------------------------------------------------------ operator controls

    def emergency_stop(self, reason: str = "operator") -> bool:
        """Thread-safe: the rig SAFE now, the run ends at its next step (see the module)."""
        return self.monitor.emergency_stop(reason) if self.monitor is not None else False

    def disarm(self) -> bool:
        """Thread-safe: the rig SAFE now, held IDLE while the run goes on, until :meth:`arm`."""
        return self.monitor.disarm() if self.monitor is not None else False

    def arm(self) -> bool:
        """Thread-safe: the next step arms the rig again and commands resume."""
        return self.monitor.arm() if self.monitor is not None else False

    def _step(self, t: float, dt: float) -> None:
        self._check_inputs()
        if self._link is None:
            raise LinkError(f"port = {self.port!r}: link is closed")
        if not 0.0 < dt <= DT_MAX:
            raise ModelError(f"communication step dt = {dt!r} s: the rig accepts up to "
                             f"{DT_MAX:g} s")
        self._step_index += 1
        monitor = self.monitor
        if monitor is not None and monitor.stop_reason:
            raise RigFault(f"emergency stop ({monitor.stop_reason})")
        started = time.perf_counter()
        try:
            reply, request = self._command_exchange(dt)
        except Refused as error:
            # an operator's SAFE overtook this step's request: the rig refused it as not armed
            if not (monitor is not None and monitor.held and error.code == NackCode.BAD_STATE):
                raise
            if monitor.stop_reason:
                raise RigFault(f"emergency stop ({monitor.stop_reason})") from None
            self._armed = False
            reply, request = self._command_exchange(dt)
        self._update_counters(self._link)
        if reply is None:
            self._step_failed(t)
            return
        self._consecutive_failures = 0
        self.link_ok = True
        self.round_trip = time.perf_counter() - started
        self._round_trips.add(self.round_trip)
        self._take_telemetry(self._decode(Telemetry, reply), request)

    def _command_exchange(self, dt: float) -> tuple[Frame | None, str]:
        """This step's request and its reply: COMMAND (arming first if needed), or, while the
        operator holds the rig, SAFE once and then HEARTBEAT. (reply or None, request name)"""
        attempts = self.retries + 1
        if self.monitor is not None and self.monitor.held:
            if self._armed:
                self._armed = self._exchange(MsgType.SAFE, b"", MsgType.STATUS, attempts) is None
            return self._exchange(MsgType.HEARTBEAT, b"", MsgType.TELEMETRY, attempts), \
                "HEARTBEAT"
        if not self._armed:
            self._armed = self._exchange(MsgType.ARM, b"", MsgType.STATUS, attempts) is not None
            if not self._armed:
                return None, "ARM"
        command = Command.from_si(
            self.v_ref, self.enable, self.direction,
            tuple(getattr(self, f"pulse_rate_{j}") for j in (1, 2, 3)),
            tuple(getattr(self, f"direction_{j}") for j in (1, 2, 3)),
            self._step_index, dt).pack()
        return self._exchange(MsgType.COMMAND, command, MsgType.TELEMETRY, attempts), "COMMAND"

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
        for attempt in range(attempts):
            self._retries += attempt > 0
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
                raise Refused(f"rig refused {msg_type.name}: {_nack_name(nack.code)} (rig "
                              f"{_state_name(nack.state)}, fault_flags = {nack.faults} "
                              f"({fault_names(nack.faults)}){self._lag_note()})", nack.code)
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
                           f"({fault_names(telemetry.faults)}){self._lag_note()}")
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
        self._track_clock(rig_time)
        self.hall_speed_rpm = telemetry.hall_speed_rpm
        self.V_pot_1, self.V_pot_2, self.V_pot_3 = telemetry.v_pots
        self.rig_state = telemetry.state
        self.fault_flags = telemetry.faults
        self.rig_time = rig_time

    def _track_clock(self, rig_time: float) -> None:
        """How far the rig's clock has fallen behind the host's since the first reply [s]
        (real-time rigs only: a lockstep rig's clock is its plant's)."""
        if self.identity is None or self.identity.capabilities & Capability.LOCKSTEP:
            return
        offset = time.perf_counter() - rig_time
        if self._clock_offset is None or offset < self._clock_offset:
            self._clock_offset = offset
        self._clock_lag = offset - self._clock_offset
        self._clock_lag_max = max(self._clock_lag_max or 0.0, self._clock_lag)
        if self._clock_lag > CLOCK_LAG_WARNING and not self._lag_warned:
            self._lag_warned = True
            log.warning("%s: the rig's clock is %.3f s behind the host's: the rig (or a rig "
                        "stub's plant) does not keep real time; its replies are that late",
                        self.port, self._clock_lag)

    def _lag_note(self) -> str:
        """For a fault message: the rig's clock lag, when it is large enough to be the cause."""
        lag = self._clock_lag_max
        if lag is None or lag <= CLOCK_LAG_WARNING:
            return ""
        return (f"; the rig's clock had fallen up to {lag:.3f} s behind the host's: a rig, or "
                "a rig stub's plant, that cannot keep real time (host load) rather than a fault "
                "of the rig's hardware")

    def _publish(self, link: Link | None = None) -> None:
        """A fresh snapshot for the monitor (any thread may read it)."""
        if self.monitor is None:
            return
        link = link or self._link
        rtt = self._round_trips
        monitor = self.monitor
        last = monitor.snapshot()
        final = link is None or link is not self._link
        if final or rtt.count % PERCENTILE_EVERY == 0 or not last.round_trip_p50:
            p50, p99, p999 = rtt.percentiles()
        else:
            p50, p99, p999 = last.round_trip_p50, last.round_trip_p99, last.round_trip_p999
        monitor.publish(LinkSnapshot(
            port=self.port, open=link is not None and link.is_open and link is self._link,
            armed=self._armed, held=monitor.held, stop_requested=monitor.stop_reason,
            rig_state=self.rig_state, fault_flags=self.fault_flags, rig_time=self.rig_time,
            hall_speed_rpm=self.hall_speed_rpm, v_pots=(self.V_pot_1, self.V_pot_2, self.V_pot_3),
            steps=self._step_index, missed_steps=self.link_failed_steps, retries=self._retries,
            round_trip_last=rtt.last, round_trip_mean=rtt.mean, round_trip_std=rtt.std,
            round_trip_min=rtt.min if rtt.count else 0.0, round_trip_max=rtt.max,
            round_trip_p50=p50, round_trip_p99=p99, round_trip_p999=p999,
            rig_clock_lag=self._clock_lag, rig_clock_lag_max=self._clock_lag_max,
            counters=link.counters.as_dict() if link is not None else last.counters,
            published=time.monotonic()))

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


__all__ = ["HardwareProxy", "LinkError", "RigFault", "Refused", "ProtocolError"]
