"""The rig protocol's framing for all inputs: COBS and CRC round trips on random frames, the CRC
against an independent bitwise implementation, and the errors a CRC-16 must detect.

The spec (ccpp_cosim/hw/PROTOCOL.md §2) names CRC-16/CCITT-FALSE: polynomial 0x1021, initial
value 0xFFFF, no reflection, no final XOR, sent big-endian; its published check value (the CRC
catalogue's "check", the CRC of the ASCII bytes "123456789") is 0x29B1.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ccpp_cosim.hw.protocol import (HEADER, MAX_FRAME, CrcError, Frame, cobs_decode, cobs_encode,
                                    crc16, decode_frame, encode_frame, pack_frame, unpack_frame)

from property_settings import bounded

CRC_CHECK_CCITT_FALSE = 0x29B1
MAX_PAYLOAD = MAX_FRAME - HEADER.size - 2

# Bytes rich in what COBS must get right: zeros, runs without zeros around the 254-byte block
# length, and plain random bytes.
nonzero_run = st.binary(min_size=250, max_size=260).map(lambda b: bytes(x or 1 for x in b))
chunks = st.one_of(st.binary(max_size=40), st.just(b"\x00"), st.just(b"\x00\x00"), nonzero_run)
cobs_data = st.lists(chunks, max_size=6).map(b"".join)

frames = st.builds(Frame, type=st.integers(0, 255), seq=st.integers(0, 0xFFFF),
                   ack=st.integers(0, 0xFFFF), payload=st.binary(max_size=MAX_PAYLOAD))


def crc16_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE bit by bit, most significant bit first (the definition)."""
    register = 0xFFFF
    for byte in data:
        for bit in range(7, -1, -1):
            feedback = ((register >> 15) & 1) ^ ((byte >> bit) & 1)
            register = (register << 1) & 0xFFFF
            if feedback:
                register ^= 0x1021
    return register


def cobs_reference(data: bytes) -> bytes:
    """COBS from its definition: the zero-delimited chunks, each as code byte + up to 254 data
    bytes, a code of 255 meaning a full block with no zero after it; a last chunk that ends on
    a full block takes no final code byte (PROTOCOL.md §2)."""
    out = bytearray()
    pieces = data.split(b"\x00")
    for index, piece in enumerate(pieces):
        last = index == len(pieces) - 1
        while len(piece) >= 254:
            out += b"\xff" + piece[:254]
            piece = piece[254:]
            if not piece and last:
                return bytes(out)
        out += bytes([len(piece) + 1]) + piece
    return bytes(out)


def test_crc_check_value_of_the_named_variant() -> None:
    assert crc16_bitwise(b"123456789") == CRC_CHECK_CCITT_FALSE
    assert crc16(b"123456789") == CRC_CHECK_CCITT_FALSE


@bounded(300)
@given(data=st.binary(max_size=300))
def test_crc_equals_the_bitwise_definition(data: bytes) -> None:
    assert crc16(data) == crc16_bitwise(data)


@bounded(300)
@given(data=cobs_data)
def test_cobs_round_trip_without_zeros_and_within_its_overhead(data: bytes) -> None:
    encoded = cobs_encode(data)
    assert 0 not in encoded
    assert len(encoded) <= len(data) + 1 + len(data) // 254
    assert encoded == cobs_reference(data)
    assert cobs_decode(encoded) == data


@bounded(200)
@given(frame=frames)
def test_frame_round_trip_through_crc_and_cobs(frame: Frame) -> None:
    wire = encode_frame(frame)
    assert wire.endswith(b"\x00") and 0 not in wire[:-1]
    assert decode_frame(wire[:-1]) == frame
    raw = pack_frame(frame)
    assert raw[-2:] == crc16_bitwise(raw[:-2]).to_bytes(2, "big")


@bounded(200)
@given(frame=frames, data=st.data())
def test_crc_detects_every_error_of_one_to_three_bits(frame: Frame, data: st.DataObject) -> None:
    """0x1021 = (x + 1)·(a primitive polynomial of degree 15): every odd number of flipped bits
    and every two-bit error within 2^15 − 1 bits (a frame is at most 2000) is detected."""
    raw = bytearray(pack_frame(frame))
    n_bits = 8 * len(raw)
    flips = data.draw(st.sets(st.integers(0, n_bits - 1), min_size=1, max_size=3), label="bits")
    for bit in flips:
        raw[bit // 8] ^= 0x80 >> (bit % 8)
    with pytest.raises(CrcError):
        unpack_frame(bytes(raw))


@bounded(200)
@given(frame=frames, data=st.data())
def test_crc_detects_every_burst_up_to_16_bits(frame: Frame, data: st.DataObject) -> None:
    """A degree-16 CRC detects every error burst no longer than 16 bits."""
    raw = bytearray(pack_frame(frame))
    n_bits = 8 * len(raw)
    length = data.draw(st.integers(1, 16), label="burst length")
    start = data.draw(st.integers(0, n_bits - length), label="burst start")
    middle = data.draw(st.integers(0, (1 << max(length - 2, 0)) - 1), label="inner bits")
    pattern = 1 if length == 1 else (1 << (length - 1)) | (middle << 1) | 1  # both ends flipped
    for k in range(length):
        if (pattern >> k) & 1:
            bit = start + k
            raw[bit // 8] ^= 0x80 >> (bit % 8)
    with pytest.raises(CrcError):
        unpack_frame(bytes(raw))
