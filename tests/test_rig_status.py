"""``ccpp-cosim rig-status``: the rig's counters readable over the protocol (GET_COUNTERS), the
same from the emulator and the host-compiled firmware for the same damaged input."""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial

from ccpp_cosim.cli.rig_status import status_lines
from ccpp_cosim.hw.emulator import PtyChannel, RigEmulator
from ccpp_cosim.hw.link import Link
from ccpp_cosim.hw.plant import StandInPlant
from ccpp_cosim.hw.protocol import HEADER, Frame, MsgType, cobs_encode, crc16, encode_frame

REPO = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def a_rig(kind: str) -> Iterator[str]:
    if kind == "emulator":
        with RigEmulator(PtyChannel(), StandInPlant()) as emulator:
            yield emulator.device
        return
    if shutil.which("g++") is None:
        pytest.skip("g++")
    from ccpp_cosim.hw.firmware_host import FirmwareRig
    with FirmwareRig(StandInPlant()) as rig:
        yield rig.device


def damaged_input() -> bytes:
    def bad_crc(seq: int) -> bytes:
        body = HEADER.pack(MsgType.HEARTBEAT, seq, 0)
        return cobs_encode(body + ((crc16(body) ^ 0x0101).to_bytes(2, "big"))) + b"\x00"

    beat = [encode_frame(Frame(MsgType.HEARTBEAT, seq, 0)) for seq in (1, 1, 5, 2)]
    # new, duplicate, new after a gap of 3, late; 3 CRC errors; 2 frames too short to be frames
    return b"".join(beat) + bad_crc(6) + bad_crc(7) + bad_crc(8) + b"\x02\x11\x00\x03\x22\x33\x00"


@pytest.mark.parametrize("kind", ["emulator", "firmware"])
def test_the_rig_counters_report_what_the_rig_saw(kind: str) -> None:
    with a_rig(kind) as device:
        with serial.serial_for_url(device, timeout=0.2) as raw:
            raw.write(damaged_input())
            time.sleep(0.2)
            raw.reset_input_buffer()
        with Link(device) as link:
            lines = status_lines(link, 1.0)
    rig = next(line for line in lines if line.startswith("rig counters:"))
    # 4 valid heartbeats, then HELLO, HEARTBEAT, GET_COUNTERS; 2 replies, then IDENTITY and
    # TELEMETRY before the COUNTERS
    assert rig == ("rig counters: frames received 7, crc errors 3, framing errors 2, gaps 3, "
                   "duplicates 1, late 1, frames sent 4, tx dropped 0")
    assert any(line.startswith("state: IDLE, faults: none") for line in lines)


def test_rig_status_command_line_and_its_one_line_error() -> None:
    with RigEmulator(PtyChannel(), StandInPlant()) as emulator:
        result = subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "rig-status",
                                 emulator.device], cwd=REPO, capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 0, result.stderr
        assert "rig: ccpp-rig-emulator" in result.stdout and "host counters:" in result.stdout
        assert emulator.snapshot().outputs_safe
    result = subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "rig-status",
                             "/dev/no-such-rig"], cwd=REPO, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1 and result.stderr.count("\n") == 1
    assert "cannot open '/dev/no-such-rig'" in result.stderr
