"""The rig firmware's ATmega2560 build on simavr (Debian ``simavr``/``libsimavr-dev``), its UART0
on a pty: the protocol's timing as the real board would have it, in simulated time.

:func:`build_firmware` makes the board's ELF with arduino-mk (``firmware/ccpp_rig/Makefile``) at
a chosen baud rate; :func:`build_harness` compiles ``firmware/simavr/rig_simavr.c`` against
libsimavr. :class:`SimavrRig` runs the two as a process (a context manager), paced to the wall
clock, and collects each reply's time from its request's first byte entering the UART to the
reply's delimiter leaving the firmware, in simulated µs (:attr:`SimavrRig.replies`): on a loaded
host the simulation runs slower than real time, but these figures do not change. simavr 1.6
times a UART byte as 11 bits (it counts a parity bit the 8N1 frame does not have) in whole µs:
11 µs a byte at 1 Mbaud, 93 µs at 115200 baud (117 647 baud as the Arduino core sets it), so
the wire's part of the figures is approximate to that.
"""

from __future__ import annotations

import shutil
import subprocess
import threading
import time
from pathlib import Path

from ccpp_cosim.hw.firmware_host import end_process
from ccpp_cosim.hw.link import Link
from ccpp_cosim.hw.protocol import PROTOCOL_VERSION, Frame, Hello, MsgType

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
HARNESS = FIRMWARE / "simavr" / "rig_simavr.c"
SIMAVR_INCLUDE = Path("/usr/include/simavr")
ARDUINO_MK = Path("/usr/share/arduino/Arduino.mk")


class SimavrUnavailable(RuntimeError):
    """simavr, avr-gcc or arduino-mk is missing, or a build failed."""


def _library() -> Path:
    found = sorted(Path("/usr/lib").glob("*/libsimavr.a"))
    if not (SIMAVR_INCLUDE / "sim_avr.h").exists() or not found:
        raise SimavrUnavailable("simavr's library is missing (apt-get install libsimavr-dev)")
    return found[0]


def build_harness(out: Path) -> Path:
    """Compile the simavr harness into the folder ``out``; returns the executable."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise SimavrUnavailable("the simavr harness needs gcc")
    out.mkdir(parents=True, exist_ok=True)
    binary = out / "rig_simavr"
    result = subprocess.run([gcc, "-O2", "-Wall", "-Wextra", f"-I{SIMAVR_INCLUDE}",
                             f"-I{FIRMWARE / 'host'}", "-o",
                             str(binary), str(HARNESS), str(_library()), "-l:libelf.so.1",
                             "-lpthread", "-lutil"], capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        raise SimavrUnavailable(f"the simavr harness did not build: {result.stderr.strip()}")
    return binary


def build_firmware(out: Path, baudrate: int = 1_000_000) -> Path:
    """The sketch built for the Mega 2560 (arduino-mk) with its UART at ``baudrate``, into
    ``out``; returns the ELF."""
    if shutil.which("avr-gcc") is None or not ARDUINO_MK.exists():
        raise SimavrUnavailable("the board build needs avr-gcc and arduino-mk")
    result = subprocess.run(["make", "-s", "-C", str(FIRMWARE / "ccpp_rig"), f"OBJDIR={out}",
                             f"RIG_FLAGS=-DRIG_SERIAL_BAUD={int(baudrate)}UL"],
                            capture_output=True, text=True, timeout=600)
    elves = list(out.glob("*.elf"))
    if result.returncode != 0 or len(elves) != 1:
        raise SimavrUnavailable(f"the board build failed: {result.stderr.strip()[-2000:]}")
    return elves[0]


def hello(link: Link, watchdog_ms: int = 2000, attempts: int = 20) -> Frame | None:
    """HELLO until the firmware answers (IDENTITY, or None after ``attempts`` of 1 s): bytes
    that reach the UART before the sketch has enabled it are lost, as on a board that resets
    when its port opens, and a loaded host makes that moment late."""
    for _ in range(attempts):
        reply = link.request(MsgType.HELLO, Hello(PROTOCOL_VERSION, watchdog_ms).pack(),
                             {MsgType.IDENTITY}, 1.0)
        if reply is not None:
            return reply
    return None


class SimavrRig:
    """The board's firmware on simavr, serving a pty (``device`` once started)."""

    def __init__(self, harness: Path, elf: Path) -> None:
        self.harness, self.elf = harness, elf
        self.device = ""
        self.replies: list[float] = []          # µs of simulated time, one per reply frame
        self._process: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def start(self) -> SimavrRig:
        self._process = subprocess.Popen([str(self.harness), str(self.elf)], text=True,
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for line in self._process.stdout:      # simavr's loader talks first
            if line.startswith("pty "):
                self.device = line.split()[1]
                break
        if not self.device:
            error = self._process.stderr.read().strip()
            self.stop()
            raise SimavrUnavailable(f"the simavr harness did not start: {error}")
        self._thread = threading.Thread(target=self._collect, name="simavr-replies",
                                        daemon=True)
        self._thread.start()
        return self

    def _collect(self) -> None:
        assert self._process is not None
        for line in self._process.stdout:
            words = line.split()
            if words[:1] == ["reply"] and len(words) == 2:
                with self._lock:
                    self.replies.append(float(words[1]))

    def take_replies(self, expected: int = 0, timeout: float = 2.0) -> list[float]:
        """The reply times collected since the last call [µs of simulated time], after waiting
        up to ``timeout`` [s] for ``expected`` of them (the harness's lines arrive after the
        replies themselves)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if len(self.replies) >= expected:
                    break
            time.sleep(0.01)
        with self._lock:
            taken, self.replies = self.replies, []
        return taken

    def stop(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        end_process(process)
        if self._thread is not None:
            self._thread.join(2.0)

    def __enter__(self) -> SimavrRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
