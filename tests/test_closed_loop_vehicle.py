"""The thesis's vehicle (ccpp_cosim.vehicle) against closed forms, and its FMU."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from ccpp_cosim.model import ModelError
from ccpp_cosim.vehicle import AltitudeVehicle, HeaveState, RotorThrustMap, advance_heave

from conftest import simulate

ROOT = Path(__file__).resolve().parents[1]
G = 9.81
M = 0.205


def test_free_fall_and_constant_thrust_follow_the_closed_form() -> None:
    state, dt = HeaveState(10.0, 0.0, False), 1e-3
    for _ in range(1000):
        state, _ = advance_heave(state, 0.0, M, G, 0.0, dt)
    assert state.z == pytest.approx(10.0 - 0.5 * G * 1.0, rel=1e-12)
    assert state.v == pytest.approx(-G * 1.0, rel=1e-12)
    thrust = 3.0  # N: a = F/m - g upwards
    state = HeaveState(0.0, 0.0, True)
    for _ in range(500):
        state, a = advance_heave(state, thrust, M, G, 0.0, dt)
    assert a == pytest.approx(thrust / M - G)
    assert state.z == pytest.approx(0.5 * (thrust / M - G) * 0.5 ** 2, rel=1e-9)


def test_linear_drag_gives_the_exponential_approach_to_terminal_speed() -> None:
    drag, dt = 0.5, 0.01  # N.s/m
    state = HeaveState(100.0, 0.0, False)
    for _ in range(100):
        state, _ = advance_heave(state, 0.0, M, G, drag, dt)
    terminal = -M * G / drag
    assert state.v == pytest.approx(terminal * (1.0 - math.exp(-drag / M * 1.0)), rel=1e-9)


def test_the_ground_holds_a_light_thrust_and_stops_a_falling_vehicle() -> None:
    state, _ = advance_heave(HeaveState(0.0, 0.0, True), 0.9 * M * G, M, G, 0.0, 0.01)
    assert state == HeaveState(0.0, 0.0, True)
    state, a = advance_heave(HeaveState(0.001, -2.0, False), 0.0, M, G, 0.0, 0.01)
    assert state.on_ground and state.z == 0.0 and state.v == 0.0 and a > 0


@pytest.fixture(scope="module")
def thrust_map() -> RotorThrustMap:
    return RotorThrustMap(rotor=1, airfoil=0, pitch_min=0.0, pitch_max=20.0,
                          omega_table=5000 * math.pi / 30)


def test_thrust_map_inverts_the_propeller_and_scales_with_speed_squared(thrust_map) -> None:
    omega = 5000 * math.pi / 30
    for thrust in (0.2, 0.5, 0.8):
        pitch = thrust_map.pitch_for_thrust(thrust)
        assert thrust_map.thrust_at(omega, pitch) == pytest.approx(thrust, rel=0.01)
    # Blade-element thrust at fixed pitch in hover scales as ω² (inflow angles do not change with
    # speed); only the Reynolds number's effect on drag breaks it, slightly.
    k_n = thrust_map.k_n(15.0)
    for rpm in (3000, 7000):
        w = rpm * math.pi / 30
        assert thrust_map.thrust_at(w, 15.0) == pytest.approx(k_n * w ** 2, rel=0.03)
    assert RotorThrustMap.speed_for_thrust(k_n * 400.0 ** 2, k_n) == pytest.approx(400.0)


def ideal_rotor_run(vehicle: AltitudeVehicle, thrust_map: RotorThrustMap, stop: float,
                    dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Step an initialised vehicle with an ideal rotor: thrust = the propeller's at the commanded
    speed and the servo's pitch, no motor lag. Returns time and altitude."""
    times, z = [0.0], [vehicle.z]
    for k in range(int(round(stop / dt))):
        vehicle.thrust = thrust_map.thrust_at(vehicle.omega_cmd, vehicle.collective)
        vehicle.step(k * dt, dt)
        times.append((k + 1) * dt)
        z.append(vehicle.z)
    return np.array(times), np.array(z)


def test_variable_pitch_small_step_matches_the_linear_closed_loop(thrust_map) -> None:
    """A 2 cm step from hover at 1 m: the loop stays linear, so the altitude follows the linear
    model m s² z = F, F = PID(z_ref − z) through the servo lag, computed with scipy."""
    vehicle = AltitudeVehicle(actuation=1, z_0=1.0, z_ref=1.0, climb_rate_limit=0.0)
    vehicle.initialize(0.0)
    vehicle.z_ref = 1.02
    t, z = ideal_rotor_run(vehicle, thrust_map, 3.0)
    m, kp, ki, kd, tf, tau = (vehicle.mass, vehicle.kp, vehicle.ki, vehicle.kd, vehicle.t_filter,
                              vehicle.servo_time_constant)
    P = np.poly1d
    # z/z_ref with P and I on the error, D on the altitude: (kp s + ki)(Tf s + 1) over the
    # characteristic m s³ (τ s + 1)(Tf s + 1) + (kp s + ki)(Tf s + 1) + kd s².
    numerator = P([kp, ki]) * P([tf, 1])
    char = P([m, 0, 0, 0]) * P([tau, 1]) * P([tf, 1]) + numerator + P([kd, 0, 0])
    _, linear, _ = signal.lsim((numerator.coeffs, char.coeffs), np.full_like(t, 0.02), t)
    assert np.max(np.abs((z - 1.0) - linear)) < 0.1 * 0.02


def test_hover_holds_altitude_and_the_commands_follow_the_allocation(thrust_map) -> None:
    for actuation in (0, 1):
        vehicle = AltitudeVehicle(actuation=actuation, z_0=1.0, z_ref=1.0)
        vehicle.initialize(0.0)
        t, z = ideal_rotor_run(vehicle, thrust_map, 1.0)
        assert np.max(np.abs(z - 1.0)) < 2e-3, actuation
        assert vehicle.thrust_demand == pytest.approx(M * G, rel=0.01)
        if actuation == 0:  # fixed pitch: 15°, speed from F = k_n ω², v_ref on the drive's scale
            assert vehicle.collective == 15.0
            full_scale = vehicle.omega_full_scale
            assert vehicle.v_ref == pytest.approx(10.0 * vehicle.omega_cmd / full_scale)
        else:  # variable pitch: 5000 rpm, pitch from the table
            assert vehicle.omega_cmd == pytest.approx(5000 * math.pi / 30)
            assert 5.0 < vehicle.collective < 15.0


def test_climb_rate_limit_ramps_the_trajectory() -> None:
    vehicle = AltitudeVehicle(actuation=1, climb_rate_limit=0.5)
    vehicle.initialize(0.0)
    vehicle.z_ref = 1.0
    vehicle.thrust = 0.0
    for k in range(1000):
        vehicle.step(k * 1e-3, 1e-3)
    # sampled every 1 ms from the first step on: the last sample, at 0.999 s, is 0.5 m/s · 0.999 s
    assert vehicle.z_cmd == pytest.approx(0.5 * 0.999, abs=1e-9)


@pytest.mark.parametrize("values, name", [
    ({"actuation": 2}, "actuation"), ({"mass": 5.0}, "mass"), ({"pitch_min": 20.0}, "pitch_min"),
    ({"servo_time_constant": 0.0}, "servo_time_constant"),
    ({"rpm_nominal": 20000.0}, "rpm_nominal"),
    ({"climb_rate_limit": -1.0}, "climb_rate_limit")])
def test_bad_parameters_raise_model_error_naming_them(values: dict, name: str) -> None:
    with pytest.raises(ModelError, match=name):
        AltitudeVehicle(**values).initialize(0.0)


def test_a_non_finite_thrust_is_refused() -> None:
    vehicle = AltitudeVehicle()
    vehicle.initialize(0.0)
    vehicle.thrust = math.nan
    with pytest.raises(ModelError, match="thrust"):
        vehicle.step(0.0, 1e-3)


def test_vehicle_fmu_validates_and_falls_freely_under_fmpy(tmp_path: Path) -> None:
    from fmpy.validation import validate_fmu

    from ccpp_cosim.build import build_fmu, fmu_source

    fmu = build_fmu(fmu_source(ROOT / "fmus" / "vehicle" / "ccpp_vehicle_fmu.py"), tmp_path)
    assert validate_fmu(str(fmu)) == []
    result = simulate(str(fmu), stop_time=0.5, output_interval=1e-3,
                          start_values={"z_0": 5.0, "z_ref": 5.0, "kp": 0.0, "ki": 0.0,
                                        "kd": 0.0, "actuation": 1},
                          output=["z", "v_z", "thrust_demand"])
    # No rotor connected (thrust input 0): free fall from 5 m whatever the controller asks.
    assert result["z"][-1] == pytest.approx(5.0 - 0.5 * G * 0.5 ** 2, rel=1e-6)
    assert result["thrust_demand"][-1] == pytest.approx(M * G)
