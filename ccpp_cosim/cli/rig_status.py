"""``ccpp-cosim rig-status PORT``: who the rig is, its state, faults, sensors and the error
counters of both ends of the link, without arming it.

It opens a session (HELLO: the rig goes to IDLE with its outputs safe, so this also makes a rig
safe), reads one TELEMETRY (HEARTBEAT) and the rig's counters (GET_COUNTERS; a rig that predates
it says so), and commands SAFE before it closes. Exit 0, or 1 with a one-line message.
"""

from __future__ import annotations

import argparse
import sys

from ccpp_cosim.hw.link import Link, LinkClosed
from ccpp_cosim.hw.protocol import (PROTOCOL_VERSION, Capability, Counters, Frame, Hello,
                                    Identity, MsgType, Nack, NackCode, ProtocolError, Telemetry)
from ccpp_cosim.hw.proxy import fault_names
from ccpp_cosim.hw.states import RigState

NAME = "rig-status"
HELP = "show a rig's identity, state, faults, sensors and link error counters (leaves it safe)"


class StatusError(RuntimeError):
    """The rig did not answer, or answered something that does not decode."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("port", help="device path or pyserial URL of the rig")
    parser.add_argument("--baud", type=int, default=115200, help="serial baud rate")
    parser.add_argument("--timeout", type=float, default=1.0,
                        help="time to wait for each reply [s]")


def _ask(link: Link, request: MsgType, payload: bytes, reply: MsgType, timeout: float) -> Frame:
    frame = link.request(request, payload, {reply}, timeout)
    if frame is None:
        raise StatusError(f"{link.port}: no answer to {request.name} within {timeout:g} s "
                          f"({link.health()})")
    return frame


def status_lines(link: Link, timeout: float) -> list[str]:
    """Query the rig on ``link``; the report, one item per line."""
    frame = _ask(link, MsgType.HELLO, Hello(PROTOCOL_VERSION).pack(), MsgType.IDENTITY, timeout)
    try:
        if frame.type == MsgType.NACK:
            nack = Nack.unpack(frame.payload)
            raise StatusError(f"{link.port}: rig refused HELLO: {NackCode(nack.code).name}")
        identity = Identity.unpack(frame.payload)
        lines = [f"rig: {identity.rig_id} (serial {identity.serial_number}, firmware "
                 f"{identity.firmware}, protocol {identity.version}, capabilities "
                 f"{Capability(identity.capabilities).name or 'none'})"]
        telemetry = Telemetry.unpack(_ask(link, MsgType.HEARTBEAT, b"", MsgType.TELEMETRY,
                                          timeout).payload)
        try:
            state = RigState(telemetry.state).name
        except ValueError:
            state = f"undefined state {telemetry.state}"
        lines += [f"state: {state}, faults: {fault_names(telemetry.faults)}",
                  f"sensors: Hall {telemetry.hall_speed_rpm:.2f} rpm, potentiometers "
                  + ", ".join(f"{v:.3f}" for v in telemetry.v_pots)
                  + f" V, rig time {telemetry.time_us * 1e-6:.6f} s"]
        frame = _ask(link, MsgType.GET_COUNTERS, b"", MsgType.COUNTERS, timeout)
        if frame.type == MsgType.NACK:
            lines.append("rig counters: not reported by this rig (GET_COUNTERS refused)")
        else:
            counters = Counters.unpack(frame.payload)
            lines.append("rig counters: " + ", ".join(
                f"{name.replace('_', ' ')} {value}" for name, value in vars(counters).items()))
    except ProtocolError as error:
        raise StatusError(f"{link.port}: the rig's reply does not decode: {error}") from None
    _ask(link, MsgType.SAFE, b"", MsgType.STATUS, timeout)
    lines.append("host counters: " + ", ".join(
        f"{name.replace('_', ' ')} {value}" for name, value in link.counters.as_dict().items()))
    return lines


def run(args: argparse.Namespace) -> int:
    if not args.timeout > 0:
        print("rig-status: --timeout must be positive", file=sys.stderr)
        return 1
    try:
        with Link(args.port, args.baud) as link:
            print("\n".join(status_lines(link, args.timeout)))
    except (LinkClosed, StatusError) as error:
        print(f"rig-status: {error}", file=sys.stderr)
        return 1
    return 0
