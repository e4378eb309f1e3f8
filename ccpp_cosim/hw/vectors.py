"""The shared test vectors (``test_vectors.json``): frames of every message type with their
encodings, for the firmware's C code and the Python side to be checked against the same bytes.

``python -m ccpp_cosim.hw.vectors`` rewrites the file from :mod:`ccpp_cosim.hw.protocol`; the
protocol version is in the file, and a change of any byte needs a new protocol version.
"""

from __future__ import annotations

import json
from pathlib import Path

from ccpp_cosim.hw.limits import DT_US, PULSE_RATE_MPPS, V_REF_MV, WATCHDOG_MS
from ccpp_cosim.hw.protocol import (PROTOCOL_VERSION, Command, Counters, Frame, Hello, Identity,
                                    MsgType, Nack, NackCode, Status, Telemetry, cobs_encode,
                                    encode_frame, pack_frame)

VECTORS_FILE = Path(__file__).with_name("test_vectors.json")


def _messages() -> list[tuple[str, Frame, dict]]:
    command = Command(7250, True, -1, (1_500_000, 0, 9_876_543), (1, 0, -1), 123_456, 10_000)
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
          "pulse_rate_mpps": [1_500_000, 0, 9_876_543], "direction_j": [1, 0, -1],
          "step": 123_456, "dt_us": 10_000}),
        ("telemetry", Frame(MsgType.TELEMETRY, 0xFFFF, 0x0100, telemetry.pack()),
         {"state": 2, "faults": 5, "time_us": 4_000_000_123, "hall_centi_rpm": -123_456,
          "v_pot_mv": [0, 2500, 65535]}),
        ("heartbeat", Frame(MsgType.HEARTBEAT, 3, 2), {}),
        ("safe", Frame(MsgType.SAFE, 4, 3), {}),
        ("clear_fault", Frame(MsgType.CLEAR_FAULT, 5, 3), {}),
        ("get_counters", Frame(MsgType.GET_COUNTERS, 6, 4), {}),
        ("counters", Frame(MsgType.COUNTERS, 5, 6, Counters(70_000, 1, 2, 3, 0, 4, 69_999,
                                                              0x01020304).pack()),
         {"frames_received": 70_000, "crc_errors": 1, "framing_errors": 2, "gaps": 3,
          "duplicates": 0, "late": 4, "frames_sent": 69_999, "tx_dropped": 0x01020304}),
        ("nack", Frame(MsgType.NACK, 4, 5, Nack(MsgType.COMMAND, NackCode.BAD_STATE, 3,
                                                0x0001).pack()),
         {"request": int(MsgType.COMMAND), "code": int(NackCode.BAD_STATE), "state": 3,
          "faults": 1}),
    ]


def _limit_cases() -> list[dict]:
    """COMMAND and HELLO payloads at and just past each limit, with the verdict of the table."""
    base = Command(5000, True, 1, (1000, 0, 0), (1, 0, 0), 7, 10_000)
    commands = [("v_ref_mv max", base.__class__(V_REF_MV.max, *_rest(base, 1)), True),
                ("v_ref_mv max+1", base.__class__(V_REF_MV.max + 1, *_rest(base, 1)), False)]
    for j in range(3):
        for rate, ok in ((PULSE_RATE_MPPS.max, True), (PULSE_RATE_MPPS.max + 1, False)):
            rates = tuple(rate if k == j else 0 for k in range(3))
            commands.append((f"pulse_rate_mpps[{j}] = {rate}",
                             Command(5000, True, 1, rates, (1, 0, 0), 7, 10_000), ok))
    for dt, ok in ((0, False), (DT_US.min, True), (DT_US.max, True), (DT_US.max + 1, False),
                   (0xFFFFFFFF, False)):
        commands.append((f"dt_us = {dt}", Command(5000, True, 1, (0, 0, 0), (0, 0, 0), 7, dt), ok))
    for direction, ok in ((0, False), (2, False), (-1, True)):
        commands.append((f"direction = {direction}",
                         Command(5000, True, direction, (0, 0, 0), (0, 0, 0), 7, 10_000), ok))
    commands.append(("direction_j[2] = 2", Command(5000, True, 1, (0, 0, 0), (0, 0, 2), 7, 10), False))
    cases = [{"kind": "command", "name": name, "payload": c.pack().hex(), "valid": ok}
             for name, c, ok in commands]
    for ms in (0, WATCHDOG_MS.min - 1, WATCHDOG_MS.min, WATCHDOG_MS.max, WATCHDOG_MS.max + 1,
               0xFFFF):
        cases.append({"kind": "hello", "name": f"watchdog_ms = {ms}",
                      "payload": Hello(PROTOCOL_VERSION, ms).pack().hex(),
                      "valid": WATCHDOG_MS.min <= ms <= WATCHDOG_MS.max})
    return cases


def _rest(command: Command, skip: int) -> tuple:
    fields = (command.v_ref_mv, command.enable, command.direction, command.pulse_rate_mpps,
              command.direction_j, command.step, command.dt_us)
    return fields[skip:]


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
        "limits": _limit_cases(),
    }


def write(path: Path = VECTORS_FILE) -> Path:
    path.write_text(json.dumps(vectors(), indent=1) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    print(write())
