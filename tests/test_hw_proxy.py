"""Hardware proxy against the rig emulator over a real pty pair (and TCP): exchange, injected
faults detected and counted, the rig safe after every kind of stop.

The plant behind the emulator is a stand-in with a closed-form response, so every telemetry value
the proxy returns is checked against the exact solution (to the wire's quantisation): a corrupt
frame that slipped through, or a retry that advanced the rig twice, would show.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ccpp_cosim.hw.emulator import FaultPlan, PtyChannel, RigEmulator, TcpChannel
from ccpp_cosim.hw.link import Link
from ccpp_cosim.hw.plant import PlantCommand, PlantReading
from ccpp_cosim.hw.protocol import (Command, FaultFlag, Hello, MsgType, Nack, NackCode,
                                    HALL_RPM_LSB, V_POT_LSB)
from ccpp_cosim.hw.plant import StandInPlant
from ccpp_cosim.hw.proxy import HardwareProxy, LinkError, RigFault
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.model import ModelError

from conftest import simulate

REPO = Path(__file__).resolve().parents[1]
GAIN_RPM_PER_V = 300.0      # stand-in motor: steady speed per volt of reference
TAU = 0.1                   # s, its time constant
POT_V_PER_PULSE = 1e-3      # stand-in actuator: potentiometer volts per step pulse
POT_0 = 1.0                 # V
DT = 0.01                   # s


def LagPlant() -> StandInPlant:
    return StandInPlant(GAIN_RPM_PER_V, TAU, POT_V_PER_PULSE, POT_0)


def speed_exact(v_ref: float, t: float) -> float:
    """Step response of the stand-in from rest (rpm)."""
    return GAIN_RPM_PER_V * v_ref * (1.0 - math.exp(-t / TAU))


def pot_exact(rate: float, direction: int, t: float) -> float:
    return POT_0 + POT_V_PER_PULSE * rate * direction * t


@contextlib.contextmanager
def rig(faults: FaultPlan = FaultPlan(), tcp: bool = False, **options) -> Iterator[RigEmulator]:
    channel = TcpChannel() if tcp else PtyChannel()
    emulator = RigEmulator(channel, LagPlant(), faults=faults, **options).start()
    try:
        yield emulator
    finally:
        emulator.stop()


def wait_for(predicate, timeout: float = 3.0) -> bool:
    """Poll ``predicate`` until it holds or ``timeout`` [s] passes (bounded)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def rig_is_safe(emulator: RigEmulator) -> bool:
    snap = emulator.snapshot()
    return snap.outputs_safe and snap.state in (RigState.IDLE, RigState.FAULT)


def driven_proxy(port: str, **params) -> HardwareProxy:
    params.setdefault("timeout", 0.5)     # generous where no reply is meant to be missed
    proxy = HardwareProxy(port=port, **params)
    proxy.initialize(0.0)
    proxy.set_values({"v_ref": 4.0, "enable": True, "direction": 1,
                      "pulse_rate_1": 200.0, "direction_1": 1,
                      "pulse_rate_2": 50.0, "direction_2": -1})
    return proxy


def check_exact(proxy: HardwareProxy, t_end: float) -> None:
    assert proxy.hall_speed_rpm == pytest.approx(speed_exact(4.0, t_end), abs=HALL_RPM_LSB)
    assert proxy.V_pot_1 == pytest.approx(pot_exact(200.0, 1, t_end), abs=V_POT_LSB)
    assert proxy.V_pot_2 == pytest.approx(pot_exact(50.0, -1, t_end), abs=V_POT_LSB)
    assert proxy.V_pot_3 == pytest.approx(POT_0, abs=V_POT_LSB)
    assert proxy.rig_time == pytest.approx(t_end, abs=2e-6)


# ---------------------------------------------------------------- exchange

@pytest.mark.parametrize("tcp", [False, True], ids=["pty", "tcp"])
def test_exchange_matches_closed_form_and_ends_safe(tcp: bool) -> None:
    with rig(tcp=tcp) as emulator:
        proxy = driven_proxy(emulator.device)
        assert proxy.identity.rig_id == "ccpp-rig-emulator"
        assert proxy.rig_state == RigState.IDLE
        for k in range(30):
            proxy.step(k * DT, DT)
            check_exact(proxy, (k + 1) * DT)
            assert proxy.rig_state == RigState.RUNNING and proxy.link_ok
        assert emulator.snapshot().command.enable
        counters = proxy.link.counters
        assert counters.corrupt == counters.timeouts == counters.gaps == counters.stale == 0
        proxy.terminate()
        assert wait_for(lambda: rig_is_safe(emulator))
        assert emulator.snapshot().state == RigState.IDLE


# ---------------------------------------------------------------- injected faults

FAULTS = {
    "bit_flip": FaultPlan(bit_flip_every=4, seed=3),
    "drop": FaultPlan(drop_every=5),
    "duplicate": FaultPlan(duplicate_every=3),
    "delay": FaultPlan(delay_every=6, delay_s=0.15),         # 1.5 x the proxy's timeout
    "garbage": FaultPlan(garbage_every=4, garbage_bytes=24, seed=5),
}


@pytest.mark.parametrize("kind", FAULTS)
def test_injected_faults_are_detected_counted_and_survived(kind: str) -> None:
    with rig(FAULTS[kind]) as emulator:
        proxy = driven_proxy(emulator.device, timeout=0.1, retries=2)
        for k in range(40):
            proxy.step(k * DT, DT)
            check_exact(proxy, (k + 1) * DT)        # no corrupt or doubled frame got through
        counters = proxy.link.counters
        injected = emulator.injected[kind]
        assert injected >= 6
        if kind == "bit_flip":
            assert counters.corrupt == injected
        elif kind == "drop":
            assert counters.timeouts == injected
            assert counters.gaps == injected
        elif kind == "duplicate":
            assert counters.duplicates == injected
        elif kind == "delay":
            assert counters.timeouts == injected
            assert counters.stale == injected
        elif kind == "garbage":
            assert counters.corrupt >= injected
        assert proxy.link_crc_errors == counters.crc_errors
        assert proxy.link_timeouts == counters.timeouts
        assert proxy.link_failed_steps == 0
        proxy.terminate()
        assert wait_for(lambda: rig_is_safe(emulator))


def test_stall_longer_than_the_limit_ends_with_link_error_and_rig_safe() -> None:
    timeout, retries, limit = 0.06, 1, 3
    with rig(FaultPlan(stall_after=8, stall_s=0.8)) as emulator:
        proxy = driven_proxy(emulator.device, timeout=timeout, retries=retries,
                             max_link_errors=limit)
        steps_done = 0
        with pytest.raises(LinkError, match="3 consecutive steps"):
            for k in range(100):
                proxy.step(k * DT, DT)
                steps_done += 1
        # frames 1-3 are the handshake and ARM, 4-8 the replies to steps 1-5; the stall
        # starts after frame 8, so steps 6, 7 (held, counted) and 8 (error) get no reply.
        assert steps_done == 5 + limit - 1
        assert proxy.link_failed_steps == limit
        # each failed step tried retries + 1 times; the close tried SAFE twice, unanswered
        assert proxy.link_timeouts == limit * (retries + 1) + 2
        assert not proxy.link_ok
        assert wait_for(lambda: rig_is_safe(emulator))      # SAFE handled after the stall


def test_vanishing_port_ends_with_link_error_and_the_watchdog_makes_the_rig_safe() -> None:
    with rig(FaultPlan(vanish_after=10), watchdog_s=0.15) as emulator:
        proxy = driven_proxy(emulator.device, timeout=0.02, max_link_errors=2,
                             watchdog_timeout=0.15)
        with pytest.raises(LinkError):
            for k in range(100):
                proxy.step(k * DT, DT)
        assert emulator.wait_until_stopped(3.0)
        snap = emulator.snapshot()
        assert snap.outputs_safe and snap.state == RigState.FAULT
        assert snap.faults & FaultFlag.WATCHDOG


# ---------------------------------------------------------------- stops

def test_bad_input_raises_model_error_and_makes_rig_safe() -> None:
    with rig() as emulator:
        proxy = driven_proxy(emulator.device)
        for k in range(3):
            proxy.step(k * DT, DT)
        assert not rig_is_safe(emulator)
        proxy.v_ref = 12.0
        with pytest.raises(ModelError, match=r"v_ref = 12\.0"):
            proxy.step(3 * DT, DT)
        assert wait_for(lambda: rig_is_safe(emulator))


def test_keyboard_interrupt_mid_step_leaves_rig_safe() -> None:
    # Frames 1-4: identity, telemetry, ARM status, step 1; frame 5 (step 2) is held 0.5 s,
    # and SIGINT arrives while the proxy waits for it.
    with rig(FaultPlan(delay_every=5, delay_s=0.5)) as emulator:
        proxy = driven_proxy(emulator.device, timeout=1.0)
        proxy.step(0.0, DT)
        assert not rig_is_safe(emulator)
        main = threading.main_thread().ident
        timer = threading.Timer(0.1, signal.pthread_kill, (main, signal.SIGINT))
        timer.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                proxy.step(DT, DT)
        finally:
            timer.cancel()
        assert proxy.link is None
        assert wait_for(lambda: rig_is_safe(emulator))
        assert emulator.snapshot().state == RigState.IDLE


def test_silent_host_trips_the_watchdog_and_the_next_step_reports_the_fault() -> None:
    with rig() as emulator:
        proxy = driven_proxy(emulator.device, watchdog_timeout=0.1)
        proxy.step(0.0, DT)
        assert wait_for(lambda: emulator.snapshot().state == RigState.FAULT, timeout=2.0)
        assert rig_is_safe(emulator)
        with pytest.raises(RigFault, match="WATCHDOG"):
            proxy.step(DT, DT)
        # a new run clears the fault at the handshake
        proxy.initialize(0.0)
        assert proxy.rig_state == RigState.IDLE
        proxy.terminate()


def test_killed_host_process_leaves_the_rig_safe_by_watchdog() -> None:
    with rig(lockstep=False) as emulator:
        script = textwrap.dedent(f"""
            import time
            from ccpp_cosim.hw.proxy import HardwareProxy
            proxy = HardwareProxy(port={emulator.device!r}, watchdog_timeout=0.2)
            proxy.initialize(0.0)
            proxy.set_values({{"v_ref": 5.0, "enable": True, "pulse_rate_1": 100.0,
                              "direction_1": 1}})
            end = time.monotonic() + 20.0
            k = 0
            while time.monotonic() < end:
                proxy.step(k * 0.01, 0.01)
                k += 1
                time.sleep(0.01)
        """)
        host = subprocess.Popen([sys.executable, "-c", script], cwd=REPO,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            assert wait_for(lambda: emulator.snapshot().command.enable, timeout=10.0)
            host.kill()
            host.wait(5.0)
            assert wait_for(lambda: emulator.snapshot().state == RigState.FAULT, timeout=2.0)
            snap = emulator.snapshot()
            assert snap.outputs_safe and snap.faults & FaultFlag.WATCHDOG
        finally:
            if host.poll() is None:
                host.kill()
                host.wait(5.0)


# ---------------------------------------------------------------- handshake and refusals

def test_no_rig_on_the_port_is_a_link_error_at_initialize() -> None:
    master, slave = os.openpty()
    try:
        proxy = HardwareProxy(port=os.ttyname(slave), timeout=0.02, connect_timeout=0.3)
        with pytest.raises(LinkError, match="HELLO"):
            proxy.initialize(0.0)
    finally:
        os.close(master)
        os.close(slave)
    with pytest.raises(LinkError, match="/nonexistent/tty"):
        HardwareProxy(port="/nonexistent/tty").initialize(0.0)
    with pytest.raises(ModelError, match="port = ''"):
        HardwareProxy().initialize(0.0)
    with pytest.raises(ModelError, match="max_link_errors = 0"):
        HardwareProxy(port="loop://", max_link_errors=0).initialize(0.0)


def test_rig_refuses_wrong_version_state_and_out_of_range_command() -> None:
    with rig() as emulator, Link(emulator.device) as link:
        reply = link.request(MsgType.HELLO, Hello(version=2).pack(), {MsgType.IDENTITY}, 1.0)
        assert reply.type == MsgType.NACK
        assert Nack.unpack(reply.payload).code == NackCode.BAD_VERSION
        good = Command(5000, True, 1, (0, 0, 0), (0, 0, 0), 1, 10_000)
        reply = link.request(MsgType.COMMAND, good.pack(), {MsgType.TELEMETRY}, 1.0)
        assert Nack.unpack(reply.payload).code == NackCode.BAD_STATE      # not armed
        assert link.request(MsgType.ARM, b"", {MsgType.STATUS}, 1.0).type == MsgType.STATUS
        bad = Command(10_001, True, 1, (0, 0, 0), (0, 0, 0), 1, 10_000)
        reply = link.request(MsgType.COMMAND, bad.pack(), {MsgType.TELEMETRY}, 1.0)
        assert Nack.unpack(reply.payload).code == NackCode.BAD_VALUE
        snap = emulator.snapshot()
        assert snap.state == RigState.FAULT and snap.faults & FaultFlag.BAD_COMMAND
        assert snap.outputs_safe
        assert link.counters.nacks == 3


# ---------------------------------------------------------------- as an FMU

@pytest.fixture(scope="module")
def proxy_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ccpp_cosim.build import build_fmu, fmu_source
    script = REPO / "fmus" / "hwproxy" / "ccpp_hwproxy_fmu.py"
    return build_fmu(fmu_source(script), tmp_path_factory.mktemp("hwproxy"))


def test_fmu_is_valid_and_claims_no_state_save(proxy_fmu: Path) -> None:
    import zipfile
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(proxy_fmu)) == []
    description = zipfile.ZipFile(proxy_fmu).read("modelDescription.xml").decode()
    assert 'canGetAndSetFMUstate="false"' in description
    assert 'canSerializeFMUstate="false"' in description


def test_fmu_runs_against_the_emulator_and_terminates_safe(proxy_fmu: Path) -> None:
    with rig() as emulator:
        result = simulate(str(proxy_fmu), stop_time=0.3, step_size=DT, output_interval=DT,
                              start_values={"port": emulator.device, "v_ref": 4.0,
                                            "enable": True, "pulse_rate_1": 200.0,
                                            "direction_1": 1},
                              output=["hall_speed_rpm", "V_pot_1", "rig_time", "link_ok"])
        assert result["hall_speed_rpm"][-1] == pytest.approx(speed_exact(4.0, 0.3),
                                                              abs=HALL_RPM_LSB)
        assert result["V_pot_1"][-1] == pytest.approx(pot_exact(200.0, 1, 0.3), abs=V_POT_LSB)
        assert result["rig_time"][-1] == pytest.approx(0.3, abs=2e-6)
        assert wait_for(lambda: rig_is_safe(emulator))
        assert emulator.snapshot().state == RigState.IDLE


def test_fmu_link_loss_is_an_error_status_not_discard_and_rig_safe(proxy_fmu: Path) -> None:
    from fmpy.fmi1 import FMICallException
    with rig(FaultPlan(stall_after=10, stall_s=0.5)) as emulator:
        with pytest.raises(FMICallException) as error:
            simulate(str(proxy_fmu), stop_time=1.0, step_size=DT,
                         start_values={"port": emulator.device, "v_ref": 4.0, "enable": True,
                                       "timeout": 0.02, "max_link_errors": 2})
        assert error.value.status not in (0, 1, 2)        # not OK, Warning or Discard
        assert wait_for(lambda: rig_is_safe(emulator))


# ---------------------------------------------------------------- the project's plant models

def start_cli_emulator(*options: str) -> tuple[subprocess.Popen, str]:
    """``ccpp-cosim rig-emulator --pty`` in its own process; returns it and the pty path."""
    process = subprocess.Popen([sys.executable, "-m", "ccpp_cosim.cli", "rig-emulator", "--pty",
                                "--duration", "30", *options], cwd=REPO, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    device = process.stdout.readline().strip()
    if not device.startswith("/dev/"):
        process.kill()
        _, err = process.communicate(timeout=10)
        pytest.fail(f"rig emulator did not start: {err.strip().splitlines()[-1:]}")
    return process, device


def stop_cli_emulator(process: subprocess.Popen) -> str:
    """Ctrl-C the emulator; returns its stderr (the last line says whether the rig is safe)."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate(timeout=10)
    return err


DIRECT_RUN = """
import json, sys
from ccpp_cosim.hw.plant import PlantCommand, project_plant
plant = project_plant(1)
plant.reset()
command = PlantCommand(5.0, True, 1, (300.0, 0.0, 100.0), (1, 0, -1))
readings = [plant.advance(command, 0.01) for _ in range(20)]
print(json.dumps([[r.hall_speed_rpm, *r.v_pots] for r in readings]))
"""


def test_proxy_over_the_link_equals_the_plant_stepped_directly() -> None:
    """The emulator serves the project's plant; the same plant stepped directly is the
    all-simulated run. They agree to the wire's quantisation. (Both run in their own processes:
    the numba kernels stay out of this one, which also loads pythonfmu FMUs.)"""
    import json
    direct = subprocess.run([sys.executable, "-c", DIRECT_RUN], cwd=REPO, text=True,
                            capture_output=True, timeout=120)
    if direct.returncode != 0:
        pytest.fail(f"project plant not available: {direct.stderr.strip().splitlines()[-1:]}")
    readings = json.loads(direct.stdout)
    process, device = start_cli_emulator("--plant-mode", "1")
    try:
        proxy = HardwareProxy(port=device)
        proxy.initialize(0.0)
        proxy.set_values({"v_ref": 5.0, "enable": True, "pulse_rate_1": 300.0,
                          "direction_1": 1, "pulse_rate_3": 100.0, "direction_3": -1})
        for k, (speed, *pots) in enumerate(readings):
            proxy.step(k * DT, DT)
            assert proxy.hall_speed_rpm == pytest.approx(speed, abs=HALL_RPM_LSB / 2 + 1e-9)
            for j in (1, 2, 3):
                assert getattr(proxy, f"V_pot_{j}") == pytest.approx(
                    pots[j - 1], abs=V_POT_LSB / 2 + 1e-9)
        assert speed > 0 and pots[0] != pots[2]
        proxy.terminate()
    finally:
        err = stop_cli_emulator(process)
    assert process.returncode == 0
    assert "state IDLE, outputs safe" in err


def test_cli_emulator_injects_faults_and_stops_safe() -> None:
    process, device = start_cli_emulator("--plant-mode", "2", "--duplicate-every", "4")
    try:
        proxy = HardwareProxy(port=device, timeout=1.0)
        proxy.initialize(0.0)
        proxy.set_values({"v_ref": 3.0, "enable": True})
        for k in range(10):
            proxy.step(k * DT, DT)
        assert proxy.link_duplicates == 3          # frames 4, 8 and 12 of 13 sent twice
        proxy.terminate()
    finally:
        err = stop_cli_emulator(process)
    assert process.returncode == 0
    assert "state IDLE, outputs safe" in err
