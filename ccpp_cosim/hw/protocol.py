"""The rig wire protocol, version 1: frames, COBS, CRC-16 and the message payloads.

A frame on the wire is ``COBS(header + payload + crc) + b"\\x00"`` with

- header: ``type`` u8, ``seq`` u16 (the sender's sequence number), ``ack`` u16 (the sequence number
  of the last frame received from the peer; a reply carries the request's ``seq``);
- crc: CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of header + payload, big-endian;
- all multi-byte fields little-endian.

Physical values travel as fixed-point integers; the scale factors below are the protocol's
quantisation (``PROTOCOL.md`` is the normative text, ``test_vectors.json`` the shared examples).
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

from ccpp_cosim.hw.limits import (DT_US, HALL_CENTI_RPM, PAYLOAD_BYTES, PULSE_RATE_MPPS, V_POT_MV,
                                  V_REF_MV, WATCHDOG_MS)

PROTOCOL_VERSION = 1
HEADER = struct.Struct("<BHH")
CRC_BYTES = 2
MAX_FRAME = HEADER.size + PAYLOAD_BYTES.max + CRC_BYTES  # 250 bytes before COBS

# Quantisation of the physical values on the wire.
V_REF_LSB = 1e-3           # V per count (u16)
PULSE_RATE_LSB = 1e-3      # pulse/s per count (u32)
HALL_RPM_LSB = 1e-2        # rpm per count (i32)
V_POT_LSB = 1e-3           # V per count (u16)
TIME_LSB = 1e-6            # s per count (u32, wraps after 4295 s)
V_REF_MAX = V_REF_MV.max * V_REF_LSB                   # V
PULSE_RATE_MAX = PULSE_RATE_MPPS.max * PULSE_RATE_LSB  # pulse/s
DT_MAX = DT_US.max * TIME_LSB                          # s


class ProtocolError(ValueError):
    """A frame that cannot be decoded: bad COBS, bad CRC, too short, or an unknown payload."""


class CrcError(ProtocolError):
    """The frame decoded but its CRC does not match."""


class MsgType(IntEnum):
    """Message types; host → rig below 0x80, rig → host from 0x80."""

    HELLO = 0x01
    ARM = 0x02
    SAFE = 0x03
    CLEAR_FAULT = 0x04
    COMMAND = 0x05
    HEARTBEAT = 0x06
    GET_COUNTERS = 0x07
    IDENTITY = 0x81
    STATUS = 0x82
    TELEMETRY = 0x83
    NACK = 0x84
    COUNTERS = 0x85


class NackCode(IntEnum):
    BAD_STATE = 1
    BAD_VALUE = 2
    UNKNOWN_TYPE = 3
    BAD_VERSION = 4
    BAD_LENGTH = 5


class FaultFlag(IntFlag):
    """Rig fault flags (u16). The rig sets them; only CLEAR_FAULT resets them."""

    NONE = 0
    WATCHDOG = 0x0001       # no valid frame from the host within the watchdog time
    BAD_COMMAND = 0x0002    # a command value out of range was refused
    HALL_STALL = 0x0004     # motor enabled with a reference but no Hall edge for too long
    POT_RANGE = 0x0008      # a potentiometer reads outside its valid range (end stop, open wire)
    ESTOP = 0x0010          # the hardware emergency stop input is active
    SUPPLY = 0x0020         # supply voltage out of range


class Capability(IntFlag):
    NONE = 0
    LOCKSTEP = 0x01         # plant time advances by the command's dt (emulator), not the wall clock


# ---------------------------------------------------------------- CRC and COBS

def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value of b"123456789" is 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent overhead byte stuffing: no zero byte in the result, at most 1 + len/254 longer."""
    out = bytearray()
    block = bytearray()
    block_was_full = False
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
            block_was_full = False
        else:
            block.append(byte)
            block_was_full = False
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
                block_was_full = True
    if not block_was_full:          # data ending in a full block needs no last code byte
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; ProtocolError on a zero byte or a code past the end."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise ProtocolError("COBS: zero byte inside a frame")
        end = i + code
        if end > n:
            raise ProtocolError(f"COBS: code {code} at offset {i} runs past the end ({n} bytes)")
        block = data[i + 1:end]
        if 0 in block:
            raise ProtocolError("COBS: zero byte inside a frame")
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)


# ---------------------------------------------------------------- frames

@dataclass(frozen=True)
class Frame:
    """One decoded frame: type, the sender's sequence number, the acknowledged one, payload."""

    type: int
    seq: int
    ack: int
    payload: bytes = b""


def pack_frame(frame: Frame) -> bytes:
    """Header + payload + CRC (before COBS)."""
    body = HEADER.pack(frame.type, frame.seq & 0xFFFF, frame.ack & 0xFFFF) + frame.payload
    if len(body) + CRC_BYTES > MAX_FRAME:
        raise ProtocolError(f"frame of {len(body) + CRC_BYTES} bytes exceeds {MAX_FRAME}")
    return body + struct.pack(">H", crc16(body))


def encode_frame(frame: Frame) -> bytes:
    """The bytes on the wire, delimiter included."""
    return cobs_encode(pack_frame(frame)) + b"\x00"


def unpack_frame(raw: bytes) -> Frame:
    """Check the CRC of header + payload + crc and split it."""
    if len(raw) < HEADER.size + CRC_BYTES:
        raise ProtocolError(f"frame of {len(raw)} bytes is shorter than header and CRC")
    if len(raw) > MAX_FRAME:
        raise ProtocolError(f"frame of {len(raw)} bytes exceeds {MAX_FRAME}")
    body, (crc,) = raw[:-CRC_BYTES], struct.unpack(">H", raw[-CRC_BYTES:])
    if crc16(body) != crc:
        raise CrcError(f"CRC {crc:#06x} != computed {crc16(body):#06x}")
    msg_type, seq, ack = HEADER.unpack_from(body)
    return Frame(msg_type, seq, ack, bytes(body[HEADER.size:]))


def decode_frame(encoded: bytes) -> Frame:
    """One COBS-encoded frame without its delimiter → Frame (ProtocolError / CrcError)."""
    return unpack_frame(cobs_decode(encoded))


# ---------------------------------------------------------------- payloads

def _quantise(value: float, lsb: float, low: int, high: int, name: str) -> int:
    count = round(value / lsb)
    if not low <= count <= high:
        raise ProtocolError(f"{name} = {value!r} does not fit the wire range")
    return count


_HELLO = struct.Struct("<BH")
_IDENTITY_HEAD = struct.Struct("<BBBI")
_STATUS = struct.Struct("<BHI")
_COMMAND = struct.Struct("<HBbIIIbbbII")
_TELEMETRY = struct.Struct("<BHIiHHH")
_NACK = struct.Struct("<BBBH")
_COUNTERS = struct.Struct("<8I")


@dataclass(frozen=True)
class Hello:
    """host → rig: the host's protocol version and the watchdog time it asks for [ms]."""

    version: int = PROTOCOL_VERSION
    watchdog_ms: int = 500

    def pack(self) -> bytes:
        return _HELLO.pack(self.version, self.watchdog_ms)

    @classmethod
    def unpack(cls, payload: bytes) -> Hello:
        return cls(*_unpack(_HELLO, payload, "HELLO"))

    def problem(self) -> str | None:
        """None if the rig may accept it, else what is out of range (the limits table)."""
        return WATCHDOG_MS.problem(self.watchdog_ms)


@dataclass(frozen=True)
class Identity:
    """rig → host reply to HELLO: version, state, capabilities, serial number, rig id, firmware."""

    version: int
    state: int
    capabilities: int
    serial_number: int
    rig_id: str
    firmware: str

    def pack(self) -> bytes:
        rig, fw = self.rig_id.encode()[:64], self.firmware.encode()[:64]
        return (_IDENTITY_HEAD.pack(self.version, self.state, self.capabilities, self.serial_number)
                + bytes([len(rig)]) + rig + bytes([len(fw)]) + fw)

    @classmethod
    def unpack(cls, payload: bytes) -> Identity:
        head = _IDENTITY_HEAD.size
        if len(payload) < head + 2:
            raise ProtocolError(f"IDENTITY payload of {len(payload)} bytes is too short")
        version, state, caps, serial = _IDENTITY_HEAD.unpack_from(payload)
        n_rig = payload[head]
        rig = payload[head + 1:head + 1 + n_rig]
        rest = payload[head + 1 + n_rig:]
        if len(rig) != n_rig or not rest or len(rest) != rest[0] + 1:
            raise ProtocolError("IDENTITY payload: string lengths do not match")
        return cls(version, state, caps, serial, rig.decode(errors="replace"),
                   rest[1:].decode(errors="replace"))


@dataclass(frozen=True)
class Status:
    """rig → host reply to ARM, SAFE, CLEAR_FAULT: state, fault flags, rig time [µs]."""

    state: int
    faults: int
    time_us: int

    def pack(self) -> bytes:
        return _STATUS.pack(self.state, self.faults, self.time_us & 0xFFFFFFFF)

    @classmethod
    def unpack(cls, payload: bytes) -> Status:
        return cls(*_unpack(_STATUS, payload, "STATUS"))


@dataclass(frozen=True)
class Command:
    """host → rig: the plant inputs held over the next step, in wire counts.

    ``step`` is the host's step index (a repeated index is a retry: the rig applies the same
    values and, in lockstep, does not advance again); ``dt_us`` the host's step [µs].
    """

    v_ref_mv: int
    enable: bool
    direction: int
    pulse_rate_mpps: tuple[int, int, int]
    direction_j: tuple[int, int, int]
    step: int
    dt_us: int

    @classmethod
    def from_si(cls, v_ref: float, enable: bool, direction: int,
                pulse_rates: tuple[float, float, float], directions: tuple[int, int, int],
                step: int, dt: float) -> Command:
        rates = tuple(_quantise(r, PULSE_RATE_LSB, PULSE_RATE_MPPS.min, PULSE_RATE_MPPS.max,
                                f"pulse_rate_{j + 1}") for j, r in enumerate(pulse_rates))
        return cls(_quantise(v_ref, V_REF_LSB, V_REF_MV.min, V_REF_MV.max, "v_ref"),
                   bool(enable), int(direction), rates, tuple(int(d) for d in directions),
                   step & 0xFFFFFFFF, _quantise(dt, TIME_LSB, DT_US.min, DT_US.max, "dt"))

    def problem(self) -> str | None:
        """None if the rig may apply it, else the first value out of range (limits table)."""
        problems = [V_REF_MV.problem(self.v_ref_mv),
                    None if self.direction in (1, -1) else f"direction = {self.direction} not +1/-1",
                    *(PULSE_RATE_MPPS.problem(r, f"pulse_rate_mpps[{j}]")
                      for j, r in enumerate(self.pulse_rate_mpps)),
                    *(None if d in (-1, 0, 1) else f"direction_j[{j}] = {d} not +1/-1/0"
                      for j, d in enumerate(self.direction_j)),
                    DT_US.problem(self.dt_us)]
        return next((p for p in problems if p), None)

    @property
    def v_ref(self) -> float:
        return self.v_ref_mv * V_REF_LSB

    @property
    def pulse_rates(self) -> tuple[float, float, float]:
        return tuple(r * PULSE_RATE_LSB for r in self.pulse_rate_mpps)

    @property
    def dt(self) -> float:
        return self.dt_us * TIME_LSB

    def pack(self) -> bytes:
        return _COMMAND.pack(self.v_ref_mv, 1 if self.enable else 0, self.direction,
                             *self.pulse_rate_mpps, *self.direction_j, self.step, self.dt_us)

    @classmethod
    def unpack(cls, payload: bytes) -> Command:
        v, flags, d, r1, r2, r3, d1, d2, d3, step, dt = _unpack(_COMMAND, payload, "COMMAND")
        return cls(v, bool(flags & 1), d, (r1, r2, r3), (d1, d2, d3), step, dt)


@dataclass(frozen=True)
class Telemetry:
    """rig → host reply to COMMAND: state, faults, rig time [µs], Hall speed [0.01 rpm],
    potentiometers [mV]."""

    state: int
    faults: int
    time_us: int
    hall_centi_rpm: int
    v_pot_mv: tuple[int, int, int]

    @classmethod
    def from_si(cls, state: int, faults: int, time: float, hall_speed_rpm: float,
                v_pots: tuple[float, float, float]) -> Telemetry:
        pots = tuple(min(max(round(v / V_POT_LSB), 0), 0xFFFF) for v in v_pots)
        hall = min(max(round(hall_speed_rpm / HALL_RPM_LSB), -2**31), 2**31 - 1)
        return cls(state, faults, round(time / TIME_LSB) & 0xFFFFFFFF, hall, pots)

    @property
    def hall_speed_rpm(self) -> float:
        return self.hall_centi_rpm * HALL_RPM_LSB

    @property
    def v_pots(self) -> tuple[float, float, float]:
        return tuple(v * V_POT_LSB for v in self.v_pot_mv)

    def pack(self) -> bytes:
        return _TELEMETRY.pack(self.state, self.faults, self.time_us & 0xFFFFFFFF,
                               self.hall_centi_rpm, *self.v_pot_mv)

    @classmethod
    def unpack(cls, payload: bytes) -> Telemetry:
        state, faults, t, hall, p1, p2, p3 = _unpack(_TELEMETRY, payload, "TELEMETRY")
        return cls(state, faults, t, hall, (p1, p2, p3))

    def problem(self) -> str | None:
        """None if the sensor values are in the limits table's ranges, else the first one out."""
        problems = [HALL_CENTI_RPM.problem(self.hall_centi_rpm),
                    *(V_POT_MV.problem(v, f"v_pot_mv[{j}]") for j, v in enumerate(self.v_pot_mv))]
        return next((p for p in problems if p), None)


@dataclass(frozen=True)
class Nack:
    """rig → host: the request refused, why (:class:`NackCode`), the rig's state and faults."""

    request: int
    code: int
    state: int = 0
    faults: int = 0

    def pack(self) -> bytes:
        return _NACK.pack(self.request, self.code, self.state, self.faults)

    @classmethod
    def unpack(cls, payload: bytes) -> Nack:
        return cls(*_unpack(_NACK, payload, "NACK"))


@dataclass(frozen=True)
class Counters:
    """rig → host reply to GET_COUNTERS: what the rig's end of the link saw since boot (u32
    each, wrapping): valid frames received, CRC errors, framing errors (bad COBS, too short, too
    long), sequence gaps, duplicates, late frames, frames sent, frames dropped unsent."""

    frames_received: int
    crc_errors: int
    framing_errors: int
    gaps: int
    duplicates: int
    late: int
    frames_sent: int
    tx_dropped: int

    def pack(self) -> bytes:
        return _COUNTERS.pack(*(v & 0xFFFFFFFF for v in (
            self.frames_received, self.crc_errors, self.framing_errors, self.gaps,
            self.duplicates, self.late, self.frames_sent, self.tx_dropped)))

    @classmethod
    def unpack(cls, payload: bytes) -> Counters:
        return cls(*_unpack(_COUNTERS, payload, "COUNTERS"))


def _unpack(layout: struct.Struct, payload: bytes, name: str) -> tuple:
    if len(payload) != layout.size:
        raise ProtocolError(f"{name} payload of {len(payload)} bytes, expected {layout.size}")
    return layout.unpack(payload)
