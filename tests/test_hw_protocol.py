"""Rig protocol: CRC and COBS against published values, frames, the shared test vectors, the
firmware's C code compiled against those vectors, framing resync and sequence tracking."""

from __future__ import annotations

import binascii
import json
import random
import shutil
import subprocess
from pathlib import Path

import pytest

from ccpp_cosim.hw.link import FrameDecoder, LinkCounters, SequenceTracker
from ccpp_cosim.hw.protocol import (PROTOCOL_VERSION, Command, Counters, CrcError, Frame, Hello,
                                    Identity, MsgType, Nack, ProtocolError, Status, Telemetry,
                                    cobs_decode, cobs_encode, crc16, decode_frame, encode_frame)
from ccpp_cosim.hw.proxy import _unwrap_time
from ccpp_cosim.hw.vectors import VECTORS_FILE, vectors

REPO = Path(__file__).resolve().parents[1]
FIRMWARE = REPO / "firmware"


def test_crc_is_ccitt_false_check_value() -> None:
    assert crc16(b"123456789") == 0x29B1          # the catalogue's check value


# The examples of Cheshire & Baker's COBS as listed in the usual references (Wikipedia "COBS").
COBS_PUBLISHED = [
    ("00", "0101"),
    ("0000", "010101"),
    ("11220033", "0311220233"),
    ("11223344", "0511223344"),
    ("11000000", "0211010101"),
    (bytes(range(1, 255)).hex(), "ff" + bytes(range(1, 255)).hex()),
    (bytes(range(0, 255)).hex(), "01ff" + bytes(range(1, 255)).hex()),
    (bytes(range(1, 256)).hex(), "ff" + bytes(range(1, 255)).hex() + "02ff"),
    (bytes(range(2, 256)).hex() + "00", "ff" + bytes(range(2, 256)).hex() + "0101"),
    (bytes(range(3, 256)).hex() + "0001", "fe" + bytes(range(3, 256)).hex() + "0201"),
]


@pytest.mark.parametrize("raw, encoded", COBS_PUBLISHED)
def test_cobs_matches_published_examples(raw: str, encoded: str) -> None:
    assert cobs_encode(bytes.fromhex(raw)).hex() == encoded
    assert cobs_decode(bytes.fromhex(encoded)).hex() == raw


def test_cobs_round_trip_has_no_zero_and_bounded_overhead() -> None:
    rng = random.Random(7)
    for n in list(range(0, 600, 7)) + [253, 254, 255, 508, 509]:
        data = bytes(rng.choice([0, 0, rng.randrange(256)]) for _ in range(n))
        encoded = cobs_encode(data)
        assert 0 not in encoded
        assert len(encoded) <= len(data) + 1 + len(data) // 254
        assert cobs_decode(encoded) == data


def test_frame_layout_by_hand() -> None:
    body = bytes([MsgType.HEARTBEAT, 0x03, 0x00, 0x02, 0x00])     # type, seq 3, ack 2 (LE)
    crc = binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "big")
    assert 0 not in crc
    wire = bytes([0x03, 0x06, 0x03, 0x02, 0x02, 0x03]) + crc + b"\x00"
    assert encode_frame(Frame(MsgType.HEARTBEAT, 3, 2)) == wire
    assert decode_frame(wire[:-1]) == Frame(MsgType.HEARTBEAT, 3, 2, b"")


def test_every_single_bit_flip_of_a_frame_is_rejected() -> None:
    command = Command.from_si(7.25, True, -1, (1500.0, 0.0, 12.5), (1, 0, -1), 42, 0.01)
    wire = encode_frame(Frame(MsgType.COMMAND, 77, 76, command.pack()))[:-1]
    for index in range(len(wire)):
        for bit in range(8):
            damaged = bytearray(wire)
            damaged[index] ^= 1 << bit
            with pytest.raises(ProtocolError):
                decode_frame(bytes(damaged))


def test_payload_quantisation_and_ranges() -> None:
    command = Command.from_si(3.3334, True, 1, (0.0004, 100.0006, 9_999.9994), (0, 1, -1), 5,
                              0.002)
    assert command.v_ref_mv == 3333 and command.v_ref == pytest.approx(3.333)
    assert command.pulse_rate_mpps == (0, 100_001, 9_999_999)
    with pytest.raises(ProtocolError, match="pulse_rate_3"):     # the firmware's 10 000 pulse/s
        Command.from_si(1.0, True, 1, (0, 0, 10_000.001), (0, 0, 1), 1, 0.01)
    with pytest.raises(ProtocolError, match="dt"):               # 1 us .. 1 s
        Command.from_si(1.0, True, 1, (0, 0, 0), (0, 0, 0), 1, 1.000001)
    assert command.dt_us == 2000
    assert Command.unpack(command.pack()) == command
    with pytest.raises(ProtocolError, match="v_ref"):
        Command.from_si(10.0006, True, 1, (0, 0, 0), (0, 0, 0), 1, 0.01)
    with pytest.raises(ProtocolError, match="pulse_rate_2"):
        Command.from_si(1.0, True, 1, (0, -1.0, 0), (0, 0, 0), 1, 0.01)
    telemetry = Telemetry.from_si(2, 0, 1.5, -1234.567, (0.0, 2.4996, 99.0))
    assert telemetry.hall_centi_rpm == -123457
    assert telemetry.v_pot_mv == (0, 2500, 65535)                  # saturates, never wraps
    assert Telemetry.unpack(telemetry.pack()) == telemetry
    with pytest.raises(ProtocolError, match="TELEMETRY"):
        Telemetry.unpack(telemetry.pack()[:-1])


def test_rig_time_unwraps_the_32_bit_counter() -> None:
    wrap = 2 ** 32 * 1e-6
    assert _unwrap_time(0.0, 1_000_000) == pytest.approx(1.0)
    assert _unwrap_time(wrap - 0.01, 5_000) == pytest.approx(wrap + 0.005)
    assert _unwrap_time(3 * wrap + 1.0, 1_100_000) == pytest.approx(3 * wrap + 1.1)


# ---------------------------------------------------------------- shared vectors

def test_vector_file_is_the_current_protocol() -> None:
    stored = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))
    assert stored["protocol_version"] == PROTOCOL_VERSION
    assert stored == vectors(), "protocol bytes changed: bump PROTOCOL_VERSION, rewrite vectors"


def test_vectors_decode_to_their_stated_fields() -> None:
    stored = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))
    assert int(stored["crc"]["check"], 16) == crc16(stored["crc"]["check_input_ascii"].encode())
    for vector in stored["frames"]:
        frame = decode_frame(bytes.fromhex(vector["wire"])[:-1])
        assert (frame.type, frame.seq, frame.ack) == (vector["type"], vector["seq"], vector["ack"])
        fields = vector["fields"]
        name = vector["name"]
        if name == "command":
            command = Command.unpack(frame.payload)
            assert (command.v_ref_mv, command.enable, command.direction) == (
                fields["v_ref_mv"], bool(fields["enable"]), fields["direction"])
            assert list(command.pulse_rate_mpps) == fields["pulse_rate_mpps"]
            assert list(command.direction_j) == fields["direction_j"]
            assert (command.step, command.dt_us) == (fields["step"], fields["dt_us"])
        elif name == "telemetry":
            telemetry = Telemetry.unpack(frame.payload)
            assert (telemetry.state, telemetry.faults, telemetry.time_us,
                    telemetry.hall_centi_rpm) == (fields["state"], fields["faults"],
                                                  fields["time_us"], fields["hall_centi_rpm"])
            assert list(telemetry.v_pot_mv) == fields["v_pot_mv"]
        elif name == "identity":
            identity = Identity.unpack(frame.payload)
            assert (identity.rig_id, identity.firmware, identity.serial_number) == (
                fields["rig_id"], fields["firmware"], fields["serial_number"])
        elif name == "status":
            assert Status.unpack(frame.payload) == Status(**fields)
        elif name == "nack":
            assert Nack.unpack(frame.payload) == Nack(**fields)
        elif name == "counters":
            assert Counters.unpack(frame.payload) == Counters(**fields)


def test_limit_vectors_agree_with_the_codec() -> None:
    stored = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))
    assert {case["valid"] for case in stored["limits"]} == {True, False}
    for case in stored["limits"]:
        payload = bytes.fromhex(case["payload"])
        message = Command.unpack(payload) if case["kind"] == "command" else Hello.unpack(payload)
        assert (message.problem() is None) == case["valid"], case["name"]


def test_a_frame_longer_than_the_limit_is_a_framing_error() -> None:
    counters = LinkCounters()
    long = cobs_encode(bytes([MsgType.HEARTBEAT, 1, 0, 0, 0]) + bytes(400) + b"\x00\x00") + b"\x00"
    assert FrameDecoder(counters).feed(long) == []
    assert counters.framing_errors == 1


def _harness_lines(stored: dict) -> list[str]:
    hexed = lambda s: s or "-"        # noqa: E731
    lines = [f"crc {stored['crc']['check_input_ascii'].encode().hex()} "
             f"{int(stored['crc']['check'], 16):x}"]
    lines += [f"cobs {hexed(c['raw'])} {c['encoded']}" for c in stored["cobs"]]
    for v in stored["frames"]:
        lines.append(f"frame {v['type']} {v['seq']} {v['ack']} {hexed(v['payload'])} "
                     f"{v['frame']} {v['wire']}")
        f = v["fields"]
        if v["name"] == "command":
            numbers = [f["v_ref_mv"], f["enable"], f["direction"], *f["pulse_rate_mpps"],
                       *f["direction_j"], f["step"], f["dt_us"]]
        elif v["name"] == "telemetry":
            numbers = [f["state"], f["faults"], f["time_us"], f["hall_centi_rpm"], *f["v_pot_mv"]]
        elif v["name"] == "status":
            numbers = [f["state"], f["faults"], f["time_us"]]
        elif v["name"] == "nack":
            numbers = [f["request"], f["code"], f["state"], f["faults"]]
        elif v["name"] == "identity":
            numbers = [f["state"], f["capabilities"], f["serial_number"], f["rig_id"],
                       f["firmware"]]
        elif v["name"] == "counters":
            numbers = [f["frames_received"], f["crc_errors"], f["framing_errors"], f["gaps"],
                       f["duplicates"], f["late"], f["frames_sent"], f["tx_dropped"]]
        else:
            continue
        lines.append(f"{v['name']} {v['payload']} " + " ".join(str(n) for n in numbers))
    lines += [f"valid_{case['kind']} {case['payload']} {int(case['valid'])}"
              for case in stored["limits"]]
    return lines


def test_firmware_c_code_agrees_with_the_vectors(tmp_path: Path) -> None:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no gcc")
    binary = tmp_path / "vector_check"
    subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-o", str(binary),
                    str(FIRMWARE / "test" / "vector_check.c"),
                    str(FIRMWARE / "ccpp_rig" / "rig_protocol.c")], check=True, timeout=60)
    stored = json.loads(VECTORS_FILE.read_text(encoding="utf-8"))
    lines = _harness_lines(stored)
    result = subprocess.run([str(binary)], input="\n".join(lines) + "\n", text=True,
                            capture_output=True, timeout=30)
    assert result.returncode == 0, result.stdout
    n_frames, n_cobs = len(stored["frames"]), len(stored["cobs"])
    n_fields = sum(v["name"] in ("command", "telemetry", "status", "nack", "identity",
                                 "counters")
                   for v in stored["frames"])
    n_limits = len(stored["limits"])
    assert result.stdout.strip() == f"ok {1 + 2 * n_cobs + 4 * n_frames + n_fields + n_limits}"
    telemetry = next(line.split() for line in lines if line.startswith("telemetry"))
    telemetry[2] = "3"                               # a state the payload does not hold
    bad = lines[:1] + [" ".join(telemetry)]
    result = subprocess.run([str(binary)], input="\n".join(bad) + "\n", text=True,
                            capture_output=True, timeout=30)
    assert result.returncode == 1                    # the harness can fail


# ---------------------------------------------------------------- framing and sequence

def test_decoder_resynchronises_after_garbage_and_counts_it() -> None:
    counters = LinkCounters()
    decoder = FrameDecoder(counters)
    good = [encode_frame(Frame(MsgType.STATUS, k, 0, Status(0, 0, k).pack())) for k in (1, 2, 3)]
    stream = (b"\x00\x00" + bytes([0x55, 0x13, 0xFE]) + b"\x00" + good[0]
              + bytes([7, 1, 2]) + good[1][:-1] + b"\x00" + good[2])
    frames = []
    for byte in stream:                             # one byte at a time, as a UART delivers
        frames += decoder.feed(bytes([byte]))
    assert [f.seq for f in frames] == [1, 3]        # frame 2 was spoiled by the garbage prefix
    assert counters.corrupt == 2
    assert decoder.feed(bytes(range(1, 256)) * 3) == []     # no delimiter in 765 bytes
    assert counters.corrupt == 3
    with pytest.raises(CrcError):
        decode_frame(good[0][:-2] + bytes([good[0][-2] ^ 0x10]))


def test_sequence_tracker_counts_gaps_duplicates_late_across_the_wrap() -> None:
    counters = LinkCounters()
    tracker = SequenceTracker(counters)
    seen = [tracker.observe(s) for s in (65533, 65534, 65534, 1, 0, 2, 5)]
    assert seen == ["new", "new", "duplicate", "new", "late", "new", "new"]
    assert (counters.gaps, counters.duplicates, counters.late) == (2 + 2, 1, 1)
