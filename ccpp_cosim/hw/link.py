"""The host end of the rig link: pyserial transport, framing with resync, sequence numbers,
counters.

``port`` is a device path (``/dev/ttyUSB0``, a pty slave) or any pyserial URL
(``socket://127.0.0.1:5760``, ``spy://...``). Every anomaly is counted in :class:`LinkCounters`;
nothing is silently held: a request
that gets no valid reply in time returns ``None`` and counts a timeout.

A pty ignores the baud rate. The rig emulator (``baudrate`` option) models the wire time of both
directions on its side; ``emulate_wire_time`` instead makes this end wait each frame's UART time
(10 bits per byte, 8N1) before writing it, for a peer that does not model it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import serial

from ccpp_cosim.hw.protocol import (MAX_FRAME, CrcError, Frame, MsgType, ProtocolError,
                                    decode_frame, encode_frame)

BITS_PER_BYTE = 10           # start + 8 data + stop
POLL = 0.002                 # s, longest a read blocks before the deadline is checked again


class LinkClosed(ConnectionError):
    """The port is gone (device unplugged, pty closed, TCP peer closed) or cannot be opened."""


def wire_time(n_bytes: int, baudrate: int) -> float:
    """Time to shift ``n_bytes`` through a UART at ``baudrate`` [s]."""
    return n_bytes * BITS_PER_BYTE / baudrate


@dataclass
class LinkCounters:
    """What one end of the link saw. All counts since the link was opened."""

    frames_sent: int = 0
    frames_received: int = 0   # valid frames (CRC good), duplicates and late ones included
    crc_errors: int = 0        # decoded but the CRC did not match
    framing_errors: int = 0    # bad COBS, too short, too long without a delimiter
    gaps: int = 0              # sequence numbers skipped by the peer (frames lost)
    duplicates: int = 0        # a sequence number seen twice in a row
    late: int = 0              # a sequence number older than the newest one seen
    stale: int = 0             # valid frames that were not the reply awaited (dropped)
    timeouts: int = 0          # requests with no valid reply in time
    nacks: int = 0             # requests the peer refused

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    @property
    def corrupt(self) -> int:
        return self.crc_errors + self.framing_errors


class FrameDecoder:
    """Split a byte stream at 0x00 delimiters and decode each frame; resynchronise after garbage."""

    def __init__(self, counters: LinkCounters) -> None:
        self.counters = counters
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[Frame]:
        frames = []
        self._buffer += data
        while True:
            end = self._buffer.find(0)
            if end < 0:
                break
            chunk = bytes(self._buffer[:end])
            del self._buffer[:end + 1]
            if not chunk:
                continue                     # idle delimiters are allowed
            try:
                frames.append(decode_frame(chunk))
            except CrcError:
                self.counters.crc_errors += 1
            except ProtocolError:
                self.counters.framing_errors += 1
        if len(self._buffer) > 2 * MAX_FRAME:     # garbage with no delimiter: drop it
            self._buffer.clear()
            self.counters.framing_errors += 1
        return frames

    def reset(self) -> None:
        self._buffer.clear()


class SequenceTracker:
    """Classify the peer's 16-bit sequence numbers: new, duplicate or late; count gaps."""

    def __init__(self, counters: LinkCounters) -> None:
        self.counters = counters
        self.last: int | None = None

    def observe(self, seq: int) -> str:
        if self.last is None:
            self.last = seq
            return "new"
        diff = (seq - self.last) & 0xFFFF
        if diff == 0:
            self.counters.duplicates += 1
            return "duplicate"
        if diff >= 0x8000:
            self.counters.late += 1
            return "late"
        self.counters.gaps += diff - 1
        self.last = seq
        return "new"


class Link:
    """A framed, sequenced connection to the rig over pyserial.

    One thread reads (the stepping thread: :meth:`receive`, :meth:`request`); :meth:`send` may
    also be called from other threads (an operator's emergency stop): frames are written whole
    and numbered in the order written.
    """

    def __init__(self, port: str, baudrate: int = 115200, emulate_wire_time: bool = False) -> None:
        self.port = port
        self.baudrate = int(baudrate)
        self.emulate_wire_time = emulate_wire_time
        self.counters = LinkCounters()
        self._decoder = FrameDecoder(self.counters)
        self._rx_seq = SequenceTracker(self.counters)
        self._tx_seq = 0
        self._pending: list[Frame] = []
        self._write_lock = threading.Lock()
        try:
            self._serial = serial.serial_for_url(port, baudrate=self.baudrate, timeout=POLL,
                                                 write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as error:
            raise LinkClosed(f"cannot open {port!r}: {error}") from error
        self._open = True
        self._closed_why = ""

    @property
    def is_open(self) -> bool:
        return self._open

    def health(self) -> str:
        """What went wrong on the link, for a message: the port closed, or its error counts."""
        if not self._open:
            return f"port closed ({self._closed_why})" if self._closed_why else "port closed"
        c = self.counters
        return (f"timeouts {c.timeouts}, CRC errors {c.crc_errors}, framing errors "
                f"{c.framing_errors}")

    def close(self) -> None:
        if self._open:
            self._open = False
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ sending and receiving

    def send(self, msg_type: int, payload: bytes = b"") -> int:
        """Send one frame; returns its sequence number."""
        with self._write_lock:
            if not self._open:
                raise LinkClosed(f"{self.port}: link is closed")
            self._tx_seq = seq = (self._tx_seq + 1) & 0xFFFF
            ack = self._rx_seq.last if self._rx_seq.last is not None else 0
            data = encode_frame(Frame(msg_type, seq, ack, payload))
            if self.emulate_wire_time:
                time.sleep(wire_time(len(data), self.baudrate))
            try:
                self._serial.write(data)
            except (serial.SerialException, OSError) as error:
                self._closed_why = f"write failed: {error}"
                self.close()
                raise LinkClosed(f"{self.port}: write failed: {error}") from error
            self.counters.frames_sent += 1
        return seq

    def _read_available(self, timeout: float) -> None:
        """Read what arrives within ``timeout`` (at most one poll) into the pending frames."""
        try:
            wait = min(timeout, POLL)
            if wait != self._serial.timeout:      # setting it reconfigures a real port
                self._serial.timeout = wait
            data = self._serial.read(1)
            if data:
                waiting = self._serial.in_waiting
                if waiting:
                    data += self._serial.read(waiting)
        except (serial.SerialException, OSError) as error:
            self.close()
            self._closed_why = f"read failed: {error}"
            raise LinkClosed(f"{self.port}: read failed: {error}") from error
        for frame in self._decoder.feed(data):
            self.counters.frames_received += 1
            if self._rx_seq.observe(frame.seq) == "new":
                self._pending.append(frame)

    def receive(self, deadline: float) -> Frame | None:
        """The next new frame from the peer, or None at ``deadline`` (a perf_counter time)."""
        while not self._pending:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return None
            if not self._open:
                raise LinkClosed(f"{self.port}: link is closed")
            self._read_available(remaining)
        return self._pending.pop(0)

    def request(self, msg_type: int, payload: bytes, expect: Iterable[int],
                timeout: float) -> Frame | None:
        """Send a request and wait for its reply (a frame of a type in ``expect`` or a NACK that
        acknowledges it). Other frames are counted as stale and dropped. None on timeout."""
        expected = set(expect)
        seq = self.send(msg_type, payload)
        deadline = time.perf_counter() + timeout
        while True:
            frame = self.receive(deadline)
            if frame is None:
                self.counters.timeouts += 1
                return None
            if frame.ack == seq and (frame.type in expected or frame.type == MsgType.NACK):
                if frame.type == MsgType.NACK:
                    self.counters.nacks += 1
                return frame
            self.counters.stale += 1

    def drain(self) -> None:
        """Drop frames already received and bytes waiting (before a fresh handshake)."""
        self._pending.clear()
        self._decoder.reset()
        try:
            self._serial.reset_input_buffer()
        except (serial.SerialException, OSError, AttributeError):
            pass
