"""Thrust-vector allocation: round trip through the propeller model, saturation, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.allocation import ThrustAllocator
from ccpp_cosim.controller.model import CcppController
from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller.geometry import underwater_ccpp
from ccpp_cosim.propeller.loads import revolution_averaged

RPM_MIN, RPM_MAX = 200.0, 700.0


@pytest.fixture(scope="module")
def allocator() -> ThrustAllocator:
    return ThrustAllocator(rpm_min=RPM_MIN, rpm_max=RPM_MAX, disk_cache=False)


def propeller(collective: float, cyclic1: float, cyclic2: float, rpm: float) -> np.ndarray:
    """The propeller model called directly, as the plant would."""
    loads = revolution_averaged(underwater_ccpp(), rpm * 2 * math.pi / 60, 0.0,
                                collective, cyclic1, cyclic2)
    return np.array([loads.thrust, loads.force_y, loads.force_z])


def reachable_demands(n: int) -> list[np.ndarray]:
    """Vectors inside the reachable set by construction: the model's own output at settings
    drawn inside the ranges (forward thrust, moderate cyclic, rpm inside the allocation's)."""
    rng = np.random.default_rng(6)
    return [propeller(rng.uniform(4.0, 26.0), rng.uniform(-14.0, 14.0), rng.uniform(-14.0, 14.0),
                      rng.uniform(300.0, 650.0)) for _ in range(n)]


@pytest.mark.parametrize("index", range(6))
def test_round_trip_through_the_propeller_model_within_two_percent(allocator, index):
    demand = reachable_demands(6)[index]
    result = allocator.solve(*demand)
    assert not result.saturated
    achieved = propeller(result.collective_deg, result.cyclic1_deg, result.cyclic2_deg,
                         result.rpm)
    assert np.linalg.norm(achieved - demand) <= 0.02 * np.linalg.norm(demand)
    # The reported vector is the model's value at the returned settings.
    assert np.allclose([result.thrust, result.force_y, result.force_z], achieved, rtol=1e-9,
                       atol=1e-9)
    assert abs(result.collective_deg) <= 29 and abs(result.cyclic1_deg) <= 20
    assert abs(result.cyclic2_deg) <= 20 and RPM_MIN <= result.rpm <= RPM_MAX


def test_reverse_thrust_round_trip(allocator):
    demand = propeller(-15.0, 6.0, -8.0, 450.0)
    assert demand[0] < 0
    result = allocator.solve(*demand)
    achieved = propeller(result.collective_deg, result.cyclic1_deg, result.cyclic2_deg,
                         result.rpm)
    assert np.linalg.norm(achieved - demand) <= 0.02 * np.linalg.norm(demand)


def test_side_force_beyond_reach_is_scaled_down_keeping_thrust_and_direction(allocator):
    # 60 N of side force with 50 N of thrust is far beyond the cyclic's ±20° authority.
    result = allocator.solve(50.0, 36.0, -48.0)
    assert result.saturated and 0.0 < result.side_scale < 1.0
    assert result.thrust == pytest.approx(50.0, rel=0.02)
    side = math.hypot(result.force_y, result.force_z)
    assert side < 60.0
    assert math.degrees(math.atan2(result.force_z, result.force_y)) == pytest.approx(
        math.degrees(math.atan2(-48.0, 36.0)), abs=2.0)


def test_thrust_beyond_reach_gives_the_largest_pure_thrust(allocator):
    result = allocator.solve(1000.0, 0.0, 0.0)
    assert result.saturated and result.side_scale == 0.0
    assert (result.cyclic1_deg, result.cyclic2_deg) == (0.0, 0.0)
    # Independent bound: the best of a collective scan at the top speed.
    best = max(propeller(c, 0.0, 0.0, RPM_MAX)[0] for c in np.linspace(15.0, 29.0, 15))
    assert result.thrust >= 0.98 * best


def test_nan_demand_raises_model_error(allocator):
    with pytest.raises(ModelError, match="force_z_cmd"):
        allocator.solve(10.0, 0.0, math.nan)


def test_bad_rpm_range_raises_model_error():
    with pytest.raises(ModelError, match="rpm"):
        ThrustAllocator(rpm_min=500.0, rpm_max=400.0, disk_cache=False)


def test_map_is_built_once_per_configuration(allocator):
    again = ThrustAllocator(rpm_min=RPM_MIN, rpm_max=RPM_MAX, disk_cache=False)
    assert again.map.table is allocator.map.table


def test_controller_in_allocation_mode_commands_the_allocated_settings(allocator):
    demand = reachable_demands(1)[0]
    m = CcppController(allocation_on=True, thrust_cmd=demand[0], force_y_cmd=demand[1],
                       force_z_cmd=demand[2], allocation_rpm_min=RPM_MIN,
                       allocation_rpm_max=RPM_MAX, allocation_rpm_nominal=450.0, speed_ramp=0.0)
    m.initialize(0.0)
    m.step(0.0, 1e-3)
    achieved = np.array([m.thrust_achieved, m.force_y_achieved, m.force_z_achieved])
    assert np.linalg.norm(achieved - demand) <= 0.02 * np.linalg.norm(demand)
    assert m.speed_error_rpm == pytest.approx(m.speed_alloc_rpm)  # hall speed 0
    assert m.enable and not m.allocation_saturated
