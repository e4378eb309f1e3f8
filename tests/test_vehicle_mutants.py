"""Tests that killed survivors of the mutation run of the vehicle's compiled step
(ccpp_cosim/vehicle/stepping.py, issue #19; docs/mutation.md)."""

from __future__ import annotations

import pytest

from ccpp_cosim.vehicle import AltitudeVehicle


def test_a_vehicle_held_on_the_ground_rests_and_its_error_integrates_linearly() -> None:
    """On the ground with no thrust the vehicle rests (no speed, no acceleration: the ground
    carries the weight), the altitude error stays z_ref − 0 = 2 m and the integral of its
    absolute value after 0.5 s is 1 m·s. Survivors: the IAE trapezoid weighted 1.5 instead of
    0.5, the error as z_ref ** z (1 for z = 0)."""
    vehicle = AltitudeVehicle(actuation=1, z_0=0.0, z_ref=2.0, climb_rate_limit=0.0)
    vehicle.initialize(0.0)
    vehicle.thrust = 0.0
    dt = 1e-3
    for k in range(500):
        vehicle.step(k * dt, dt)
    assert (vehicle.z, vehicle.v_z, vehicle.a_z) == (0.0, 0.0, 0.0)
    assert vehicle.altitude_error == 2.0
    assert vehicle.iae == pytest.approx(2.0 * 0.5, rel=1e-9)


def test_the_climb_ramp_takes_one_sample_per_step_for_thousands_of_steps() -> None:
    """With the loop's sample time equal to the step, the command after the step from k dt is
    the climb rate limit's ramp z_cmd = rate · k · dt (its sample at t = k dt), one sample per
    step, for as long as the ramp lasts.
    The sample instants were once summed (next += ts) with a guard of 1e-12 dt, smaller than
    the summed round-off past about 1 s at dt = 1 ms: from step 1017 on, samples were taken a
    step early, on the altitude one step older (found by the mutation review)."""
    rate, dt = 0.5, 1e-3
    vehicle = AltitudeVehicle(actuation=1, z_0=0.0, z_ref=10.0, climb_rate_limit=rate,
                              sample_time=dt)
    vehicle.initialize(0.0)
    early = []
    for k in range(3000):
        vehicle.step(k * dt, dt)
        if abs(vehicle.z_cmd - rate * k * dt) > 1e-9:
            early.append(k)
    assert early == []
