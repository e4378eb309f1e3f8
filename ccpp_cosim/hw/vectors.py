"""The shared test vectors (``test_vectors.json``): frames of every message type with their
encodings, for the firmware's C code and the Python side to be checked against the same bytes.

``python -m ccpp_cosim.hw.vectors`` rewrites the file from :mod:`ccpp_cosim.hw.protocol`; the
protocol version is in the file, and a change of any byte needs a new protocol version.
"""

from __future__ import annotations

import json
from pathlib import Path

from ccpp_cosim.hw.protocol import (PROTOCOL_VERSION, Command, Frame, Hello, Identity, MsgType,
                                    Nack, NackCode, Status, Telemetry, cobs_encode, encode_frame,
                                    pack_frame)

VECTORS_FILE = Path(__file__).with_name("test_vectors.json")


def _messages() -> list[tuple[str, Frame, dict]]:
    command = Command(7250, True, -1, (1_500_000, 0, 98_765_432), (1, 0, -1), 123_456, 10_000)
    telemetry = Telemetry(2, 0x0005, 4_000_000_123, -123_456, (0, 2500, 65535))
    identity = Identity(PROTOCOL_VERSION, 0, 0, 0x12345678, "ccpp-rig", "fw-1.0")
    return [
        ("hello", Frame(MsgType.HELLO, 1, 0, Hello(PROTOCOL_VERSION, 500).pack()),
         {"version": PROTOCOL_VERSION, "watchdog_ms": 500}),
        ("identity", Frame(MsgType.IDENTITY, 1, 1, identity.pack()),
         {"version": PROTOCOL_VERSION, "state": 0, "capabilities": 0,
          "serial_number": 0x12345678, "rig_id": "ccpp-rig", "firmware": "fw-1.0"}),
        ("arm", Frame(MsgType.ARM, 2, 1), {}),
        ("status", Frame(MsgType.STATUS, 2, 2, Status(1, 0, 65_536).pack()),
         {"state": 1, "faults": 0, "time_us": 65_536}),
        ("command", Frame(MsgType.COMMAND, 0x0100, 0x00FF, command.pack()),
         {"v_ref_mv": 7250, "enable": 1, "direction": -1,
          "pulse_rate_mpps": [1_500_000, 0, 98_765_432], "direction_j": [1, 0, -1],
          "step": 123_456, "dt_us": 10_000}),
        ("telemetry", Frame(MsgType.TELEMETRY, 0xFFFF, 0x0100, telemetry.pack()),
         {"state": 2, "faults": 5, "time_us": 4_000_000_123, "hall_centi_rpm": -123_456,
          "v_pot_mv": [0, 2500, 65535]}),
        ("heartbeat", Frame(MsgType.HEARTBEAT, 3, 2), {}),
        ("safe", Frame(MsgType.SAFE, 4, 3), {}),
        ("clear_fault", Frame(MsgType.CLEAR_FAULT, 5, 3), {}),
        ("nack", Frame(MsgType.NACK, 4, 5, Nack(MsgType.COMMAND, NackCode.BAD_STATE, 3,
                                                0x0001).pack()),
         {"request": int(MsgType.COMMAND), "code": int(NackCode.BAD_STATE), "state": 3,
          "faults": 1}),
    ]


def vectors() -> dict:
    cobs_inputs = [b"", b"\x00", b"\x00\x00", b"\x11\x22\x00\x33", b"\x11\x22\x33\x44",
                   b"\x11\x00\x00\x00", bytes(range(1, 255)), bytes(range(0, 255)),
                   bytes(range(1, 256)), bytes(range(2, 256)) + b"\x00",
                   bytes(range(3, 256)) + b"\x00\x01"]
    return {
        "protocol_version": PROTOCOL_VERSION,
        "crc": {"algorithm": "CRC-16/CCITT-FALSE", "poly": "0x1021", "init": "0xFFFF",
                "check_input_ascii": "123456789", "check": "0x29B1"},
        "cobs": [{"raw": data.hex(), "encoded": cobs_encode(data).hex()} for data in cobs_inputs],
        "frames": [{"name": name, "type": int(frame.type), "seq": frame.seq, "ack": frame.ack,
                    "payload": frame.payload.hex(), "fields": fields,
                    "frame": pack_frame(frame).hex(), "wire": encode_frame(frame).hex()}
                   for name, frame, fields in _messages()],
    }


def write(path: Path = VECTORS_FILE) -> Path:
    path.write_text(json.dumps(vectors(), indent=1) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    print(write())
