"""The default system with the rig in the loop: the controller FMU drives the rig emulator over a
real pseudo-terminal through the hardware-proxy FMU, with no change to the controller."""

from __future__ import annotations

import shutil
import time
from dataclasses import replace

import numpy as np
import pytest

from ccpp_cosim import systems
from ccpp_cosim.master import Simulation, SimulationError, load_system, read_results
from ccpp_cosim.master.hil import swap_in_proxy
from ccpp_cosim.master.spec import apply_values

from test_hw_proxy import start_cli_emulator, stop_cli_emulator

STOP = 1.4  # s: spin-up, then the pitch command at 1.0 s
HALL_RPM_LSB = 0.01  # the protocol's resolution of the Hall speed [rpm]
V_POT_LSB = 1e-3  # and of the potentiometer voltages [V]
WATCHDOG_S = 0.5  # the emulator's default watchdog [s]
# The lockstep runs test the loop, not the watchdog (tests/test_rig_safety.py does): their rig
# waits longer for a host that a loaded machine holds up (two busy processes beside the suite
# once starved it past 0.5 s: WATCHDOG at t = 0.27 s).
LOCKSTEP_WATCHDOG_S = 5.0


@pytest.fixture(scope="module")
def default_system():
    return load_system(systems.resolve(None)).with_changes(stop_time=STOP)


def hil_controller(system):
    """The system with the controller settings its [hil] table gives the rig in the loop."""
    return apply_values(system, {k: v for k, v in system.hil.parameters.items() if "." in k})


@pytest.fixture(scope="module")
def simulated(default_system, tmp_path_factory):
    """The all-simulated run with the controller as the [hil] table sets it."""
    out = tmp_path_factory.mktemp("sim")
    result = Simulation(hil_controller(default_system), mode="in-process").run(out,
                                                                               progress=False)
    return read_results(result.csv)[0]


def test_swap_keeps_the_controller_and_its_connections(default_system) -> None:
    swapped = swap_in_proxy(default_system, "/dev/null")
    assert [c.name for c in swapped.components] == ["controller", "rig"]
    assert swapped.component("controller") == hil_controller(default_system).component(
        "controller")                                  # the same FMU, the [hil] gains
    crossing = {(c.source, c.target) for c in default_system.connections
                if (c.source[0] == "controller") != (c.target[0] == "controller")}
    expected = {tuple((end[0] if end[0] == "controller" else "rig", end[1]) for end in pair)
                for pair in crossing}
    assert {(c.source, c.target) for c in swapped.connections} == expected


def test_hil_run_equals_the_simulated_run_within_the_link_resolution(default_system, simulated,
                                                                     tmp_path) -> None:
    process, device = start_cli_emulator()
    try:
        # at the simulated run's 1 ms step (the system's [hil] step is 10 ms, for a real link)
        spec = swap_in_proxy(default_system, device, timeout=1.0,
                             watchdog_timeout=LOCKSTEP_WATCHDOG_S).with_changes(
            step=default_system.step)
        result = Simulation(spec, mode="fmu").run(tmp_path, progress=False)
    finally:
        err = stop_cli_emulator(process)
    assert result.status == "ok" and "outputs safe" in err
    hil = read_results(result.csv)[0]
    np.testing.assert_allclose(hil["time"], simulated["time"], atol=1e-12)
    # The controller sees the rig's readings rounded to the wire's resolution; the loop keeps
    # the difference to the order of that rounding.
    speed_error = np.abs(hil["rig.hall_speed_rpm"] - simulated["bldc.hall_speed_rpm"])
    assert speed_error.max() < 0.5, speed_error.max()
    for j in (1, 2, 3):
        pot_error = np.abs(hil[f"rig.V_pot_{j}"] - simulated[f"linkage.V_pot_{j}"])
        # one actuator pulse is 1.3 mV of potentiometer voltage; allow one pulse and the rounding
        assert pot_error.max() < 1.4e-3 + V_POT_LSB, (j, pot_error.max())
    moved = np.abs(simulated["linkage.V_pot_2"][-1] - simulated["linkage.V_pot_2"][0])
    assert moved > 0.5 and simulated["bldc.hall_speed_rpm"][-1] > 400  # the run did something


def test_link_loss_ends_the_run_with_every_step_before_it_on_disk(default_system,
                                                                  tmp_path) -> None:
    process, device = start_cli_emulator("--vanish-after", "300")
    try:
        spec = swap_in_proxy(default_system, device, timeout=0.05,
                             max_link_errors=3).with_changes(decimation=1, step=default_system.step)
        with pytest.raises(SimulationError) as caught:
            Simulation(spec, mode="fmu").run(tmp_path, progress=False)
        time.sleep(2 * WATCHDOG_S)  # the host is gone: only the rig's watchdog can make it safe
    finally:
        err = stop_cli_emulator(process)
    assert caught.value.component == "rig"
    rows = read_results(tmp_path / f"{spec.name}.csv")[0]
    steps = np.round(rows["time"] / spec.step)
    np.testing.assert_array_equal(steps, np.arange(len(steps)))  # no step missing before the loss
    assert caught.value.time == pytest.approx(rows["time"][-1])
    assert 250 * spec.step < rows["time"][-1] < 320 * spec.step
    assert "outputs safe" in err


def test_default_hil_step_is_a_serial_exchange_and_the_loop_still_holds_the_speed(
        default_system, tmp_path) -> None:
    spec = swap_in_proxy(default_system, "/dev/null")
    assert spec.step == pytest.approx(0.002)  # 500 Hz: one 0.62 ms exchange at 1 Mbaud a step
    assert spec.component("rig").parameters["baudrate"] == 1_000_000
    process, device = start_cli_emulator()
    try:
        spec = swap_in_proxy(default_system, device, timeout=1.0,
                             watchdog_timeout=LOCKSTEP_WATCHDOG_S).with_changes(stop_time=1.0)
        result = Simulation(spec, mode="fmu").run(tmp_path, progress=False)
    finally:
        err = stop_cli_emulator(process)
    speed = read_results(result.csv)[0]["rig.hall_speed_rpm"]
    assert abs(speed[-20:].mean() - 450.0) < 0.02 * 450.0 and "outputs safe" in err


def _hil_run(default_system, out, *options: str):
    process, device = start_cli_emulator(*options)
    try:
        spec = swap_in_proxy(default_system, device, timeout=1.0,
                             watchdog_timeout=LOCKSTEP_WATCHDOG_S)
        result = Simulation(spec, mode="fmu").run(out, progress=False)
    finally:
        err = stop_cli_emulator(process)
    return result, read_results(result.csv)[0], err


@pytest.fixture(scope="module")
def firmware_run(default_system, tmp_path_factory):
    """The default system at its [hil] step with the real firmware code (host build) between the
    controller FMU and the plant: 12-bit PWM reference, Hall edge timing, the 20 kHz step timer
    and the 10-bit ADC in the loop."""
    if shutil.which("g++") is None:
        pytest.skip("g++")
    return _hil_run(default_system, tmp_path_factory.mktemp("fw"), "--firmware")


def test_the_firmware_in_the_loop_runs_safe_and_moves_the_actuators_as_the_emulator(
        default_system, firmware_run, tmp_path) -> None:
    result, hil, err = firmware_run
    assert result.status == "ok" and "rig firmware stopped" in err, err
    t, speed = hil["time"], hil["rig.hall_speed_rpm"]
    assert 0.9 * 450.0 < speed[(t > 0.6) & (t <= 1.0)].mean() < 1.1 * 450.0
    # the same exchange with the emulator: the pitch command at 1.0 s moves the actuators alike,
    # to the firmware's ADC (9.8 mV a count) and step timing (a pulse is 1.3 mV)
    _, emulated, _ = _hil_run(default_system, tmp_path)
    for j in (1, 2, 3):
        moved_emu = emulated[f"rig.V_pot_{j}"] - emulated[f"rig.V_pot_{j}"][0]
        moved_fw = hil[f"rig.V_pot_{j}"] - hil[f"rig.V_pot_{j}"][0]
        assert np.abs(moved_fw - moved_emu).max() < 3 * 10.0 / 1023, j
    assert abs(emulated["rig.V_pot_2"][-1] - emulated["rig.V_pot_2"][0]) > 0.5


def test_the_firmware_in_the_loop_holds_the_speed_within_the_tolerance(firmware_run) -> None:
    # with the default speed gains at the old 10 ms exchange the firmware's Hall timing made the
    # loop limit-cycle 430-520 rpm; the [hil] configuration (2 ms, its gains) holds it
    _, hil, _ = firmware_run
    t, speed = hil["time"], hil["rig.hall_speed_rpm"]
    settled = speed[(t > 0.6) & (t <= 1.0)]
    assert np.abs(settled - 450.0).max() < 0.01 * 450.0


# ---------------------------------------------------------------- a real rig's delay

SETTLE = 2.0    # s: spin-up and the pitch command at 1 s are over
TOLERANCE = 0.01 * 450.0   # rpm: the README's 1 % of the setpoint


@pytest.fixture(scope="module")
def long_simulated(tmp_path_factory):
    system = load_system(systems.resolve(None)).with_changes(stop_time=4.0)
    result = Simulation(hil_controller(system), mode="in-process").run(
        tmp_path_factory.mktemp("sim4"), progress=False)
    rows = read_results(result.csv)[0]
    return system, rows["bldc.hall_speed_rpm"][rows["time"] > SETTLE]


def _delayed_rig_speed(spec, out):
    """The settled speed with the emulator answering as a real rig (sensors at arrival)."""
    _, rows, err = _hil_run(spec, out, "--sample-at-arrival")
    assert "outputs safe" in err
    return rows["rig.hall_speed_rpm"][rows["time"] > SETTLE]


def test_with_a_real_rig_s_delay_the_hil_configuration_holds_the_speed(long_simulated,
                                                                      tmp_path) -> None:
    system, simulated_speed = long_simulated
    speed = _delayed_rig_speed(system, tmp_path)           # [hil]: 2 ms, 1 Mbaud, its gains
    assert abs(speed.mean() - simulated_speed.mean()) < TOLERANCE
    assert speed.std() < TOLERANCE                          # no limit cycle
    assert speed.std() < 1.5 * simulated_speed.std()


def test_with_a_real_rig_s_delay_the_all_simulated_gains_swing(long_simulated, tmp_path) -> None:
    # issue #16: the default gains through the old 10 ms exchange, the rig one step late: the
    # 190-735 rpm the real-time emulator showed, here deterministic
    system, _ = long_simulated
    old = system.with_changes(hil=replace(system.hil, step=0.01, parameters={}))
    speed = _delayed_rig_speed(old, tmp_path)
    assert speed.std() > 10 * TOLERANCE
