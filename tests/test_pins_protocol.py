"""Pins of the rig protocol codec against its normative text, ``ccpp_cosim/hw/PROTOCOL.md``:
the frame-size limit at its boundary, field widths and ranges, exact payload lengths, the SI
views of the wire counts, and the numbering of types, codes and flags. Each pin kills mutants
that survived ``scripts/mutation_run.py protocol`` (docs/mutation.md)."""

from __future__ import annotations

import re
from dataclasses import FrozenInstanceError
from pathlib import Path

import pytest

from ccpp_cosim.hw import protocol
from ccpp_cosim.hw.protocol import (Capability, Command, FaultFlag, Frame, Identity, MsgType,
                                    Nack, NackCode, ProtocolError, Status, Telemetry,
                                    decode_frame, encode_frame, pack_frame)

SPEC = (Path(protocol.__file__).parent / "PROTOCOL.md").read_text(encoding="utf-8")


def spec_paragraph(start: str) -> str:
    """The paragraph of PROTOCOL.md that begins with ``start``."""
    begin = SPEC.index(start)
    end = SPEC.find("\n\n", begin)
    return SPEC[begin:end]


def test_frame_of_the_spec_maximum_round_trips_and_one_byte_more_is_refused() -> None:
    maximum = int(re.search(r"Maximum frame \(before COBS\): (\d+) bytes", SPEC).group(1))
    header_and_crc = 1 + 2 + 2 + 2                       # type u8, seq u16, ack u16, crc u16
    payload = bytes(range(1, 256))[:maximum - header_and_crc]
    frame = Frame(MsgType.COMMAND, 7, 9, payload)
    assert len(pack_frame(frame)) == maximum
    assert decode_frame(encode_frame(frame)[:-1]) == frame
    for extra in (1, 50):                               # the message names the size it got
        too_long = Frame(MsgType.COMMAND, 7, 9, payload + b"\x01" * extra)
        with pytest.raises(ProtocolError, match=rf"frame of {maximum + extra} bytes exceeds {maximum}"):
            pack_frame(too_long)


def test_identity_strings_are_cut_at_the_spec_64_bytes() -> None:
    limit = int(re.search(r"rig_id \(len u8 \+ UTF-8 ≤ (\d+)\)", SPEC).group(1))
    identity = Identity(1, 0, 1, 42, "r" * (limit + 6), "f" * (limit + 3))
    back = Identity.unpack(identity.pack())
    assert (back.rig_id, back.firmware) == ("r" * limit, "f" * limit)
    exact = Identity(1, 0, 1, 42, "r" * limit, "f" * limit)
    assert Identity.unpack(exact.pack()) == exact


@pytest.mark.parametrize("cut", range(0, 9))
def test_identity_payload_too_short_or_inconsistent_is_a_protocol_error(cut: int) -> None:
    payload = Identity(1, 2, 1, 7, "rig", "fw1").pack()
    with pytest.raises(ProtocolError):
        Identity.unpack(payload[:cut])


def test_identity_with_a_firmware_length_byte_past_the_end_is_refused() -> None:
    payload = bytearray(Identity(1, 2, 1, 7, "rig", "fw1").pack())
    payload[-4] += 1                                     # claims 4 firmware bytes, 3 follow
    with pytest.raises(ProtocolError, match="string lengths"):
        Identity.unpack(bytes(payload))


def spec_range(field: str) -> tuple[int, int]:
    """(min, max) wire counts of a COMMAND field from PROTOCOL.md: its limits table
    (``| `field` | min | max | …``) or, in the spec's earlier form, the field's prose range."""
    row = re.search(rf"^\| `{field}` \| (-?\d+) \| (-?\d+) \|", SPEC, re.MULTILINE)
    if row:
        return int(row.group(1)), int(row.group(2))
    prose = re.search(rf"`{field} u\d+(?: × 3)?` \((-?[\d ]+)–([\d ]+)\)", SPEC)
    return int(prose.group(1).replace(" ", "")), int(prose.group(2).replace(" ", ""))


def test_command_accepts_the_spec_full_scale_and_refuses_beyond() -> None:
    v_top = spec_range("v_ref_mv")[1]
    rate_top = spec_range("pulse_rate_mpps")[1]
    rate = rate_top * 1e-3                               # pulse/s at 0.001 pulse/s per count
    top = Command.from_si(v_top * 1e-3, True, 1, (rate, 0.0, rate), (1, 0, -1), 1, 1e-6)
    assert top.v_ref_mv == v_top and top.pulse_rate_mpps == (rate_top, 0, rate_top)
    assert top.dt_us == 1
    with pytest.raises(ProtocolError, match="pulse_rate_3"):
        Command.from_si(1.0, True, 1, (0.0, 0.0, rate + 0.001), (0, 0, 0), 1, 0.01)
    with pytest.raises(ProtocolError, match="dt"):
        Command.from_si(1.0, True, 1, (0.0, 0.0, 0.0), (0, 0, 0), 1, 0.0)


def test_command_round_trip_keeps_every_field_and_its_si_value() -> None:
    rates = (1.5, 0.0, spec_range("pulse_rate_mpps")[1] * 1e-3 - 0.001)
    command = Command.from_si(3.217, False, -1, rates, (1, -1, 0), 2**32 + 3, 0.0025)
    back = Command.unpack(command.pack())
    assert back == command
    assert back.enable is False and back.direction == -1
    assert back.step == 3                                # u32 on the wire: the index mod 2^32
    assert back.v_ref == pytest.approx(3.217, abs=1e-12)
    assert back.pulse_rates == pytest.approx(rates, abs=1e-9)
    assert back.dt == pytest.approx(0.0025, abs=1e-15)
    on = Command.from_si(0.0, True, 1, (0, 0, 0), (0, 0, 0), 0, 1e-3).pack()
    assert Command.unpack(on).enable is True
    reserved = bytearray(on)
    reserved[2] = 0b10                                   # flags u8: bit 0 enable, the rest reserved
    assert Command.unpack(bytes(reserved)).enable is False


def test_telemetry_si_views_and_saturation_at_the_field_widths() -> None:
    telemetry = Telemetry.unpack(Telemetry.from_si(2, 0, 0.75, 1234.56, (1.234, 0.0, 70.0)).pack())
    assert telemetry.hall_speed_rpm == pytest.approx(1234.56, abs=1e-9)
    assert telemetry.v_pots == pytest.approx((1.234, 0.0, 65.535), abs=1e-12)
    assert telemetry.time_us == 750_000
    for rpm, counts in ((1e9, 2**31 - 1), (-1e9, -2**31)):       # i32 hall_centi_rpm
        wide = Telemetry.unpack(Telemetry.from_si(2, 0, 0.0, rpm, (0.0, 0.0, 0.0)).pack())
        assert wide.hall_centi_rpm == counts


@pytest.mark.parametrize("message", [
    Command.from_si(1.0, True, 1, (1.0, 2.0, 3.0), (1, 1, 1), 4, 0.002),
    Telemetry.from_si(1, 0, 0.1, 10.0, (1.0, 2.0, 3.0)),
    Status(1, 0, 5), Nack(MsgType.COMMAND, NackCode.BAD_VALUE, 3, 2),
], ids=lambda message: type(message).__name__)
def test_a_payload_one_byte_long_or_short_is_refused(message) -> None:
    payload = message.pack()
    assert type(message).unpack(payload) == message
    for wrong in (payload + b"\x00", payload[:-1]):
        with pytest.raises(ProtocolError, match=f"payload of {len(wrong)} bytes, expected {len(payload)}"):
            type(message).unpack(wrong)


def test_codes_and_flags_are_numbered_as_the_spec_says() -> None:
    nack = dict((name, int(code)) for code, name in
                re.findall(r"(\d) ([A-Z_]{4,})", spec_paragraph("NACK codes:")))
    assert nack == {code.name: code.value for code in NackCode if code.value}
    faults = dict((name, int(value, 16)) for value, name in
                  re.findall(r"0x([0-9A-F]{4}) ([A-Z_]+)", spec_paragraph("Fault flags")))
    assert faults == {flag.name: flag.value for flag in FaultFlag if flag.value}
    assert "bit 0 LOCKSTEP" in spec_paragraph("Capabilities") and Capability.LOCKSTEP == 1 << 0
    types = dict((name, int(value, 16)) for value, name in
                 re.findall(r"^\| 0x([0-9a-f]{2}) \| ([A-Z_]+) \|", SPEC, re.MULTILINE))
    assert types == {message.name: message.value for message in MsgType}


@pytest.mark.parametrize("message", [
    Command.from_si(1.0, True, 1, (1.0, 2.0, 3.0), (1, 1, 1), 4, 0.002),
    Telemetry.from_si(1, 0, 0.1, 10.0, (1.0, 2.0, 3.0)),
    Status(1, 0, 5), Nack(MsgType.COMMAND, NackCode.BAD_VALUE, 3, 2),
    Identity(1, 0, 1, 42, "rig", "fw"), Frame(MsgType.HELLO, 1, 0, b"\x01"),
], ids=lambda message: type(message).__name__)
def test_decoded_messages_are_immutable_values(message) -> None:
    """A decoded command is held over a step and compared for retries: no message may change."""
    with pytest.raises(FrozenInstanceError):
        message.type = 5
    assert len({message, message}) == 1


@pytest.mark.parametrize("length", range(0, 7))
def test_a_frame_shorter_than_header_and_crc_is_refused_as_such(length: int) -> None:
    """Header (5 bytes) + CRC (2): anything shorter is refused by its length, before the CRC."""
    from ccpp_cosim.hw.protocol import unpack_frame

    raw = bytes(range(1, 1 + length))
    with pytest.raises(ProtocolError, match=f"frame of {length} bytes is shorter than header and CRC"):
        unpack_frame(raw)


def test_command_problem_accepts_every_actuator_direction_and_names_a_bad_one() -> None:
    """PROTOCOL.md: direction_j i8 × 3 (+1/−1/0)."""
    command = Command.from_si(1.0, True, 1, (1.0, 1.0, 1.0), (-1, 0, 1), 1, 0.001)
    assert command.problem() is None
    bad = Command(command.v_ref_mv, True, 1, command.pulse_rate_mpps, (0, 2, 0), 1, 1000)
    assert bad.problem() == "direction_j[1] = 2 not +1/-1/0"


def test_rig_time_keeps_the_last_count_before_the_wrap() -> None:
    """time_us u32: 2^32 − 1 µs is the counter's last value; the next wraps to 0."""
    last = Telemetry(2, 0, 2**32 - 1, 0, (0, 0, 0))
    assert Telemetry.unpack(last.pack()).time_us == 2**32 - 1
    assert Telemetry.unpack(Telemetry(2, 0, 2**32, 0, (0, 0, 0)).pack()).time_us == 0


def test_si_limits_are_the_spec_ranges_times_the_quantisation() -> None:
    assert protocol.V_REF_MAX == pytest.approx(spec_range("v_ref_mv")[1] * 1e-3, rel=1e-15)
    assert protocol.PULSE_RATE_MAX == pytest.approx(spec_range("pulse_rate_mpps")[1] * 1e-3, rel=1e-15)


def test_empty_flag_sets_are_zero() -> None:
    assert int(Capability.NONE) == 0 and int(FaultFlag.NONE) == 0
    assert Capability(0) is Capability.NONE and FaultFlag(0) is FaultFlag.NONE
