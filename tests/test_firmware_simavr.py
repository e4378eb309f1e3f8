"""The rig firmware's board build (ATmega2560, arduino-mk) on simavr with its UART0 on a pty:
the protocol works on the emulated chip as on the host build, and its timing, measured in
simulated time (so a loaded host does not change it), obeys the wire: no reply comes sooner
than its request and its own bytes take at the baud rate (10 bits a byte). The figures
themselves are bench/hil_link.py --simavr's (simavr 1.6 times a UART byte as 11 bits in whole
µs, so they are approximate to that).
"""

from __future__ import annotations

import pytest

from ccpp_cosim.hw.link import Link, wire_time
from ccpp_cosim.hw.protocol import (Command, Frame, Identity, MsgType, Status, Telemetry,
                                    encode_frame)
from ccpp_cosim.hw.simavr_rig import (SimavrRig, SimavrUnavailable, build_firmware,
                                      build_harness, hello)
from ccpp_cosim.hw.states import RigState

BAUDS = (115200, 1_000_000)
STEPS = 20


@pytest.fixture(scope="module")
def boards(tmp_path_factory) -> dict[int, tuple]:
    out = tmp_path_factory.mktemp("simavr")
    try:
        harness = build_harness(out)
        return {baud: (harness, build_firmware(out / str(baud), baud)) for baud in BAUDS}
    except SimavrUnavailable as error:
        pytest.skip(str(error))


def command(step: int) -> bytes:
    return Command.from_si(2.0, True, 1, (100.0, 0.0, 0.0), (1, 0, 0), step, 0.002).pack()


def exchange(link: Link, request: MsgType, payload: bytes, reply: MsgType) -> Frame:
    frame = link.request(request, payload, {reply}, 5.0)    # the simulation may run slow
    assert frame is not None and frame.type == reply, (request.name, frame)
    return frame


def run_session(rig: SimavrRig, baud: int) -> list[float]:
    """A session on the board: handshake, arm, STEPS commands, safe; the commands' reply times
    [µs of simulated time]."""
    with Link(rig.device, baud) as link:
        reply = hello(link)  # repeated until the sketch listens: its unanswered ones time out
        assert reply is not None and reply.type == MsgType.IDENTITY, reply
        before = (link.counters.corrupt, link.counters.timeouts)
        identity = Identity.unpack(reply.payload)
        assert (identity.rig_id, identity.version, identity.capabilities) == ("ccpp-rig", 1, 0)
        assert Status.unpack(exchange(link, MsgType.ARM, b"", MsgType.STATUS).payload).state \
            == RigState.ARMED
        rig.take_replies(2)
        for k in range(1, STEPS + 1):
            telemetry = Telemetry.unpack(exchange(link, MsgType.COMMAND, command(k),
                                                  MsgType.TELEMETRY).payload)
            assert telemetry.state == RigState.RUNNING and telemetry.faults == 0
        times = rig.take_replies(STEPS)
        status = Status.unpack(exchange(link, MsgType.SAFE, b"", MsgType.STATUS).payload)
        assert status.state == RigState.IDLE
        assert (link.counters.corrupt, link.counters.timeouts) == before  # none after HELLO
    return times


def test_the_board_firmware_speaks_the_protocol_and_its_timing_obeys_the_wire(boards) -> None:
    request_bytes = len(encode_frame(Frame(MsgType.COMMAND, 1, 1, command(1))))
    reply_bytes = len(encode_frame(Frame(MsgType.TELEMETRY, 1, 1, bytes(17))))
    for baud, (harness, elf) in boards.items():
        with SimavrRig(harness, elf) as rig:
            times = run_session(rig, baud)
        assert len(times) == STEPS
        # the request in whole, the reply's bytes before its delimiter: the least it can take
        wire_us = 1e6 * wire_time(request_bytes + reply_bytes - 1, baud)
        assert min(times) > wire_us, (baud, min(times), wire_us)
