"""The rig firmware in the loop: ``firmware/ccpp_rig`` compiled for the host against the Arduino
stub in ``firmware/host``, run as a process that serves the protocol on a pty, its pins driven by
a plant (any :class:`~ccpp_cosim.hw.plant.RigPlant`, as the emulator's).

The process prints ``pty PATH`` first, then asks for the plant one slice at a time on its stdout
(``step DT_US ENABLE DIRECTION V_REF_MV N1 N2 N3 D1 D2 D3`` with the step pulses counted on its
pins, or ``reset``) and reads the sensors back on its stdin (``reading HALL_RPM V1 V2 V3``).
:class:`FirmwareRig` answers those lines from a thread: in lockstep the plant advances by each
COMMAND's dt (as the emulator's lockstep), in real time with the wall clock. A plant that cannot
keep real time (a loaded host) slows the stub's clock with it rather than starving the sketch of
Hall edges (``firmware/host/host_rig.cpp``); :attr:`FirmwareRig.max_lag` is how far it fell
behind the wall clock.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from ccpp_cosim.hw.plant import PlantCommand, RigPlant, plant_step

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
SOURCES = (FIRMWARE / "ccpp_rig" / "ccpp_rig.ino", FIRMWARE / "ccpp_rig" / "rig_protocol.c",
           FIRMWARE / "ccpp_rig" / "rig_protocol.h", FIRMWARE / "ccpp_rig" / "rig_limits.h",
           FIRMWARE / "host" / "Arduino.h", FIRMWARE / "host" / "host_rig.cpp",
           FIRMWARE / "host" / "host_pty.h",
           FIRMWARE / "host" / "avr" / "wdt.h", FIRMWARE / "host" / "avr" / "interrupt.h")
FLAGS = ("-O2", "-Wall", "-Wextra", "-Werror", "-DRIG_HOST_BUILD",
         f"-I{FIRMWARE / 'host'}", f"-I{FIRMWARE / 'ccpp_rig'}")


class FirmwareBuildError(RuntimeError):
    """The host build of the firmware could not be made (no compiler, or it failed)."""


def build(out: Path) -> Path:
    """Compile the host build into the folder ``out``; returns the executable."""
    gcc, gxx = shutil.which("gcc"), shutil.which("g++")
    if gcc is None or gxx is None:
        raise FirmwareBuildError("the host build of the firmware needs gcc and g++")
    binary = out / "ccpp_rig_host"
    out.mkdir(parents=True, exist_ok=True)
    steps = [[gcc, "-std=c99", *FLAGS, "-c", str(SOURCES[1]), "-o", str(out / "protocol.o")],
             [gxx, "-std=c++11", *FLAGS, "-include", "Arduino.h", "-x", "c++", "-c",
              str(SOURCES[0]), "-o", str(out / "sketch.o")],
             [gxx, "-std=c++11", *FLAGS, "-c", str(SOURCES[5]), "-o", str(out / "host.o")],
             [gxx, "-o", str(out / "ccpp_rig_host.tmp"), str(out / "protocol.o"),
              str(out / "sketch.o"), str(out / "host.o"), "-lm"]]
    for command in steps:
        result = subprocess.run(command, capture_output=True, text=True, timeout=120)
        if result.returncode != 0:
            raise FirmwareBuildError(f"{Path(command[0]).name} failed: {result.stderr.strip()}")
    (out / "ccpp_rig_host.tmp").replace(binary)
    return binary


def end_process(process: subprocess.Popen) -> None:
    """Terminate a rig process (killed if it has not gone within 3 s) and close its pipes."""
    process.terminate()
    try:
        process.wait(timeout=3.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    for stream in (process.stdin, process.stdout, process.stderr):
        if stream is not None:
            try:
                stream.close()
            except (OSError, ValueError):
                pass


class FirmwareRig:
    """The host-built firmware as a process on a pty, fed by ``plant``; a context manager.
    Without ``binary`` it is built into a temporary folder, removed at :meth:`stop`."""

    def __init__(self, plant: RigPlant, *, lockstep: bool = True,
                 binary: Path | None = None) -> None:
        self.plant = plant
        self.lockstep = lockstep
        self._build_dir: tempfile.TemporaryDirectory | None = None
        if binary is None:
            self._build_dir = tempfile.TemporaryDirectory(prefix="ccpp-rig-host-")
            binary = build(Path(self._build_dir.name))
        self.binary = binary
        plant.reset()                      # a first step compiles the plant's kernels, which
        plant.advance(PlantCommand(), 1e-3)  # must not happen while a host waits (as the emulator)
        self.device = ""
        self.plant_time = 0.0           # s of plant time stepped since the last reset
        self.slices = 0
        self.max_lag = 0.0              # s, the most the real-time plant fell behind the wall clock
        self._started = 0.0
        self._process: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None
        self.error: str | None = None

    def start(self) -> FirmwareRig:
        self._process = subprocess.Popen(
            [str(self.binary), "--lockstep" if self.lockstep else "--realtime",
             "--plant-slice-us", str(round(plant_step(self.plant) * 1e6))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        first = self._process.stdout.readline().split()
        if len(first) != 2 or first[0] != "pty":
            self.stop()
            raise FirmwareBuildError(f"host firmware did not report its pty: {first}")
        self.device = first[1]
        self._started = time.perf_counter()     # the stub's boot, to well within a millisecond
        self._thread = threading.Thread(target=self._serve_plant, name="firmware-plant",
                                        daemon=True)
        self._thread.start()
        return self

    def _serve_plant(self) -> None:
        assert self._process is not None
        process = self._process
        try:
            for line in process.stdout:
                words = line.split()
                if words[:1] == ["reset"]:
                    reading = self.plant.reset()
                    self.plant_time = 0.0
                elif words[:1] == ["step"] and len(words) == 11:
                    dt_us, enable, direction, v_ref_mv, *rest = (int(w) for w in words[1:])
                    dt = dt_us * 1e-6
                    counts, directions = rest[:3], rest[3:]
                    command = PlantCommand(v_ref_mv * 1e-3, bool(enable), direction,
                                           tuple(n / dt for n in counts),
                                           tuple(directions))
                    reading = self.plant.advance(command, dt)
                    self.plant_time += dt
                    self.slices += 1
                    self.max_lag = max(self.max_lag, self.lag())
                else:
                    self.error = f"unexpected line from the firmware: {line!r}"
                    break
                process.stdin.write(f"reading {reading.hall_speed_rpm!r} "
                                    + " ".join(repr(v) for v in reading.v_pots) + "\n")
                process.stdin.flush()
        except (BrokenPipeError, ValueError, OSError) as error:
            if process.poll() is None:
                self.error = f"plant link to the firmware failed: {error}"

    def lag(self) -> float:
        """How far the real-time plant is behind the wall clock now [s] (0 in lockstep)."""
        if self.lockstep or not self._started:
            return 0.0
        return time.perf_counter() - self._started - self.plant_time

    def stop(self) -> None:
        process, self._process = self._process, None
        if process is None:
            if self._build_dir is not None:
                self._build_dir.cleanup()
                self._build_dir = None
            return
        end_process(process)
        if self._thread is not None:
            self._thread.join(2.0)
        if self._build_dir is not None:
            self._build_dir.cleanup()
            self._build_dir = None

    def __enter__(self) -> FirmwareRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
