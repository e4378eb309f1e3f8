"""A real-time rig whose plant cannot keep up with the wall clock (a loaded host): the lag is
reported as what it is, never as a stalled motor.

The 60 s paced run against the host-built firmware faulted HALL_STALL at 44.5 s when its
Python plant had fallen 0.8 s behind: the stub's clock ran with the wall while the Hall edges
came from plant time, so the sketch saw no edge for longer than its 0.8 s edge timeout. Here a
plant that computes three times slower than real time does the same on purpose; truth is its
known slowness (after ``T`` s of wall time it has stepped about ``T/3``) and what the plant side
measured, against the rig clock lag the host measures from the telemetry alone.
"""

from __future__ import annotations

import shutil
import time

import pytest

from ccpp_cosim.hw.emulator import PtyChannel, RigEmulator
from ccpp_cosim.hw.plant import PlantCommand, PlantReading, StandInPlant
from ccpp_cosim.hw.proxy import HardwareProxy
from ccpp_cosim.hw.states import RigState

SLOWDOWN = 3.0          # wall seconds per plant second
WALL_S = 2.6            # s: the lag passes the 0.8 s edge timeout after about 1.2 s


class SlowPlant(StandInPlant):
    """A stand-in motor (1200 rpm at 4 V: 720 Hall edges/s) whose computing takes
    ``SLOWDOWN`` seconds per plant second."""

    def advance(self, command: PlantCommand, dt: float) -> PlantReading:
        time.sleep(dt * SLOWDOWN)
        return super().advance(command, dt)


def drive(port: str, seconds: float, lag) -> tuple[HardwareProxy, float]:
    """Drive enabled at 4 V for ``seconds`` of wall time, a step every 10 ms; the proxy, ended
    safe, and how much the plant fell behind meanwhile by the plant side's count ``lag()``."""
    proxy = HardwareProxy(port=port, timeout=0.5, watchdog_timeout=1.0)
    proxy.initialize(0.0)
    before = lag()             # the host's count starts at the handshake's telemetry
    proxy.set_values({"v_ref": 4.0, "enable": True, "direction": 1})
    started, k = time.perf_counter(), 0
    while time.perf_counter() - started < seconds:
        proxy.step(k * 0.01, 0.01)
        assert proxy.rig_state == RigState.RUNNING and proxy.fault_flags == 0, proxy.fault_flags
        k += 1
        time.sleep(0.01)
    fallen = lag() - before
    proxy.terminate()
    return proxy, fallen


def check_lag(proxy: HardwareProxy, fallen: float) -> None:
    expected = WALL_S * (1 - 1 / SLOWDOWN)                  # 1.73 s, more on a loaded host
    assert 0.8 * expected < fallen < WALL_S + 0.3           # never more than the time passed
    # the host sees the same lag in the rig's time stamps alone (to one plant slice of 10 ms
    # and a round trip or two)
    assert proxy.monitor.snapshot().rig_clock_lag_max == pytest.approx(fallen, abs=0.05)


@pytest.mark.skipif(shutil.which("g++") is None, reason="g++")
def test_host_firmware_with_a_slow_plant_reports_lag_not_a_stall(tmp_path) -> None:
    from ccpp_cosim.hw.firmware_host import FirmwareRig, build

    rig = FirmwareRig(SlowPlant(), lockstep=False, binary=build(tmp_path))
    with rig:
        proxy, fallen = drive(rig.device, WALL_S, rig.lag)
    assert rig.error is None
    check_lag(proxy, fallen)


def test_emulator_with_a_slow_plant_reports_the_lag_in_its_time_stamps() -> None:
    emulator = RigEmulator(PtyChannel(), SlowPlant(), lockstep=False).start()
    try:
        proxy, fallen = drive(emulator.device, WALL_S, emulator.lag)
    finally:
        emulator.stop()
    check_lag(proxy, fallen)
